grounding:
  roles: {Packer: [packer]}
  acts: {Pack: [pack], Close: [close]}
  arts: {Reserved: [item6, item7], Priority: [item0, item1]}
