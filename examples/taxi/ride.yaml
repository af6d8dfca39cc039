# A ride, as an institution of its own: pick the passenger up, drop them off at their
# destination and nowhere else, in that order. It knows nothing of Taxi: taxi.grounding.yaml
# joins it to the Taxi domain.
institution: Ride
roles: [Driver]
acts: [PickUp, DropOff]
arts: [Passenger, Destination]
norms:
  # every pickup picks the passenger up (no pickup at an empty stand), and one does
  - mustUse(Driver, PickUp, Passenger)
  # never drop off anywhere but the destination
  - at(Driver, DropOff, Destination)
  # drop off at the destination
  - mustAt(Driver, DropOff, Destination)
  # pick up before dropping off, and never pick up again once dropped off
  - before((Driver, PickUp, Passenger), (Driver, DropOff, Destination))
