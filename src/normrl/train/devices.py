"""Trials on every CPU core: the seed axis split over XLA host devices.

XLA's CPU backend runs one program on one thread for ops as small as PPO's (64- or
256-wide layers), so a run of ten vmapped trials used one core of two. Given several
*host devices* (``--xla_force_host_platform_device_count``), XLA runs one program per device
at the same time; :func:`seed_mesh` and :func:`shard_over_seeds` split the seed axis over
them, and the trials, which share nothing, run side by side with no communication.

The device count must be set before JAX starts its CPU backend, so the ``normrl`` command
does it first thing (:func:`request_host_devices`): one device per core this process may
use, or ``NORMRL_CPU_DEVICES``; a count already in ``XLA_FLAGS`` is left as it is. A
library user sets ``XLA_FLAGS`` themselves, or calls :func:`request_host_devices` before
importing JAX.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from normrl.errors import NormrlError

FLAG = "--xla_force_host_platform_device_count"
ENV_VAR = "NORMRL_CPU_DEVICES"


def usable_cores() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def request_host_devices(environ: dict[str, str] | None = None) -> int | None:
    """Ask XLA for one CPU device per usable core (or ``NORMRL_CPU_DEVICES``). Returns the
    count asked for, or None when nothing was changed: the flag was already given, one device
    was wanted, or JAX is imported already (its backend may have started, and a process
    whose devices change half-way would compile programs for devices it does not have)."""
    environ = os.environ if environ is None else environ
    wanted = environ.get(ENV_VAR, "").strip()
    if wanted and (not wanted.isdigit() or int(wanted) < 1):
        raise NormrlError(f"{ENV_VAR}={wanted!r}: expected a whole number of CPU devices, "
                          "at least 1")
    count = int(wanted) if wanted else usable_cores()
    flags = environ.get("XLA_FLAGS", "")
    if count <= 1 or FLAG in flags or "jax" in sys.modules:
        return None
    environ["XLA_FLAGS"] = f"{flags} {FLAG}={count}".strip()
    return count


def devices_for(seeds: int, available: int) -> int:
    """The most devices, of ``available``, that share ``seeds`` trials evenly."""
    return max(n for n in range(1, min(available, seeds) + 1) if seeds % n == 0)


def even_mesh(size: int, axis: str):
    """A one-axis mesh named ``axis`` over as many of the default backend's devices as divide
    ``size`` evenly (so each device holds the same share), or None for one device."""
    # lazy: the normrl command starts without JAX
    import jax
    from jax.sharding import Mesh

    devices = jax.devices()
    count = devices_for(size, len(devices))
    if count == 1:
        return None
    return Mesh(devices[:count], (axis,))


def seed_mesh(seeds: int):
    """:func:`even_mesh` over the trials (axis ``"seed"``)."""
    return even_mesh(seeds, "seed")


def shard_axis(tree: Any, mesh, axis: int = 0) -> Any:
    """``tree`` placed with axis ``axis`` of every leaf split over ``mesh``'s one axis."""
    if mesh is None:
        return tree
    # lazy: the normrl command starts without JAX
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    spec = PartitionSpec(*(None,) * axis, mesh.axis_names[0])
    return jax.device_put(tree, NamedSharding(mesh, spec))


def shard_over_seeds(tree: Any, mesh) -> Any:
    """``tree`` (leading seed axis on every leaf) placed with its seeds split over ``mesh``."""
    return shard_axis(tree, mesh, 0)


def mesh_size(mesh) -> int:
    return 1 if mesh is None else int(mesh.devices.size)
