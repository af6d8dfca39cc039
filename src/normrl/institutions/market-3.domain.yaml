# Robby (buyer) and Kobby (seller) in the store with 3 items (the paper's Experiment 5);
# the robots are objects too, so sensors and norms can refer to them. `bump` is never chosen:
# it is active when a robot's move is blocked by the other robot (a Courtesy norm reads it).
domain: market-3
agents: [robby, kobby]
behaviors: [forward, backward, left, right, wait, pick, transfer, open_door, accept, decline, bump]
objects: [battery, drill, ax, register, door, robby, kobby]
can:
  robby: [forward, backward, left, right, wait, pick, transfer, open_door, bump]
  kobby: [forward, backward, left, right, wait, accept, decline, bump]
classes: {has: [agent, object], near: [agent, object]}
