# Patience: wait for the ball before moving, then catch it. It knows nothing of gymnax:
# catch.grounding.yaml joins it to the catch domain.
institution: Patience
roles: [Catcher]
acts: [Move, Catch]
arts: [LowBall, Ball]
norms:
  # move only once the ball has fallen into the lower half of the grid
  - at(Catcher, Move, LowBall)
  # be under the ball when it lands
  - mustAt(Catcher, Catch, Ball)
