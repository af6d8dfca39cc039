# The paper's Store institution (institutions/store-basic.yaml), unchanged, grounded into
# Taxi: the goods are the passenger, paying is dropping off, the register is the destination.
grounding:
  roles: {Buyer: [taxi]}
  acts: {GetGoods: [pickup], Pay: [dropoff]}
  arts: {Goods: [passenger], PayPlace: [destination]}
