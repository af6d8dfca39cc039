"""The built-in qualifiers (docs/semantics.md §4), each as its literal reference rule beside
its incremental monitor.

Reference rules take a :class:`~normrl.semantics.reference.Prefix` and
:class:`~normrl.semantics.reference.GroundedTriple` s and return ``(F, V)``. Monitors keep
a summary of a few booleans per grounded agent or (agent, behavior) pair; ``update``
folds in one frame, ``verdict`` reads ``(F, V, final)`` off the summary, where ``final``
means no continuation of the prefix can change the verdict.
"""

from __future__ import annotations

from itertools import product

from normrl._lazy import jnp
from normrl.semantics.ops import activations, all_agents, all_pairs, at_target, uses
from normrl.semantics.qualifiers import Qualifier



def _ever_active(prefix, a, b):
    return any(prefix.act(a, b, t) for t in prefix.times)


# must(r, α, κ): F ⇔ ∀a∈A_r ∃b∈B_α ∃t act(a,b,t); never V.

def must_reference(prefix, triples):
    (tr,) = triples
    fulfilled = all(any(_ever_active(prefix, a, b) for b in tr.behaviors) for a in tr.agents)
    return fulfilled, False


def must_init(triples):
    return {"done": jnp.zeros_like(triples[0].agents)}


def must_update(summary, frame, triples):
    return {"done": summary["done"] | jnp.any(activations(frame, triples[0]), axis=1)}


def must_verdict(summary, triples):
    fulfilled = all_agents(summary["done"], triples[0])
    return fulfilled, jnp.zeros_like(fulfilled), fulfilled


# mustNot(r, α, κ): V ⇔ ∃ an activation; F ⇔ ¬V.

def must_not_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def _violated_init(triples):
    return {"violated": jnp.zeros((), dtype=bool)}


def must_not_update(summary, frame, triples):
    return {"violated": summary["violated"] | jnp.any(activations(frame, triples[0]))}


def _not_violated_verdict(summary, triples):
    violated = summary["violated"]
    return ~violated, violated, violated


# use(r, α, κ): V ⇔ ∃ an activation with ¬use(a,b,t); F ⇔ ¬V.

def use_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) and not prefix.use(a, b, t, tr.objects)
                   for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def _wrong_use(frame, triple):
    return jnp.any(activations(frame, triple) & ~uses(frame, triple))


def use_update(summary, frame, triples):
    return {"violated": summary["violated"] | _wrong_use(frame, triples[0])}


# mustUse(r, α, κ): V as use; F ⇔ ¬V ∧ ∀a∈A_r ∃b,t act(a,b,t) ∧ use(a,b,t).

def must_use_reference(prefix, triples):
    _, violated = use_reference(prefix, triples)
    (tr,) = triples
    done = all(any(prefix.act(a, b, t) and prefix.use(a, b, t, tr.objects)
                   for b in tr.behaviors for t in prefix.times) for a in tr.agents)
    return (not violated) and done, violated


def must_use_init(triples):
    return {"violated": jnp.zeros((), dtype=bool), "done": jnp.zeros_like(triples[0].agents)}


def must_use_update(summary, frame, triples):
    (tr,) = triples
    right = jnp.any(activations(frame, tr) & uses(frame, tr), axis=1)
    return {"violated": summary["violated"] | _wrong_use(frame, tr), "done": summary["done"] | right}


def must_use_verdict(summary, triples):
    violated = summary["violated"]
    return ~violated & all_agents(summary["done"], triples[0]), violated, violated


# at(r, α, κ): V ⇔ ∃ an activation with ¬at(a,t); F ⇔ ¬V.

def at_reference(prefix, triples):
    (tr,) = triples
    violated = any(prefix.act(a, b, t) and not prefix.at(a, t, tr.objects)
                   for a, b in tr.pairs for t in prefix.times)
    return not violated, violated


def at_update(summary, frame, triples):
    (tr,) = triples
    away = activations(frame, tr) & ~at_target(frame, tr)[:, None]
    return {"violated": summary["violated"] | jnp.any(away)}


# mustAt(r, α, κ): F ⇔ ∀a∈A_r ∃b,t act(a,b,t) ∧ at(a,t); never V.

def must_at_reference(prefix, triples):
    (tr,) = triples
    fulfilled = all(any(prefix.act(a, b, t) and prefix.at(a, t, tr.objects)
                        for b in tr.behaviors for t in prefix.times) for a in tr.agents)
    return fulfilled, False


def must_at_update(summary, frame, triples):
    (tr,) = triples
    there = activations(frame, tr) & at_target(frame, tr)[:, None]
    return {"done": summary["done"] | jnp.any(there, axis=1)}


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


def _pairwise_init(triples):
    first, second = triples
    return {"violated": jnp.zeros((), dtype=bool),
            "seen1": jnp.zeros_like(first.pairs), "seen2": jnp.zeros_like(second.pairs)}


def before_update(summary, frame, triples):
    first, second = triples
    act1, act2 = activations(frame, first), activations(frame, second)
    # a second-triple activation while some first pair has never been active before now,
    # or a first-triple activation at or after any second-triple activation
    too_early = jnp.any(act2) & ~all_pairs(summary["seen1"], first)
    too_late = jnp.any(act1) & (jnp.any(summary["seen2"]) | jnp.any(act2))
    return {"violated": summary["violated"] | too_early | too_late,
            "seen1": summary["seen1"] | act1, "seen2": summary["seen2"] | act2}


def _pairwise_verdict(summary, triples):
    first, second = triples
    violated = summary["violated"]
    fulfilled = ~violated & all_pairs(summary["seen1"], first) & all_pairs(summary["seen2"], second)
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


def equals_update(summary, frame, triples):
    first, second = triples
    act1, act2 = activations(frame, first), activations(frame, second)
    all1, all2 = all_pairs(frame["active"], first), all_pairs(frame["active"], second)
    # some first pair differs from some second pair at this step
    differs = (jnp.any(act1) & ~all2) | (~all1 & jnp.any(act2))
    return {"violated": summary["violated"] | differs,
            "seen1": summary["seen1"] | act1, "seen2": summary["seen2"] | act2}


ACTIVE = frozenset({"active"})
BUILTINS = (
    Qualifier("must", 1, ACTIVE, must_reference, must_init, must_update, must_verdict,
              "the role's agents perform the act at least once"),
    Qualifier("mustNot", 1, ACTIVE, must_not_reference, _violated_init, must_not_update,
              _not_violated_verdict, "the role's agents never perform the act"),
    Qualifier("use", 1, ACTIVE | {"used"}, use_reference, _violated_init, use_update,
              _not_violated_verdict, "whenever the act is performed it uses the art"),
    Qualifier("mustUse", 1, ACTIVE | {"used"}, must_use_reference, must_use_init,
              must_use_update, must_use_verdict,
              "must and use joined: performed with the art, never with anything else"),
    Qualifier("at", 1, ACTIVE | {"at"}, at_reference, _violated_init, at_update,
              _not_violated_verdict, "whenever the act is performed the agent is at the art"),
    Qualifier("mustAt", 1, ACTIVE | {"at"}, must_at_reference, must_init, must_at_update,
              must_verdict, "every agent of the role performs the act at the art at least once"),
    Qualifier("before", 2, ACTIVE, before_reference, _pairwise_init, before_update,
              _pairwise_verdict, "every first-triple activation precedes every second-triple one"),
    Qualifier("equals", 2, ACTIVE, equals_reference, _pairwise_init, equals_update,
              _pairwise_verdict, "the two triples are active at exactly the same steps"),
)
