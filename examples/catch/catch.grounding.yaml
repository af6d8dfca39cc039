grounding:
  roles: {Catcher: [paddle]}
  acts: {Move: [left, right], Catch: [land]}
  arts: {LowBall: [lower_half], Ball: [ball]}
