# The grounding of the paper's Experiment 1 (store-basic.yaml into store-3).
grounding:
  roles: {Buyer: [robby]}
  acts: {GetGoods: [pick], Pay: [transfer]}
  arts: {Goods: [battery], PayPlace: [register]}
