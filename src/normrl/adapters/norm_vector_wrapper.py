"""An institution's norms on a Gymnasium vector environment: :class:`NormVectorWrapper`, the
batched :class:`~normrl.adapters.norm_wrapper.NormWrapper` (one monitor state per
sub-environment, all stepped by a few gathers from a transition table, or by one jitted,
vmapped call)."""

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
from normrl.semantics.automaton import Table
from normrl.semantics.reference import FULFILLED, VIOLATED
from normrl.semantics.timeline import write_trajectory
from normrl.setting import Setting

BatchLabeling = Callable[[Any, Any, dict, gymnasium.vector.VectorEnv], Any]


class NormVectorWrapper(gymnasium.vector.VectorWrapper):
    """:class:`NormWrapper` for a ``gymnasium.vector.VectorEnv``: one monitor state per
    sub-environment. On the NumPy backend (the default) the batch is stepped by gathers from
    a :class:`~normrl.semantics.automaton.Table` of the transitions seen so far, and the
    pairs not seen before by one batched NumPy call; on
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
            self._table = Table(core.advance, core.initial, self._frame, self._finish,
                                self._describe)
        else:
            # lazy: the NumPy backend runs without JAX
            import jax
            import jax.numpy as jnp

            self._initial = jax.tree_util.tree_map(
                lambda x: jnp.broadcast_to(x, (n, *x.shape)), core.initial)
            self._advance = compiled(core)[1]
            self._ns = np.array([core.initial_ns] * n)
        self._state: Any = None  # NumPy: each sub-env's state number; JAX: the batched state
        self._restarting: np.ndarray | None = None  # sub-envs the env resets in this step
        self._t = 0  # steps of the vector env; a sub-env's episode began at step _started
        self._started = np.zeros(n, np.int64)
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
                self._state = np.full(self.num_envs, self._table.initial, np.intp)
            self._state[mask] = self._table.initial
        elif mask.all() or self._state is None:
            self._state = self._initial
            self._ns[mask] = core.initial_ns
        else:
            # lazy: the NumPy backend runs without JAX
            import jax
            import jax.numpy as jnp

            m = jnp.asarray(mask)
            self._state = jax.tree_util.tree_map(
                lambda init, now: jnp.where(m.reshape(-1, *([1] * (now.ndim - 1))), init, now),
                self._initial, self._state)
            self._ns[mask] = core.initial_ns
        self._started[mask] = self._t
        self._episodes[mask] += 1

    def _norms(self) -> list[np.ndarray]:
        """[ns, cost, adheres, ends] of every sub-env's current state (new arrays)."""
        if self.core.backend == "numpy":
            return self._table.state_outputs(self._state)
        return self._describe(self._ns)

    def _observation(self, obs: Any, ns: np.ndarray) -> Any:
        if not self.observe_norms:
            return obs
        return with_norms(self.single_observation_space, obs, self.core.one_hot(ns), batched=True)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        options = dict(options or {})  # SyncVectorEnv pops reset_mask from the caller's dict
        mask = options.get("reset_mask")
        mask = np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool)
        obs, infos = self.env.reset(seed=seed, options=options)
        self._flush(mask)  # an episode cut short by the caller's reset
        self._restart(mask)
        if self._restarting is not None:
            self._restarting &= ~mask
        if hasattr(self.labeling, "reset"):
            self.labeling.reset(obs, infos, self.env, mask)
        ns, cost, adheres, _ = self._norms()
        info = {**infos, "ns": ns, "cost": cost, "adheres": adheres,
                "norm_reward": np.zeros(self.num_envs, np.float32)}
        return self._observation(obs, ns), info

    def _keys_of(self, outputs: Any, live: np.ndarray | None) -> list[Any]:
        core, key_of = self.core, self.core.atoms.key
        keys = [None] * self.num_envs
        for i in (range(self.num_envs) if live is None else np.flatnonzero(live).tolist()):
            key = key_of(outputs[i])
            if key is None:
                key = core.key(self.labeling, outputs[i], self._t - int(self._started[i]),
                               int(self._episodes[i]))
            keys[i] = key
        return keys

    def _frame(self, key: Any) -> dict[str, np.ndarray]:
        # a sub-env that restarts in this step has no key: an empty frame, never read
        return self.core.domain.empty_frame() if key is None else self.core.atoms.frame(key)

    def _finish(self, output: tuple) -> tuple[np.ndarray]:
        """What a transition gives: the norm reward of the wrapper's agent."""
        _, _, reward = output
        gained = 0.0 if self.core.family == NO_REWARD else reward[self.core.agent]
        return (np.float32(gained),)

    def _describe(self, state: Any) -> list[np.ndarray]:
        """What a state gives (also a batch of them): ns, cost, adheres and whether the norms
        end the episode there."""
        core = self.core
        ns = np.asarray(state[1] if isinstance(state, tuple) else state, np.int8)
        cost, adheres = (ns == VIOLATED).sum(-1), (ns == FULFILLED).all(-1)
        ends = (core.end_on_adherence & adheres) | (core.end_on_violation & (cost > 0))
        return [ns, cost, adheres, ends]

    def _advance_jax(self, keys: list[Any], arrays: Mapping | None) -> tuple[list, np.ndarray]:
        core = self.core
        empty = core.domain.empty_frame()
        if arrays is not None:  # the batch as the labeling gave it
            batch = {cls: np.asarray(arrays[cls], bool) if cls in arrays
                     else np.zeros((self.num_envs, *v.shape), bool) for cls, v in empty.items()}
        else:
            frames = [self._frame(key) for key in keys]
            batch = {cls: np.stack([f[cls] for f in frames]) for cls in empty}
        *state, out = self._advance(*self._state, batch)
        self._state = tuple(state)
        self._ns = np.array(self._state[1], dtype=np.int8)
        gained = np.asarray(out)[:, 2 * core.num_norms + core.agent].astype(np.float32)
        if core.family == NO_REWARD:
            gained[:] = 0.0
        return self._describe(self._ns), gained

    def step(self, actions: Any):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, infos = self.env.step(actions)
        core, restarting = self.core, self._restarting
        outputs = self.labeling(obs, actions, infos, self.env)
        live = None if restarting is None else ~restarting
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
            for i in range(self.num_envs) if live is None else np.flatnonzero(live).tolist():
                self._keys[i].append(keys[i])
        if core.backend == "numpy":
            self._state, (gained,), norms = self._table.step(self._state, keys)
        else:
            norms, gained = self._advance_jax(keys, outputs if isinstance(outputs, Mapping)
                                              else None)
        self._t += 1
        if restarting is not None:  # these sub-envs were reset by the env in this step
            self._restart(restarting)
            if hasattr(self.labeling, "reset"):
                self.labeling.reset(obs, infos, self.env, restarting.copy())
            norms = self._norms()
            gained[restarting] = 0.0
            norms[3] &= live
        ns, cost, adheres, ends = norms
        terminated = np.asarray(terminated, bool) | ends
        truncated = np.asarray(truncated, bool)
        if terminated.any():  # Phi of a terminal state is 0
            gained = core.agent_at_termination(gained, ns, terminated)
        info = {**infos, "ns": ns, "cost": cost, "adheres": adheres, "norm_reward": gained}
        if self.record is not None or self.autoreset:
            done = terminated | truncated
            self._flush(done)
            if self.autoreset:
                self._restarting = done if done.any() else None
        return (self._observation(obs, ns), np.asarray(reward) + gained, terminated, truncated,
                info)

    def close(self, **kwargs: Any) -> None:
        self._flush(np.ones(self.num_envs, bool))
        super().close(**kwargs)


__all__ = ["BatchLabeling", "NormVectorWrapper"]
