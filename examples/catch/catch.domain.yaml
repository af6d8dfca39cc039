# gymnax's Catch-bsuite as a normrl domain. The paddle's behaviors are its three actions
# and `land`, the ball reaching the paddle's row (not an action: the labeling function
# marks it). at(paddle, ball): the paddle is in the ball's column; at(paddle, lower_half):
# the ball is in the lower half of the grid when the paddle acts.
domain: catch
agents: [paddle]
behaviors: [left, stay, right, land]
objects: [ball, lower_half]
can: {paddle: [left, stay, right, land]}
