"""The built-in qualifiers (docs/semantics.md §4), each as its literal reference rule beside
its incremental monitor.

Reference rules take a :class:`~normrl.semantics.reference.Prefix` and
:class:`~normrl.semantics.reference.GroundedTriple` s and return ``(F, V)``. Monitors keep
a summary of a few booleans per grounded agent or (agent, behavior) pair; ``update``
folds in one frame, ``verdict`` reads ``(F, V, final)`` off the summary, where ``final``
means no continuation of the prefix can change the verdict. Monitors are written against the
array namespace ``xp`` (:mod:`.xp`), so one definition runs on NumPy and on JAX.
"""

from __future__ import annotations

from itertools import product

from normrl.semantics.ops import activations, all_agents, all_pairs, any_pair, at_target, uses
from normrl.semantics.qualifier import Qualifier


def _ever_active(prefix, a, b):
    return any(prefix.act(a, b, t) for t in prefix.times)


# must(r, α, κ): F ⇔ ∀a∈A_r ∃b∈B_α ∃t act(a,b,t); never V.

def must_reference(prefix, triples):
    (tr,) = triples
    fulfilled = all(any(_ever_active(prefix, a, b) for b in tr.behaviors) for a in tr.agents)
    return fulfilled, False


def must_init(triples, xp):
    return {"done": xp.zeros_like(triples[0].agents)}


def must_update(summary, frame, triples, xp):
    return {"done": summary["done"] | xp.any(activations(frame, triples[0]), axis=-1)}


def must_verdict(summary, triples, xp):
    fulfilled = all_agents(summary["done"], triples[0], xp)
    return fulfilled, xp.zeros_like(fulfilled), fulfilled


# mustNot(r, α, κ): V ⇔ ∃ an activation; F ⇔ ¬V.

def must_not_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def _violated_init(triples, xp):
    return {"violated": xp.zeros((), dtype=xp.bool)}


def must_not_update(summary, frame, triples, xp):
    return {"violated": summary["violated"] | any_pair(activations(frame, triples[0]), xp)}


def _not_violated_verdict(summary, triples, xp):
    violated = summary["violated"]
    return ~violated, violated, violated


# use(r, α, κ): V ⇔ ∃ an activation with ¬use(a,b,t); F ⇔ ¬V.

def use_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) and not prefix.use(a, b, t, tr.objects)
                   for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def _wrong_use(frame, triple, xp):
    return any_pair(activations(frame, triple) & ~uses(frame, triple, xp), xp)


def use_update(summary, frame, triples, xp):
    return {"violated": summary["violated"] | _wrong_use(frame, triples[0], xp)}


# mustUse(r, α, κ): V as use; F ⇔ ¬V ∧ ∀a∈A_r ∃b,t act(a,b,t) ∧ use(a,b,t).

def must_use_reference(prefix, triples):
    _, violated = use_reference(prefix, triples)
    (tr,) = triples
    done = all(any(prefix.act(a, b, t) and prefix.use(a, b, t, tr.objects)
                   for b in tr.behaviors for t in prefix.times) for a in tr.agents)
    return (not violated) and done, violated


def must_use_init(triples, xp):
    return {"violated": xp.zeros((), dtype=xp.bool), "done": xp.zeros_like(triples[0].agents)}


def must_use_update(summary, frame, triples, xp):
    (tr,) = triples
    right = xp.any(activations(frame, tr) & uses(frame, tr, xp), axis=-1)
    return {"violated": summary["violated"] | _wrong_use(frame, tr, xp),
            "done": summary["done"] | right}


def must_use_verdict(summary, triples, xp):
    violated = summary["violated"]
    return ~violated & all_agents(summary["done"], triples[0], xp), violated, violated


# mustNotUse(r, α, κ): V ⇔ ∃ an activation with use(a,b,t); F ⇔ ¬V. Unlike mustNot, which
# ignores its art, an activation that uses no object grounded to κ does not violate it.

def must_not_use_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) and prefix.use(a, b, t, tr.objects)
                   for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def must_not_use_update(summary, frame, triples, xp):
    (tr,) = triples
    used = any_pair(activations(frame, tr) & uses(frame, tr, xp), xp)
    return {"violated": summary["violated"] | used}


# at(r, α, κ): V ⇔ ∃ an activation with ¬at(a,t); F ⇔ ¬V.

def at_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) and not prefix.at(a, t, tr.objects)
                   for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def at_update(summary, frame, triples, xp):
    (tr,) = triples
    away = activations(frame, tr) & ~at_target(frame, tr, xp)[..., None]
    return {"violated": summary["violated"] | any_pair(away, xp)}


# mustAt(r, α, κ): F ⇔ ∀a∈A_r ∃b,t act(a,b,t) ∧ at(a,t); never V.

def must_at_reference(prefix, triples):
    (tr,) = triples
    fulfilled = all(any(prefix.act(a, b, t) and prefix.at(a, t, tr.objects)
                        for b in tr.behaviors for t in prefix.times) for a in tr.agents)
    return fulfilled, False


