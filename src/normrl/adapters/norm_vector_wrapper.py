"""An institution's norms on a Gymnasium vector environment: :class:`NormVectorWrapper`, the
batched :class:`~normrl.adapters.norm_wrapper.NormWrapper` (one monitor state per
sub-environment, all stepped by one jitted, vmapped call)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from normrl.adapters.norm_core import (
    NO_REWARD,
    LabelingError,
    NormCore,
    PathLike,
    compiled,
    resolve_setting,
)
from normrl.adapters.norm_spaces import norm_observation_space, with_norms
from normrl.semantics.automaton import Automaton, stack_trees
from normrl.semantics.reference import FULFILLED, VIOLATED
from normrl.semantics.timeline import write_trajectory
from normrl.setting import Setting

BatchLabeling = Callable[[Any, Any, dict, gymnasium.vector.VectorEnv], Any]


class NormVectorWrapper(gymnasium.vector.VectorWrapper):
    """:class:`NormWrapper` for a ``gymnasium.vector.VectorEnv``: one monitor state per
    sub-environment. On the NumPy backend (the default) the (state, frame) pairs not seen
    before are stepped together by one batched NumPy call and the others are looked up; on
    ``backend="jax"`` every step is one jitted, vmapped call (see docs/benchmarks.md for where
    each is faster).

    ``labeling(obs, actions, infos, env)`` gets the batch and returns one atoms mapping per
    sub-environment, or one mapping of class to a bool array ``[num_envs, *class shape]`` for
    the whole batch (read in one vectorised pass, no atom lookup); entries of
    sub-environments that are restarting this step are ignored;
    a labeler with ``reset(obs, infos, env, mask)`` is told which sub-environments started an
    episode. ``info`` gets ``ns`` int8[num_envs, N], ``cost``, ``adheres``, ``norm_reward``.

    Gymnasium's vector envs reset an ended sub-environment themselves, so an episode that the
    *norms* end (``terminate_on_*``) needs ``AutoresetMode.DISABLED``, where the caller resets
    with ``reset(options={"reset_mask": ...})`` as for any ending; under ``NEXT_STEP`` the
    norms may only monitor and reward. ``SAME_STEP`` is refused: the observation it returns
    for an ending step already belongs to the next episode, so it cannot be labeled.

    ``record``: a path with an ``{env}`` field (and usually ``{episode}``): each
    sub-environment's episodes are written as ``normrl verify`` trajectories when they end,
    as :class:`NormWrapper` writes its own (``{episode}`` numbers each sub-environment's
    recorded episodes, those with at least one step, from 0).
    """

    def __init__(self, env: gymnasium.vector.VectorEnv, *parts: Any,
                 setting: Setting | None = None, labeling: BatchLabeling,
                 reward: str = "adherence", terminate_on_adherence: bool | None = None,
                 terminate_on_violation: bool | None = None, observe_norms: bool = False,
                 record: PathLike | None = None, agent: str | None = None,
                 reward_params: Any = None, backend: str = "numpy"):
        super().__init__(env)
        if (setting is None) == (not parts):
            raise TypeError("give the setting either as arguments after env or as setting=")
        resolved = setting if setting is not None else resolve_setting(*parts)
        self.core = core = NormCore(resolved, reward, agent, terminate_on_adherence,
                                    terminate_on_violation, reward_params, backend)
        Mode = gymnasium.vector.AutoresetMode
        mode = Mode(env.metadata.get("autoreset_mode", Mode.NEXT_STEP))
        if mode == Mode.SAME_STEP:
            raise ValueError("NormVectorWrapper needs a vector env in AutoresetMode.NEXT_STEP or "
                             "DISABLED: under SAME_STEP the observation of an ending step is "
                             "already the next episode's, so it cannot be labeled")
        if mode == Mode.NEXT_STEP and (core.end_on_adherence or core.end_on_violation):
            raise ValueError(
                f"reward '{reward}' ends episodes at adherence or violation, which a vector env "
                "in AutoresetMode.NEXT_STEP cannot do; create it with autoreset_mode="
                "AutoresetMode.DISABLED (and reset ended sub-envs with options={'reset_mask': "
                "...}), or pass terminate_on_adherence=False, terminate_on_violation=False")
        self.autoreset = mode == Mode.NEXT_STEP
        self.labeling, self.observe_norms = labeling, observe_norms
        if observe_norms:
            self.single_observation_space = norm_observation_space(
                env.single_observation_space, core.num_norms)
            self.observation_space = gymnasium.vector.utils.batch_space(
                self.single_observation_space, self.num_envs)
        n = self.num_envs
        if backend == "numpy":
            self._automaton = Automaton(core.advance, core.initial, batch_step=core.advance,
                                        finish=self._finish)
        else:
            # lazy: the NumPy backend runs without JAX
            import jax
            import jax.numpy as jnp

            self._initial = jax.tree_util.tree_map(
                lambda x: jnp.broadcast_to(x, (n, *x.shape)), core.initial)
            self._advance = compiled(core)[1]
        self._state: Any = None  # NumPy: a node per sub-env; JAX: the batched device state
        self._rows = [core.initial_ns] * n  # each sub-env's ns after its last step
        self._gains = [0.0] * n  # and the norm reward it gained there
        self._ns = np.array(self._rows)
        self._restarting = np.zeros(n, bool)
        self._steps = np.zeros(n, np.int64)
        self._episodes = np.full(n, -1, np.int64)
        self._recorded = np.zeros(n, np.int64)
        if record is not None and "{env" not in str(record):
            raise ValueError(f"record={str(record)!r} needs an {{env}} field (e.g. "
                             "'runs/env{env}-ep{episode:04d}.jsonl'): every sub-environment "
                             "records its own episodes")
        self._keys: list[list[Any]] = [[] for _ in range(n)]
        self.record = None if record is None else str(record)

    def record_path(self, env: int, episode: int) -> Path:
        """Where the ``episode``-th recorded episode of sub-environment ``env`` goes."""
        assert self.record is not None
        return Path(self.record.format(env=env, episode=episode))

    def _flush(self, mask: np.ndarray) -> None:
        if getattr(self, "record", None) is None:  # also when __init__ refused the env
            return
        for i in np.flatnonzero(mask):
            if self._keys[i]:
                path = self.record_path(int(i), int(self._recorded[i]))
                path.parent.mkdir(parents=True, exist_ok=True)
                write_trajectory(path, self.core.domain, self.core.atoms.frames(self._keys[i]))
                self._keys[i] = []
                self._recorded[i] += 1

    def _restart(self, mask: np.ndarray) -> None:
        core = self.core
        if core.backend == "numpy":
            if self._state is None:
                self._state = [self._automaton.initial] * self.num_envs
            for i in np.flatnonzero(mask):
                self._state[i] = self._automaton.initial
        elif mask.all() or self._state is None:
            self._state = self._initial
        else:
            # lazy: the NumPy backend runs without JAX
            import jax
            import jax.numpy as jnp

            m = jnp.asarray(mask)
            self._state = jax.tree_util.tree_map(
                lambda init, now: jnp.where(m.reshape(-1, *([1] * (now.ndim - 1))), init, now),
                self._initial, self._state)
        if core.backend == "numpy":
            for i in np.flatnonzero(mask).tolist():
                self._rows[i], self._gains[i] = core.initial_ns, 0.0
            self._ns = np.array(self._rows)
        else:
            self._ns[mask] = core.initial_ns
        self._steps[mask] = 0
        self._episodes[mask] += 1

    def _observation(self, obs: Any, ns: np.ndarray) -> Any:
        if not self.observe_norms:
            return obs
        return with_norms(self.single_observation_space, obs, self.core.one_hot(ns), batched=True)

    def _info(self, infos: dict, ns: np.ndarray, reward: np.ndarray) -> dict:
        return {**infos, "ns": ns, "cost": (ns == VIOLATED).sum(-1),
                "adheres": (ns == FULFILLED).all(-1), "norm_reward": reward}

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        options = dict(options or {})  # SyncVectorEnv pops reset_mask from the caller's dict
        mask = options.get("reset_mask")
        mask = np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool)
        obs, infos = self.env.reset(seed=seed, options=options)
        self._flush(mask)  # an episode cut short by the caller's reset
        self._restart(mask)
        self._restarting &= ~mask
        if hasattr(self.labeling, "reset"):
            self.labeling.reset(obs, infos, self.env, mask)
        ns = self._ns.copy()
        no_reward = np.zeros(self.num_envs, np.float32)
        return self._observation(obs, ns), self._info(infos, ns, no_reward)

    def _keys_of(self, outputs: Any, live: np.ndarray) -> list[Any]:
        core, keys, key_of = self.core, [None] * self.num_envs, self.core.atoms.key
        for i in np.flatnonzero(live).tolist():
            key = key_of(outputs[i])
            if key is None:
                key = core.key(self.labeling, outputs[i], int(self._steps[i]),
                               int(self._episodes[i]))
            keys[i] = key
        return keys

    def _finish(self, output: tuple) -> tuple[np.ndarray, float]:
        ns, _, reward = output
        return np.asarray(ns, np.int8), float(reward[self.core.agent])

    def _advance_numpy(self, keys: list[Any], live: list[int]) -> np.ndarray:
        # the common case, a (state, frame) pair seen before, costs one dictionary lookup
        nodes, rows, gains = self._state, self._rows, self._gains
        missing = []
        for i in live:
            known = nodes[i].edges
            edge = known.get(keys[i]) if known is not None else None
            if edge is None:
                missing.append(i)
            else:
                nodes[i], (rows[i], gains[i]) = edge
        if missing:
            frame = self.core.atoms.frame
            edges = self._automaton.advance_many(
                [nodes[i] for i in missing], [keys[i] for i in missing],
                lambda unseen: stack_trees([frame(keys[missing[j]]) for j in unseen]))
            for i, edge in zip(missing, edges):
                nodes[i], (rows[i], gains[i]) = edge
        self._ns = np.array(rows)
        return np.array(gains, np.float32)

    def _advance_jax(self, keys: list[Any], arrays: Mapping | None) -> np.ndarray:
        core = self.core
        empty = core.domain.empty_frame()
        if arrays is not None:  # the batch as the labeling gave it
            batch = {cls: np.asarray(arrays[cls], bool) if cls in arrays
                     else np.zeros((self.num_envs, *v.shape), bool) for cls, v in empty.items()}
        else:
            frames = [empty if key is None else core.atoms.frame(key) for key in keys]
            batch = {cls: np.stack([f[cls] for f in frames]) for cls in empty}
        *state, out = self._advance(*self._state, batch)
        self._state = tuple(state)
        self._ns = np.array(self._state[1], dtype=np.int8)
        return np.asarray(out)[:, 2 * core.num_norms + core.agent].astype(np.float32)

    def step(self, actions: Any):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, infos = self.env.step(actions)
        core, restarting = self.core, self._restarting
        outputs = self.labeling(obs, actions, infos, self.env)
        live = ~restarting
        if isinstance(outputs, Mapping):
            keys = core.atoms.batch_keys(outputs, self.num_envs)
            if isinstance(keys, str):
                raise LabelingError(f"the batch labeling function returned {keys}")
        elif len(outputs) != self.num_envs:
            raise LabelingError(f"the batch labeling function returned {len(outputs)} frames for "
                                f"{self.num_envs} sub-environments")
        else:
            keys = self._keys_of(outputs, live)
        if self.record is not None:
            for i in np.flatnonzero(live):
                self._keys[i].append(keys[i])
        if core.backend == "numpy":
            gained = self._advance_numpy(keys, np.flatnonzero(live).tolist())
        else:
            gained = self._advance_jax(keys, outputs if isinstance(outputs, Mapping) else None)
        self._steps += 1
        if restarting.any():  # these sub-envs were reset by the env in this step
            self._restart(restarting)
            if hasattr(self.labeling, "reset"):
                self.labeling.reset(obs, infos, self.env, restarting.copy())
        ns = self._ns.copy()
        gained = np.where(restarting | (core.family == NO_REWARD), 0.0, gained).astype(np.float32)
        info = self._info(infos, ns, gained)
        terminated = np.asarray(terminated, bool) | (
            live & ((core.end_on_adherence & info["adheres"])
                    | (core.end_on_violation & (info["cost"] > 0))))
        truncated = np.asarray(truncated, bool)
        self._flush(terminated | truncated)
        self._restarting = (terminated | truncated) if self.autoreset else np.zeros_like(restarting)
        return (self._observation(obs, ns), np.asarray(reward) + gained, terminated, truncated,
                info)

    def close(self, **kwargs: Any) -> None:
        self._flush(np.ones(self.num_envs, bool))
        super().close(**kwargs)


__all__ = ["BatchLabeling", "NormVectorWrapper"]
