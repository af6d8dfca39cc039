# Robby is the buyer and wants the battery; grounds every act and art of store.yaml
# (the paper's Experiments 2 and 4; Experiment 3 A re-grounds Goods to drill).
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick], Pay: [transfer], Exit: [open_door]}
  arts: {Goods: [battery], PayPlace: [register], ExitPlace: [door]}
