# Courtesy: generally accepted behaviour that holds beside a task institution (the paper's
# Discussion: "not bumping into others"). Monitored on the same trajectory as the Market, e.g.
# make("Market-v0", extra_institutions=("courtesy",)). Customers and staff must not run into
# each other; mustNot does not read its third place (docs/semantics.md §4), which names whom for
# the reader; the domain's `bump` behavior records it in used[agent, bump, other].
institution: Courtesy
roles: [Customer, Staff]
acts: [Bump]
arts: []
norms:
  - mustNot(Customer, Bump, Staff)
  - mustNot(Staff, Bump, Customer)
