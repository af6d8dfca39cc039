"""A qualifier's monitor tried once on NumPy when it is registered, so that one that cannot
run there fails with its name at registration, not at its first step.

It runs ``init``, ``update`` and ``verdict`` on small fixed masks and frames (2 agents,
3 behaviors, 4 objects: distinct sizes, so a reduction over the wrong axis shows in the
shapes), one frame at a time and as a batch of three, and checks that

* every function it calls is in the array namespace (:mod:`.xp`) and exists on NumPy;
* it returns NumPy values on NumPy (a qualifier that calls ``jax.numpy`` itself does not);
* ``update`` returns new arrays rather than changing its summary in place;
* the batch gives, frame by frame, what the single frames give (trailing-axis reductions).

A qualifier that reads classes beyond ``active``, ``used`` and ``at`` (whose shapes only a
domain knows) is tried on its first NumPy step instead.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from normrl.errors import QualifierError
from normrl.semantics.automaton import leaves
from normrl.semantics.automaton import stack_trees as _stack
from normrl.semantics.ops import TripleMasks
from normrl.semantics.xp import numpy_namespace

KNOWN = frozenset({"active", "used", "at"})
AGENTS, BEHAVIORS, OBJECTS, BATCH = 2, 3, 4, 3


def _pattern(shape: tuple[int, ...], seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random(shape) < 0.5


def _triples(arity: int) -> tuple[TripleMasks, ...]:
    return tuple(TripleMasks(_pattern((AGENTS,), 10 + i) | np.eye(AGENTS, dtype=bool)[i % 2],
                             _pattern((BEHAVIORS,), 20 + i) | (np.arange(BEHAVIORS) == i),
                             _pattern((OBJECTS,), 30 + i) | (np.arange(OBJECTS) == i))
                 for i in range(arity))


def _frame(seed: int) -> dict[str, np.ndarray]:
    return {"active": _pattern((AGENTS, BEHAVIORS), seed),
            "used": _pattern((AGENTS, BEHAVIORS, OBJECTS), seed + 1),
            "at": _pattern((AGENTS, OBJECTS), seed + 2)}


def _from_jax(value: Any) -> bool:
    return type(value).__module__.split(".")[0] in ("jax", "jaxlib")


def try_on_numpy(qualifier: Any) -> None:
    """Raise :class:`QualifierError` naming the qualifier and the cause if its monitor cannot
    run on the NumPy backend."""
    if not qualifier.reads <= KNOWN:
        return
    name, xp = qualifier.name, numpy_namespace()
    triples = _triples(qualifier.arity)

    def call(what: str, function: Callable, *args: Any) -> Any:
        try:
            result = function(*args, triples, xp)
        except AttributeError as exc:
            missing = getattr(exc, "name", None) or str(exc)
            raise QualifierError(f"qualifier '{name}': {what} uses '{missing}', which the "
                                 f"NumPy backend lacks ({exc})") from None
        except Exception as exc:  # noqa: BLE001 - any failure is reported with its qualifier
            raise QualifierError(f"qualifier '{name}': {what} fails on the NumPy backend: "
                                 f"{type(exc).__name__}: {exc}") from None
        if any(_from_jax(leaf) for leaf in leaves(result)):
            raise QualifierError(f"qualifier '{name}': {what} returned a JAX array on the NumPy "
                                 "backend; write it with the array namespace `xp` it is handed "
                                 "(xp.any, xp.zeros_like, ...) instead of jax.numpy")
        return result

    summary = call("init", qualifier.init)
    # the first frame is empty, so that a reduction over the batch shows in the values too
    frames = [{c: v & (i > 0) for c, v in _frame(40 + 3 * i).items()} for i in range(BATCH)]
    singles = []
    for frame in frames:
        before = [np.array(leaf, copy=True) for leaf in leaves(summary)]
        updated = call("update", qualifier.update, summary, frame)
        if any(not np.array_equal(b, np.asarray(a)) for b, a in zip(before, leaves(summary))):
            raise QualifierError(f"qualifier '{name}': update changed its summary in place; "
                                 "return new arrays (NumPy arrays are mutable, `|=` writes "
                                 "into them)")
        singles.append((updated, call("verdict", qualifier.verdict, updated)))
    batch = {cls: np.stack([f[cls] for f in frames]) for cls in frames[0]}
    updated = call("update", qualifier.update, _stack([summary] * BATCH), batch)
    together = (updated, call("verdict", qualifier.verdict, updated))
    expected = leaves(_stack(singles))
    got = leaves(together)
    if len(got) != len(expected) or any(
            np.shape(g) != np.shape(e) or not np.array_equal(g, e) for g, e in zip(got, expected)):
        raise QualifierError(f"qualifier '{name}': on a batch of frames (a leading axis, as the "
                             "NumPy backend steps many environments) it differs from one frame "
                             "at a time; reduce over trailing axes (axis=-1, x[..., None]) "
                             "rather than leading ones (axis=1, x[:, None])")
