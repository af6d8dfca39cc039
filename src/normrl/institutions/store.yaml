# The Store institution of the paper, with the two Exit norms of Experiment 4.
institution: Store
roles: [Buyer]
acts: [GetGoods, Pay, Exit]
arts: [Goods, PayPlace, ExitPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
  - mustAt(Buyer, Exit, ExitPlace)
  - before((Buyer, Pay, PayPlace), (Buyer, Exit, ExitPlace))
