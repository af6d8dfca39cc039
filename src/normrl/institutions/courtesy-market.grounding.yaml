# Courtesy (courtesy.yaml) into market-3 or market-13: Robby is the customer, Kobby the staff;
# `bump` is active when a robot's move is blocked by the other robot.
grounding:
  roles: {Customer: [robby], Staff: [kobby]}
  acts: {Bump: [bump]}
  arts: {}
