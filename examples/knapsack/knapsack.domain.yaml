# Jumanji's Knapsack (8 items) as a normrl domain. The objects are the items, by their index.
# pack: an action that put an item in the bag (used(packer, pack, item) says which); close:
# the step that ends the episode (no item fits any more, or the packer chose one that does
# not fit or is already packed). at(packer, item): the item is in the packer's bag.
domain: knapsack
agents: [packer]
behaviors: [pack, close]
objects: [item0, item1, item2, item3, item4, item5, item6, item7]
can: {packer: [pack, close]}
