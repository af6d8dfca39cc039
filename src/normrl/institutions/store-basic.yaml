# The Store institution of the paper's Experiments 1-3: buy the goods and pay at the register.
institution: StoreBasic
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
