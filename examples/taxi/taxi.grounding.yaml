grounding:
  roles: {Driver: [taxi]}
  acts: {PickUp: [pickup], DropOff: [dropoff]}
  arts: {Passenger: [passenger], Destination: [destination]}
