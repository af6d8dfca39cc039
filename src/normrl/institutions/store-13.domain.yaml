# Robby in the full store with 13 item types (the paper's Experiments 2-5).
domain: store-13
agents: [robby]
behaviors: [forward, backward, left, right, wait, pick, transfer, open_door]
objects: [battery, drill, ax, screwdriver, hammer, wrench, pliers, tape, glue, nails, ladder,
          rope, flashlight, register, door]
can: {robby: [forward, backward, left, right, wait, pick, transfer, open_door]}
classes: {has: [agent, object], near: [agent, object]}
