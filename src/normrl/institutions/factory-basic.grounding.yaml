# The paper's Experiment 3 B grounding (store-basic.yaml into the factory yard).
grounding:
  roles: {Buyer: [forky]}
  acts: {GetGoods: [lift], Pay: [leave]}
  arts: {Goods: [box1], PayPlace: [hatch]}
