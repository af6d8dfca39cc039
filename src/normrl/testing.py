"""Checkers users can run on their own qualifiers: the monitor must equal the reference.

    from normrl.testing import check_qualifier
    check_qualifier(my_qualifier, examples=500)     # raises AssertionError on a mismatch

Random cases are drawn through a :class:`Chooser`, so the same generator serves a seeded
NumPy generator (scripts, benchmarks) and Hypothesis (the test suite, with shrinking).
Shapes are fixed (3 agents, 4 behaviors, 4 objects plus the agents as objects, 2 roles,
3 acts, 3 arts, trajectories padded to ``max_steps``) and only the grounding masks and the
frames vary, so the compiled monitor is reused across cases, as it is across groundings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from normrl.domain import Domain
from normrl.grounding import Grounding
from normrl.institution.model import Institution, Norm, Triple
from normrl.monitor import Monitor
from normrl.semantics.qualifiers import Qualifier, registered_qualifiers
from normrl.semantics.reference import STATE_LETTERS, GroundedTriple, evaluate_prefixes

AGENTS = ("a0", "a1", "a2")
BEHAVIORS = ("b0", "b1", "b2", "b3")
OBJECTS = ("o0", "o1", "o2", "o3") + AGENTS
ROLES, ACTS, ARTS = ("R0", "R1"), ("K0", "K1", "K2"), ("M0", "M1", "M2")


class Chooser(Protocol):
    def integer(self, low: int, high: int) -> int:
        """A uniform integer in [low, high]."""


class NumpyChooser:
    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def integer(self, low: int, high: int) -> int:
        return int(self.rng.integers(low, high + 1))


@dataclass(frozen=True)
class Case:
    institution: Institution
    domain: Domain
    grounding: Grounding
    frames: list[dict[str, np.ndarray]]

    def describe(self) -> str:
        lines = [f"norms: {', '.join(map(str, self.institution.norms))}",
                 f"grounding: roles={dict(self.grounding.roles)} acts={dict(self.grounding.acts)} "
                 f"arts={dict(self.grounding.arts)}"]
        for t, frame in enumerate(self.frames):
            atoms = {cls: np.argwhere(v).tolist() for cls, v in frame.items() if v.any()}
            lines.append(f"  t={t}: {atoms}")
        return "\n".join(lines)


def _subset(choose: Chooser, names: Sequence[str], at_least: int = 1) -> tuple[str, ...]:
    while True:
        picked = tuple(n for n in names if choose.integer(0, 1))
        if len(picked) >= at_least:
            return picked


def random_case(choose: Chooser, qualifiers: Sequence[Qualifier], max_norms: int = 3,
                max_steps: int = 50, agents: int = len(AGENTS)) -> Case:
    """A random institution over ``qualifiers``, an admissible grounding, and a trajectory,
    in a domain of the first ``agents`` of :data:`AGENTS`."""
    names = AGENTS[:agents]
    norms = []
    for _ in range(choose.integer(1, max_norms)):
        qualifier = qualifiers[choose.integer(0, len(qualifiers) - 1)]
        triples = []
        for _ in range(qualifier.arity):
            target = (ARTS + ROLES)[choose.integer(0, len(ARTS) + len(ROLES) - 1)]
            triples.append(Triple(ROLES[choose.integer(0, 1)], ACTS[choose.integer(0, 2)], target))
        norm = Norm(qualifier.name, tuple(triples))
        if norm not in norms:
            norms.append(norm)
    institution = Institution("Random", ROLES, ACTS, ARTS, tuple(norms))

    roles = {r: _subset(choose, names) for r in ROLES}
    acts = {k: _subset(choose, BEHAVIORS) for k in ACTS}
    arts = {m: _subset(choose, OBJECTS[:4]) for m in ARTS}
    # admissible by construction: every agent can do every behavior grounded to each act
    can = {a: frozenset(b for b in BEHAVIORS if choose.integer(0, 3)) for a in names}
    can = {a: bs | {acts[k][0] for k in ACTS} for a, bs in can.items()}
    domain = Domain("random", names, BEHAVIORS, OBJECTS[:4] + names, can)
    grounding = Grounding(roles, acts, arts)

    steps = choose.integer(1, max_steps)
    rng = np.random.default_rng(choose.integer(0, 2**31 - 1))
    density = (0.05, 0.15, 0.3)[choose.integer(0, 2)]
    frames = [{cls: rng.random(domain.shape(cls)) < density for cls in ("active", "used", "at")}
              for _ in range(steps)]
    return Case(institution, domain, grounding, frames)


def grounded_norms(case: Case) -> list[tuple[str, list[GroundedTriple]]]:
    """The norms with their grounded index sets, as the reference evaluator takes them."""
    inst, dom, gr = case.institution, case.domain, case.grounding
    out = []
    for norm in inst.norms:
        triples = []
        for t in norm.triples:
            objects = (gr.roles[t.target] if t.target in inst.roles else gr.arts[t.target])
            triples.append(GroundedTriple(
                tuple(dom.agents.index(a) for a in gr.roles[t.role]),
                tuple(dom.behaviors.index(b) for b in gr.acts[t.act]),
                tuple(dom.objects.index(o) for o in objects)))
        out.append((norm.qualifier, triples))
    return out


def monitor_states(case: Case, max_steps: int = 50,
                   backend: str = "jax") -> tuple[np.ndarray, np.ndarray]:
    """The monitor's ns and final after every prefix on ``backend``: int8[T, N], bool[T, N]."""
    if backend == "numpy":  # nothing to compile, so no padding
        max_steps = 0
    monitor = Monitor(case.institution, backend=backend)
    masks = case.grounding.masks(case.institution, case.domain)
    steps = len(case.frames)
    padded = {cls: np.zeros((max(max_steps, steps), *case.domain.shape(cls)), dtype=bool)
              for cls in ("active", "used", "at")}
    for t, frame in enumerate(case.frames):
        for cls in padded:
            padded[cls][t] = frame[cls]
    ns, final = monitor.run(masks, padded)
    return np.asarray(ns)[:steps], np.asarray(final)[:steps]


