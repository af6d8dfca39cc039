"""What :class:`~normrl.adapters.norm_wrapper.NormWrapper` and
:class:`~normrl.adapters.norm_vector_wrapper.NormVectorWrapper` share: the setting, the
monitor and norm reward on the chosen backend, and the labeling function's output read
through precomputed index tables.

On the NumPy backend (the default) one step is the qualifiers' and the reward family's own
code run eagerly, memoised on (state, frame) (:mod:`normrl.semantics.automaton`): a repeated
pair costs a dictionary lookup, an unseen one a few NumPy calls, and nothing compiles. On
the JAX backend it is one jitted call (vmapped in the vector wrapper).
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np

from normrl.domain import ENTITY_KINDS, Domain
from normrl.errors import LabelingError, TrajectoryError
from normrl.monitor import Monitor, MonitorState, step_state
from normrl.rewards import FAMILIES, RewardParams, at_termination, norm_reward, reward_init
from normrl.semantics.automaton import leaves
from normrl.semantics.reference import FULFILLED, STATE_LETTERS, VIOLATED
from normrl.semantics.timeline import frame_from_atoms
from normrl.semantics.xp import numpy_namespace
from normrl.setting import Setting, resolve_setting  # noqa: F401 - the adapters import it from here

NO_REWARD = "none"
BACKENDS = ("numpy", "jax")
PathLike = str | os.PathLike
WORD_BITS = 64
"""A batch frame of up to this many atoms is keyed by one integer."""


def _preview(value: Any, limit: int = 200) -> str:
    try:
        text = json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else repr(v))
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


class AtomIndex:
    """A labeling's atoms as a hashable key and back, without a name search per atom.

    An atom's key is its flat position in the frame (one integer over all classes), found
    through per-kind name tables and remembered per atom; a class given as a bool array
    keys on its bytes and skips the lookup. ``key`` returns None for anything it cannot read,
    so that the caller can report it (:meth:`NormCore.to_frame`)."""

    def __init__(self, domain: Domain):
        self.domain = domain
        self._names = {k: {n: i for i, n in enumerate(domain.names(k))} for k in ENTITY_KINDS}
        self._classes: dict[str, tuple[tuple[str, ...], tuple[int, ...], int]] = {}
        offset = 0
        for cls, signature in domain.classes.items():
            shape = domain.shape(cls)
            self._classes[cls] = (signature, shape, offset)
            offset += int(np.prod(shape, dtype=np.int64))
        self._total = offset
        self._sizes = {cls: int(np.prod(shape)) for cls, (_, shape, _) in self._classes.items()}
        self._batch_buffers: dict[int, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
        self._atoms: dict[str, dict[tuple, int]] = {cls: {} for cls in domain.classes}
        self._slots: dict[int, tuple[str, int]] = {}

    def _position(self, cls: str, atom: tuple) -> int | None:
        signature, shape, offset = self._classes[cls]
        if len(atom) != len(signature):
            return None
        index = []
        for kind, name in zip(signature, atom):
            i = self._names[kind].get(name) if isinstance(name, str) else None
            if i is None:
                return None
            index.append(i)
        position = offset + int(np.ravel_multi_index(index, shape))
        self._atoms[cls][atom] = position
        self._slots[position] = (cls, position - offset)
        return position

    def key(self, atoms: Any) -> Hashable | None:
        if not isinstance(atoms, Mapping):
            return None
        parts: list[Hashable] = []
        append = parts.append
        for cls, values in atoms.items():
            known = self._atoms.get(cls)
            if known is None:
                return None
            kind = type(values)
            if kind is list or kind is tuple:
                for atom in values:
                    position = known.get(atom) if type(atom) is tuple else None
                    if position is None:
                        position = self._lookup(cls, atom)
                        if position is None:
                            return None
                    append(position)
            elif isinstance(values, np.ndarray) and values.shape == self._classes[cls][1]:
                append((cls, values.astype(bool, copy=False).tobytes()))
            else:
                return None
        return frozenset(parts)

    def _lookup(self, cls: str, atom: Any) -> int | None:
        if isinstance(atom, list):
            atom = tuple(atom)
        if not isinstance(atom, tuple):
            return None
        position = self._atoms[cls].get(atom)
        return self._position(cls, atom) if position is None else position

    def batch_keys(self, arrays: Mapping[str, Any], batch: int) -> list[Hashable] | str:
        """Keys of a batch given as ``class -> bool[batch, *shape]`` (a class left out is all
        false), one vectorised pass; or what is wrong with it. A frame of at most 64 atoms is
        keyed by an integer (atom ``j`` is bit ``j``), a larger one by its packed bits."""
        classes = self._classes
        for cls, values in arrays.items():
            known = classes.get(cls)
            if known is None:
                return f"unknown class '{cls}'; expected one of {', '.join(classes)}"
            shape = known[1]
            if np.shape(values) != (batch, *shape):
                return (f"class '{cls}' given as an array of shape {np.shape(values)}; a batch "
                        f"of {batch} frames of '{cls}' is {(batch, *shape)}")
        buffers = self._batch_buffers.get(batch)
        if buffers is None:  # bits padded to whole words, and an all-false block per class
            width = -(-self._total // WORD_BITS) * WORD_BITS
            buffers = self._batch_buffers[batch] = (
                np.zeros((batch, width), bool),
                {cls: np.zeros((batch, size), bool) for cls, size in self._sizes.items()})
        bits, absent = buffers
        np.concatenate([absent[cls] if values is None else np.asarray(values).reshape(batch, -1)
                        for cls, values in ((c, arrays.get(c)) for c in classes)],
                       axis=1, out=bits[:, :self._total], casting="unsafe")
        packed = np.packbits(bits, axis=1, bitorder="little")
        if self._total <= WORD_BITS:
            return packed.view(np.uint64).ravel().tolist()
        return packed.view(np.dtype((np.void, packed.shape[1]))).ravel().tolist()

    def _bits(self, key: Hashable) -> np.ndarray:
        if isinstance(key, int):
            return ((key >> np.arange(self._total, dtype=np.uint64)) & 1).astype(bool)
        bits = np.unpackbits(np.frombuffer(key, np.uint8), bitorder="little")
        return bits[:self._total].astype(bool)

    def _frame_of_bits(self, key: Hashable) -> dict[str, np.ndarray]:
        bits = self._bits(key)
        return {cls: bits[offset:offset + self._sizes[cls]].reshape(shape)
                for cls, (_, shape, offset) in self._classes.items()}

    def frames(self, keys: list[Hashable]) -> list[dict[str, np.ndarray]]:
        """The frames of a run of keys, each distinct one built once."""
        built: dict[Hashable, dict[str, np.ndarray]] = {}
        return [built[k] if k in built else built.setdefault(k, self.frame(k)) for k in keys]

    def frame(self, key: Hashable) -> dict[str, np.ndarray]:
        if isinstance(key, (int, bytes)):
            return self._frame_of_bits(key)
        frame = self.domain.empty_frame()
        for part in key:
            if isinstance(part, tuple):
                cls, raw = part
                frame[cls] = np.frombuffer(raw, dtype=bool).reshape(frame[cls].shape).copy()
            else:
                cls, flat = self._slots[part]
                frame[cls].reshape(-1)[flat] = True
        return frame


class NormCore:
    """The setting, the monitor's program and masks, the reward parameters, the labeling
    check and one step of monitor + norm reward on ``backend``."""

    def __init__(self, setting: Setting, reward: str, agent: str | None,
                 terminate_on_adherence: bool | None, terminate_on_violation: bool | None,
                 reward_params: Any = None, backend: str = "numpy"):
        if reward != NO_REWARD and reward not in FAMILIES:
            raise ValueError(f"unknown reward family '{reward}'; expected one of "
                             f"{', '.join(FAMILIES)} or '{NO_REWARD}' (monitor only)")
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend '{backend}'; expected one of {', '.join(BACKENDS)}")
        self.setting, self.domain, self.family = setting, setting.domain, reward
        self.backend = backend
        masks = setting.masks  # checks admissibility once, here
        self.monitor = Monitor(setting.institution, backend=backend)
        xp = self.xp = self.monitor.xp
        self.num_norms = self.monitor.num_norms
        family = "adherence" if reward == NO_REWARD else reward
        if reward_params is None:
            reward_params = RewardParams.for_family(family, self.num_norms, backend=backend)
        self.params = RewardParams(*(xp.asarray(x) for x in reward_params))
        # the termination's share of the potential-based shaping, on NumPy whatever the
        # backend: it runs only where an episode terminates, outside the memoised step
        self._ending = RewardParams(*(np.asarray(x) for x in self.params))
        self.shapes_potential = reward != NO_REWARD and bool(self._ending.potential != 0)
        self.norm_agents = self.monitor.norm_agents(masks)
        role_agents = np.asarray(masks.role).any(axis=0)
        self.role_agents = xp.asarray(role_agents)
        self.initial_state = self.monitor.init(masks)
        self.initial_carry = reward_init(self.initial_state.ns, xp)
        self.initial_ns = np.asarray(self.initial_state.ns)
        state = self.initial_state
        self.initial = (state.summaries, state.ns, state.final, self.initial_carry)
        self.initial_info = self.info(self.initial_ns, np.zeros(self.num_norms, bool), 0.0)
        self.atoms = AtomIndex(self.domain)
        # docs/semantics.md §5: every family ends at adherence, restart_after_violation also at v
        shaped = reward != NO_REWARD
        self.end_on_adherence = shaped if terminate_on_adherence is None else terminate_on_adherence
        self.end_on_violation = (reward == "restart_after_violation"
                                 if terminate_on_violation is None else terminate_on_violation)
        if agent is None:
            grounded = np.flatnonzero(role_agents)
            self.agent = int(grounded[0]) if grounded.size else 0
        elif agent in self.domain.agents:
            self.agent = self.domain.agents.index(agent)
        else:
            raise ValueError(f"unknown agent '{agent}'; the domain '{self.domain.name}' has "
                             f"{', '.join(self.domain.agents)}")

    def advance(self, state: tuple, frame: Mapping[str, Any]) -> tuple[tuple, tuple]:
        """One step of monitor and norm reward on the core's backend, written once: with a
        leading batch axis on ``state`` and ``frame`` it steps a batch (NumPy)."""
        summaries, ns, final, carry = state
        after, ns_after, final_after = step_state(
            self.monitor.program, MonitorState(self.initial_state.triples, summaries, ns, final),
            frame, self.xp)
        carry, reward, _ = norm_reward(self.params, carry, ns, ns_after, self.norm_agents,
                                       self.role_agents, self.xp)
        return (after.summaries, ns_after, final_after, carry), (ns_after, final_after, reward)

    def at_termination(self, reward: Any, ns: Any, terminated: Any) -> np.ndarray:
        """float32[..., A]: each agent's norm ``reward`` of a step into ``ns`` with ``Phi`` of
        ``ns`` set to 0 where the episode ``terminated`` (:func:`normrl.rewards.at_termination`)."""
        return at_termination(self._ending, np.asarray(reward, np.float32), np.asarray(ns),
                              np.asarray(self.norm_agents), terminated, numpy_namespace())

    def agent_at_termination(self, gained: Any, ns: Any, terminated: Any = True) -> Any:
        """The wrapper's agent's norm reward ``gained`` (a float, or float32[E] with ``ns``
        [E, N]) with ``Phi`` of ``ns`` set to 0 where the episode ``terminated``."""
        if not self.shapes_potential:
            return gained
        gained = np.asarray(gained, np.float32)
        reward = np.zeros(gained.shape + np.shape(self.norm_agents)[-1:], np.float32)
        reward[..., self.agent] = gained
        return self.at_termination(reward, ns, terminated)[..., self.agent]

    def key(self, labeling: Any, atoms: Any, step: int, episode: int) -> Hashable:
        """The labeling's output as a frame key: the index's fast path (:class:`AtomIndex`),
        else the full check, which gives the one LabelingError (naming ``labeling``, the step and
        the episode) whatever the backend. Every wrapper's step goes through here."""
        key = self.atoms.key(atoms)
        if key is None:  # the full check: a LabelingError, or a frame in a form the index skips
            frame = self.to_frame(labeling, atoms, step, episode)
            key = frozenset((cls, values.tobytes()) for cls, values in frame.items())
        return key

    def to_frame(self, labeling: Any, atoms: Any, step: int, episode: int) -> dict[str, np.ndarray]:
        """The labeling function's output as a frame; one clear error if it is not one."""
        name = getattr(labeling, "__qualname__", type(labeling).__name__)
        failed = None
        try:
            if not isinstance(atoms, Mapping):
                raise TrajectoryError(f"expected a dict mapping classes to atoms, got "
                                      f"{type(atoms).__name__}")
            frame = self.domain.empty_frame()
            for failed, values in atoms.items():
                frame[failed] = self._class_frame(failed, values)[failed]
        except TrajectoryError as exc:
            raise LabelingError(
                f"labeling function {name} returned {_preview(atoms)} at step {step} of episode "
                f"{episode}: {exc.message}. Expected one line of a `normrl verify` trajectory: a "
                f"dict mapping a class of domain '{self.domain.name}' "
                f"({', '.join(self.domain.classes)}) to a list of its true atoms, e.g. "
                f"{json.dumps(self.example(failed))}") from None
        return frame

    def _class_frame(self, cls: Any, values: Any) -> dict[str, np.ndarray]:
        if isinstance(values, np.ndarray):
            frame = self.domain.empty_frame()
            if cls not in frame or values.shape != frame[cls].shape:
                raise TrajectoryError(f"class '{cls}' given as an array of shape "
                                      f"{values.shape}; the domain's '{cls}' is "
                                      f"{self.domain.shape(cls) if cls in frame else 'unknown'}")
            frame[cls] = values.astype(bool)
            return frame
        if isinstance(values, (list, tuple)):
            values = [list(a) if isinstance(a, tuple) else a for a in values]
        return frame_from_atoms(self.domain, {cls: values}, path="", line=None)

    def example(self, cls: Any = None) -> dict[str, list[list[str]]]:
        """One true atom of ``cls`` (``active`` if it is not a class of the domain)."""
        cls = cls if cls in self.domain.classes else "active"
        return {cls: [[self.domain.names(kind)[0] for kind in self.domain.classes[cls]]]}

    def one_hot(self, ns: np.ndarray) -> np.ndarray:
        return np.eye(3, dtype=np.float32)[ns.astype(np.int64)].reshape(*ns.shape[:-1], -1)

    def info(self, ns: np.ndarray, final: np.ndarray, norm_reward: Any) -> dict[str, Any]:
        """The norm entries of a step's ``info``: small, and cheap to deep-copy (SB3's
        ``DummyVecEnv`` deep-copies every step's infos), so the arrays are :func:`frozen`
        and the letters one string."""
        ns = frozen(ns, np.int8)
        letters = "".join(STATE_LETTERS[s] for s in ns.tolist())
        return {"ns": ns, "ns_letters": letters,
                "ns_final": frozen(final, bool), "cost": int((ns == VIOLATED).sum()),
                "adheres": bool((ns == FULFILLED).all()), "norm_reward": float(norm_reward)}


