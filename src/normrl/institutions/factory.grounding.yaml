# The Store institution (store.yaml, 5 norms) grounded in the factory yard: Forky lifts box1
# off the belt, leaves it in the container's hatch, then opens the yard gate.
grounding:
  roles: {Buyer: [forky]}
  acts: {GetGoods: [lift], Pay: [leave], Exit: [open_gate]}
  arts: {Goods: [box1], PayPlace: [hatch], ExitPlace: [gate]}