def mismatches(case: Case, max_steps: int = 50,
               backends: Sequence[str] = ("jax", "numpy")) -> list[str]:
    """Every disagreement between the monitor on each of ``backends`` and the reference, and
    every unsound 'final'."""
    expected = evaluate_prefixes(grounded_norms(case), case.frames)
    problems = []
    for backend in backends:
        problems += _mismatches(case, expected, *monitor_states(case, max_steps, backend),
                                backend)
    return problems


def _mismatches(case: Case, expected: np.ndarray, ns: np.ndarray, final: np.ndarray,
                backend: str) -> list[str]:
    problems = []
    for t, n in zip(*np.nonzero(ns != expected)):
        problems.append(f"t={t} {case.institution.norms[n]}: {backend} monitor "
                        f"{STATE_LETTERS[ns[t, n]]}, reference {STATE_LETTERS[expected[t, n]]}")
    for t, n in zip(*np.nonzero(final)):
        if (expected[t:, n] != expected[t, n]).any():
            problems.append(f"t={t} {case.institution.norms[n]}: {backend} monitor reported "
                            "final, but the state changes later")
    return problems


def check_qualifier(qualifier: Qualifier | str, examples: int = 200, seed: int = 0,
                    max_steps: int = 50, backends: Sequence[str] = ("jax", "numpy")) -> int:
    """Compare the monitor on each backend with the reference on random single-norm cases;
    returns the prefixes checked."""
    if isinstance(qualifier, str):
        qualifier = registered_qualifiers()[qualifier]
    if registered_qualifiers().get(qualifier.name) is not qualifier:
        raise ValueError(f"register '{qualifier.name}' first (normrl.register_qualifier): "
                         "institutions name their qualifiers through the registry")
    choose = NumpyChooser(np.random.default_rng(seed))
    checked = 0
    for _ in range(examples):
        case = random_case(choose, [qualifier], max_norms=1, max_steps=max_steps)
        problems = mismatches(case, max_steps, backends)
        if problems:
            raise AssertionError(f"{qualifier.name}: monitor and reference disagree\n"
                                 + "\n".join(problems[:5]) + "\n" + case.describe())
        checked += len(case.frames)
    return checked