def must_at_update(summary, frame, triples, xp):
    (tr,) = triples
    there = activations(frame, tr) & at_target(frame, tr, xp)[..., None]
    return {"done": summary["done"] | xp.any(there, axis=-1)}


# before(T1, T2), over every pair (a1,b1,a2,b2) ∈ A_r1×B_α1×A_r2×B_α2:
#   V ⇔ ∃ pair, t2: act(a2,b2,t2) ∧ (¬∃t1<t2 act(a1,b1,t1) ∨ ∃t1≥t2 act(a1,b1,t1));
#   F ⇔ ¬V ∧ every pair has both activations.

def before_reference(prefix, triples):
    first, second = triples
    pairs = list(product(first.pairs, second.pairs))
    violated = any(
        prefix.act(a2, b2, t2)
        and (not any(prefix.act(a1, b1, t1) for t1 in range(t2))
             or any(prefix.act(a1, b1, t1) for t1 in range(t2, len(prefix))))
        for (a1, b1), (a2, b2) in pairs for t2 in prefix.times)
    both = all(_ever_active(prefix, a1, b1) and _ever_active(prefix, a2, b2)
               for (a1, b1), (a2, b2) in pairs)
    return (not violated) and both, violated


def _pairwise_init(triples, xp):
    first, second = triples
    return {"violated": xp.zeros((), dtype=xp.bool),
            "seen1": xp.zeros_like(first.pairs), "seen2": xp.zeros_like(second.pairs)}


def before_update(summary, frame, triples, xp):
    first, second = triples
    act1, act2 = activations(frame, first), activations(frame, second)
    # a second-triple activation while some first pair has never been active before now,
    # or a first-triple activation at or after any second-triple activation
    too_early = any_pair(act2, xp) & ~all_pairs(summary["seen1"], first, xp)
    too_late = any_pair(act1, xp) & (any_pair(summary["seen2"], xp) | any_pair(act2, xp))
    return {"violated": summary["violated"] | too_early | too_late,
            "seen1": summary["seen1"] | act1, "seen2": summary["seen2"] | act2}


def _pairwise_verdict(summary, triples, xp):
    first, second = triples
    violated = summary["violated"]
    fulfilled = (~violated & all_pairs(summary["seen1"], first, xp)
                 & all_pairs(summary["seen2"], second, xp))
    return fulfilled, violated, violated


# equals(T1, T2): V ⇔ ∃ pair, t: act(a1,b1,t) ≠ act(a2,b2,t); F ⇔ ¬V ∧ every pair has both
# activations.

def equals_reference(prefix, triples):
    first, second = triples
    pairs = list(product(first.pairs, second.pairs))
    violated = any(prefix.act(a1, b1, t) != prefix.act(a2, b2, t)
                   for (a1, b1), (a2, b2) in pairs for t in prefix.times)
    both = all(_ever_active(prefix, a1, b1) and _ever_active(prefix, a2, b2)
               for (a1, b1), (a2, b2) in pairs)
    return (not violated) and both, violated


def equals_update(summary, frame, triples, xp):
    first, second = triples
    act1, act2 = activations(frame, first), activations(frame, second)
    all1, all2 = all_pairs(frame["active"], first, xp), all_pairs(frame["active"], second, xp)
    # some first pair differs from some second pair at this step
    differs = (any_pair(act1, xp) & ~all2) | (~all1 & any_pair(act2, xp))
    return {"violated": summary["violated"] | differs,
            "seen1": summary["seen1"] | act1, "seen2": summary["seen2"] | act2}


ACTIVE = frozenset({"active"})
BUILTINS = (
    Qualifier("must", 1, ACTIVE, must_reference, must_init, must_update, must_verdict,
              "the role's agents perform the act at least once"),
    Qualifier("mustNot", 1, ACTIVE, must_not_reference, _violated_init, must_not_update,
              _not_violated_verdict,
              "the role's agents never perform the act (whatever the art: it is ignored)"),
    Qualifier("use", 1, ACTIVE | {"used"}, use_reference, _violated_init, use_update,
              _not_violated_verdict, "whenever the act is performed it uses the art"),
    Qualifier("mustUse", 1, ACTIVE | {"used"}, must_use_reference, must_use_init,
              must_use_update, must_use_verdict,
              "must and use joined: performed with the art, never with anything else"),
    Qualifier("mustNotUse", 1, ACTIVE | {"used"}, must_not_use_reference, _violated_init,
              must_not_use_update, _not_violated_verdict,
              "the act is never performed using the art (other uses are allowed)"),
    Qualifier("at", 1, ACTIVE | {"at"}, at_reference, _violated_init, at_update,
              _not_violated_verdict, "whenever the act is performed the agent is at the art"),
    Qualifier("mustAt", 1, ACTIVE | {"at"}, must_at_reference, must_init, must_at_update,
              must_verdict, "every agent of the role performs the act at the art at least once"),
    Qualifier("before", 2, ACTIVE, before_reference, _pairwise_init, before_update,
              _pairwise_verdict, "every first-triple activation precedes every second-triple one"),
    Qualifier("equals", 2, ACTIVE, equals_reference, _pairwise_init, equals_update,
              _pairwise_verdict, "the two triples are active at exactly the same steps"),
)
