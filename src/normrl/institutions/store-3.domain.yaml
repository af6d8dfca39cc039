# Robby in the simplified store with three items (the paper's Experiment 1).
domain: store-3
agents: [robby]
behaviors: [forward, backward, left, right, wait, pick, transfer, open_door]
objects: [battery, drill, ax, register, door]
can: {robby: [forward, backward, left, right, wait, pick, transfer, open_door]}
classes: {has: [agent, object], near: [agent, object]}
