# Consignment: a packing order. Some items are reserved for another client and must stay
# out of the bag; the bag must hold a priority item when it is closed. Which items those are
# is the grounding's business (knapsack.grounding.yaml).
institution: Consignment
roles: [Packer]
acts: [Pack, Close]
arts: [Reserved, Priority]
norms:
  # never pack a reserved item
  - mustNotUse(Packer, Pack, Reserved)
  # when the bag is closed, a priority item is in it
  - mustAt(Packer, Close, Priority)
