"""The array namespace qualifiers, :mod:`.ops` and the reward families are written against.

Every ``init``, ``update`` and ``verdict`` receives ``xp``, in the style of the array API
standard: ``xp.any``, ``xp.zeros_like``, ``xp.where``... The same definition then runs on
NumPy (``numpy_namespace()``, for per-step Python use: no dispatch, no compilation) and on
JAX (``jax_namespace()``, for ``jit``/``vmap``/``lax.scan``).

An ``xp`` holds only the functions both libraries provide with the same meaning (listed in
:data:`FUNCTIONS` and :data:`DTYPES`); anything else raises ``AttributeError`` naming the
function, so a qualifier that needs something NumPy lacks is refused when it is registered
rather than at its first step.

Code written against ``xp`` reduces over the trailing axes (``axis=-1``, ``x[..., None]``):
the NumPy backend steps many sub-environments at once by handing it frames and summaries
with a leading batch axis (the triple masks stay unbatched).
"""

from __future__ import annotations

import itertools
from functools import cache
from types import ModuleType
from typing import Any

import numpy as np

FUNCTIONS = (
    "abs", "all", "any", "arange", "argmax", "argmin", "asarray", "broadcast_to", "clip",
    "concatenate", "count_nonzero", "cumsum", "equal", "expand_dims", "eye", "full",
    "full_like", "greater", "greater_equal", "less", "less_equal", "logical_and",
    "logical_not", "logical_or", "logical_xor", "max", "maximum", "min", "minimum",
    "not_equal", "ones", "ones_like", "prod", "reshape", "stack", "sum", "take", "where",
    "zeros", "zeros_like",
)
DTYPES = ("bool", "int8", "int32", "uint8", "float32")
BACKENDS = ("numpy", "jax")
UNROLLED_SUM_SIZE = 16
"""On JAX, a float ``xp.sum`` over at most this many elements per result is a chain of adds:
XLA's CPU backend hands float reductions to a library kernel (YNNPACK) whose cost on a batch of
small rows (4096 rows of 3, the norm reward's sum over norms) is tens of times the adds'."""


class ArrayNamespace:
    """One backend's functions under the common names (``xp.name`` is ``"numpy"`` or ``"jax"``)."""

    def __init__(self, name: str, functions: dict[str, Any]):
        self.name = name
        self.__dict__.update(functions)

    def __getattr__(self, attribute: str) -> Any:
        raise AttributeError(
            f"xp.{attribute} is not in normrl's array namespace (the functions NumPy and JAX "
            f"both provide: {', '.join(FUNCTIONS)})", name=attribute, obj=self)

    def __repr__(self) -> str:
        return f"<array namespace {self.name}>"


def _common(module: ModuleType, name: str, **faster: Any) -> ArrayNamespace:
    functions = {f: getattr(module, f) for f in FUNCTIONS}
    functions.update({d: getattr(module, d + "_" if d == "bool" else d) for d in DTYPES})
    functions.update(faster)
    return ArrayNamespace(name, functions)


@cache
def numpy_namespace() -> ArrayNamespace:
    """NumPy, with the reductions and ``stack`` of small boolean arrays taken by their fast
    paths (``np.any`` goes through a Python wrapper that costs more than the work)."""
    def any_(x, axis=None):
        x = np.asarray(x)
        return np.logical_or.reduce(x, axis=axis) if x.dtype == np.bool_ else np.any(x, axis)

    def all_(x, axis=None):
        x = np.asarray(x)
        return np.logical_and.reduce(x, axis=axis) if x.dtype == np.bool_ else np.all(x, axis)

    def stack(arrays, axis=0):
        return np.array(arrays) if axis == 0 else np.stack(arrays, axis)

    return _common(np, "numpy", any=any_, all=all_, stack=stack)


@cache
def jax_namespace() -> ArrayNamespace:
    """JAX, with float sums over a few elements unrolled into adds (:data:`UNROLLED_SUM_SIZE`),
    which fuse into the surrounding loop."""
    # lazy: keeps import normrl free of JAX
    import jax.numpy as jnp

    def sum_(x, axis=None, **options):
        x = jnp.asarray(x)
        axes = range(x.ndim) if axis is None else np.atleast_1d(axis).tolist()
        axes = sorted({a % x.ndim for a in axes})
        size = int(np.prod([x.shape[a] for a in axes], dtype=int))
        wide_float = jnp.issubdtype(x.dtype, jnp.floating) and x.dtype.itemsize >= 4
        if options or not wide_float or not 0 < size <= UNROLLED_SUM_SIZE:
            return jnp.sum(x, axis=axis, **options)
        # one slice per element of the reduced axes, added up in index order
        picks = itertools.product(*(range(n) if a in axes else (slice(None),)
                                    for a, n in enumerate(x.shape)))
        total = None
        for pick in picks:
            total = x[pick] if total is None else total + x[pick]
        return total

    return _common(jnp, "jax", sum=sum_)


def namespace(backend: str) -> ArrayNamespace:
    """``"numpy"`` or ``"jax"``; JAX is imported only for the latter."""
    if backend == "numpy":
        return numpy_namespace()
    if backend == "jax":
        return jax_namespace()
    raise ValueError(f"unknown backend '{backend}'; expected one of {', '.join(BACKENDS)}")
