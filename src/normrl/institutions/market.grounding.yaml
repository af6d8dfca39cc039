# Robby buys the battery, Kobby sells it (market.yaml into market-3 or market-13).
grounding:
  roles: {Buyer: [robby], Seller: [kobby]}
  acts: {GetGoods: [pick], Pay: [transfer], ReceivePayment: [accept]}
  arts: {Goods: [battery], PayPlace: [register]}