class FrozenArray(np.ndarray):
    """A read-only array that ``copy.copy`` and ``copy.deepcopy`` return as it is (a
    writable one, made from it by ``copy()`` or ``astype``, copies as usual); what NumPy
    computes from it is a plain array."""

    def __copy__(self) -> np.ndarray:
        return self if not self.flags.writeable else np.ndarray.__copy__(self)

    def __deepcopy__(self, memo: dict) -> np.ndarray:
        return self if not self.flags.writeable else np.ndarray.__deepcopy__(self, memo)

    def __array_wrap__(self, array: np.ndarray, context: Any = None,
                       return_scalar: bool = False) -> Any:
        return array[()] if return_scalar else array.view(np.ndarray)


def frozen(values: Any, dtype: Any) -> FrozenArray:
    """``values`` as a new read-only :class:`FrozenArray` of ``dtype``."""
    out = np.array(values, dtype).view(FrozenArray)
    out.flags.writeable = False
    return out


class StepInfo(dict):
    """A wrapper's ``info``: a plain dict whose deep copy skips what needs no copying, the
    immutable values (numbers, strings, read-only :class:`FrozenArray`), and deep-copies the
    rest (the inner environment's entries) as ``copy.deepcopy`` does."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict) -> StepInfo:
        out = StepInfo()
        memo[id(self)] = out
        for key, value in self.items():
            kind = type(value)
            if kind in _IMMUTABLE or (kind is FrozenArray and not value.flags.writeable):
                out[key] = value
            else:
                out[copy.deepcopy(key, memo)] = copy.deepcopy(value, memo)
        return out


_IMMUTABLE = frozenset({int, float, bool, str, type(None)})


def constants_key(core: NormCore) -> tuple:
    """What a step of ``core`` depends on besides (state, frame), as a hashable key: the
    monitor's program, triple masks and reward parameters (two cores with equal keys step
    alike)."""
    parts = leaves((core.initial_state.triples, core.params, core.norm_agents, core.role_agents))
    return (core.monitor.program,
            tuple((np.asarray(x).tobytes(), np.shape(x), np.asarray(x).dtype.str) for x in parts))


def compiled(core: NormCore) -> tuple[Callable, Callable]:
    """JAX backend: :meth:`NormCore.advance` jitted, single and vmapped, with the constants
    (triple masks, reward parameters) baked in rather than passed, since each argument leaf
    costs dispatch time on every step; the cache makes the copies of an environment in a
    vector env compile once. Returns one array (ns, final, reward) instead of three."""
    # lazy: the NumPy backend runs without JAX
    import jax
    import jax.numpy as jnp

    leaves = jax.tree_util.tree_leaves((core.initial_state.triples, core.params,
                                        core.norm_agents, core.role_agents))
    key = (core.monitor.program, tuple((np.asarray(x).tobytes(), np.shape(x)) for x in leaves))
    if key in _COMPILED:
        return _COMPILED[key]

    def advance(summaries, ns, final, carry, frame):
        state, (ns_after, final_after, reward) = core.advance((summaries, ns, final, carry), frame)
        out = jnp.concatenate([ns_after.astype(jnp.float32), final_after.astype(jnp.float32),
                               reward])
        return (*state, out)

    _COMPILED[key] = (jax.jit(advance), jax.jit(jax.vmap(advance)))
    return _COMPILED[key]


_COMPILED: dict[tuple, tuple[Callable, Callable]] = {}
