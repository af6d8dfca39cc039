# The Market institution of the paper's Experiment 5: the store-basic norms plus a seller who
# must receive the payment at the register, at the same step as the buyer pays.
institution: Market
roles: [Buyer, Seller]
acts: [GetGoods, Pay, ReceivePayment]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - mustAt(Buyer, Pay, PayPlace)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
  - mustAt(Seller, ReceivePayment, PayPlace)
  - equals((Buyer, Pay, PayPlace), (Seller, ReceivePayment, PayPlace))
