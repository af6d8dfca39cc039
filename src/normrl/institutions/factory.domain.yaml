# Forky in the factory yard (the paper's Experiment 3 B): boxes on a conveyor belt, a
# container hatch, a yard gate.
domain: factory-yard
agents: [forky]
behaviors: [forward, backward, left, right, wait, lift, leave, open_gate]
objects: [box1, box2, box3, hatch, gate]
can: {forky: [forward, backward, left, right, wait, lift, leave, open_gate]}
classes: {has: [agent, object], near: [agent, object]}
