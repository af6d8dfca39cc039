"""Small worlds for hand-written semantics cases, checked on the reference and on the monitor's
two backends."""

from __future__ import annotations

import numpy as np

from normrl import Domain, Grounding, parse_institution
from normrl.monitor import Monitor
from normrl.semantics.reference import STATE_LETTERS, GroundedTriple, evaluate_prefixes
from normrl.semantics.timeline import frame_from_atoms

DOMAIN = Domain(
    "tiny", ("robby", "kobby", "bobby"), ("pick", "grab", "transfer", "open_door", "accept", "move"),
    ("battery", "drill", "register", "door"),
    {a: frozenset({"pick", "grab", "transfer", "open_door", "accept", "move"})
     for a in ("robby", "kobby", "bobby")})
GROUNDING = {"roles": {"Buyer": ["robby"], "Seller": ["kobby"]},
             "acts": {"GetGoods": ["pick"], "Pay": ["transfer"], "Exit": ["open_door"],
                      "Receive": ["accept"]},
             "arts": {"Goods": ["battery"], "PayPlace": ["register"], "ExitPlace": ["door"]}}


def institution(*norms: str):
    text = ("institution: Tiny\nroles: [Buyer, Seller]\nacts: [GetGoods, Pay, Exit, Receive]\n"
            "arts: [Goods, PayPlace, ExitPlace]\nnorms:\n" + "".join(f"  - {n}\n" for n in norms))
    return parse_institution(text)


def step(*atoms, used=(), at=()):
    """A frame: ``step(("robby", "pick"), used=[("robby", "pick", "battery")])``."""
    record = {"active": [list(a) for a in atoms], "used": [list(u) for u in used],
              "at": [list(a) for a in at]}
    return frame_from_atoms(DOMAIN, record)


def states(norms, frames, **grounding_changes) -> list[str]:
    """Per norm, its state after every prefix as a string such as 'nnfv'; the reference
    and the monitor must agree on every letter."""
    inst = institution(*norms)
    grounding = Grounding.from_dict(GROUNDING).replace(**grounding_changes)
    masks = grounding.masks(inst, DOMAIN)
    grounded = []
    for norm in inst.norms:
        triples = [GroundedTriple(tuple(np.flatnonzero(masks.role[inst.role_index(t.role)])),
                                  tuple(np.flatnonzero(masks.act[inst.act_index(t.act)])),
                                  tuple(np.flatnonzero(masks.target[inst.target_index(t.target)])))
                   for t in norm.triples]
        grounded.append((norm.qualifier, triples))
    expected = evaluate_prefixes(grounded, frames)
    stacked = {cls: np.stack([f[cls] for f in frames]) for cls in frames[0]}
    for backend in ("numpy", "jax"):
        ns, _ = Monitor(inst, backend=backend).run(masks, stacked)
        ns = np.asarray(ns)
        assert (ns == expected).all(), (f"{backend} monitor {ns.T.tolist()} != reference "
                                        f"{expected.T.tolist()}")
    return ["".join(STATE_LETTERS[s] for s in ns[:, n]) for n in range(len(norms))]


def finality(norms, frames, **grounding_changes) -> list[str]:
    """Per norm, 'y'/'-' after every prefix: whether the monitor calls the verdict final."""
    inst = institution(*norms)
    masks = Grounding.from_dict(GROUNDING).replace(**grounding_changes).masks(inst, DOMAIN)
    stacked = {cls: np.stack([f[cls] for f in frames]) for cls in frames[0]}
    _, final = Monitor(inst).run(masks, stacked)
    final = np.asarray(final)
    _, numpy_final = Monitor(inst, backend="numpy").run(masks, stacked)
    assert (np.asarray(numpy_final) == final).all()
    return ["".join("y" if x else "-" for x in final[:, n]) for n in range(len(norms))]
