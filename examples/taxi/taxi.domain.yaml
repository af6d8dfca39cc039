# Gymnasium's Taxi as a normrl domain. The objects are what a norm can talk about in every
# episode: the passenger and the passenger's destination (which of the four stands it is
# changes per episode; the labeling function resolves it).
domain: taxi
agents: [taxi]
behaviors: [south, north, east, west, pickup, dropoff]
objects: [passenger, destination]
can: {taxi: [south, north, east, west, pickup, dropoff]}
classes: {carries: [agent, object]}
