# Robby is the buyer and wants the battery; grounds every act and art of store.yaml.
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick], Pay: [transfer], Exit: [open_door]}
  arts: {Goods: [battery], PayPlace: [register], ExitPlace: [door]}
