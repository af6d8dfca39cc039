"""An institution's norms on any Gymnasium environment, through a labeling function.

    env = NormWrapper(gymnasium.make("Taxi-v4"),
                      "ride.yaml", "taxi.domain.yaml", "taxi.grounding.yaml",
                      labeling=TaxiLabeler(), reward="restart_after_violation",
                      record="runs/taxi/episode-{episode:05d}.jsonl")

The setting is a :class:`~normrl.Setting`, the paths of the files ``normrl verify`` reads (in
any split), or an institution, a domain and a grounding, each an object or its file's path.

The labeling function ``(obs, action, info, env) -> atoms`` is called after every step of the
inner environment and returns the true atoms of that step in the shape of one line of a
``normrl verify`` trajectory: ``{"active": [["taxi", "pickup"]], "at": [["taxi", "passenger"]]}``
(a class left out is all false; tuples may stand for lists; a class may also be given as a
bool array of the class's shape). A labeler with a ``reset(obs, info, env)`` method is told of
every reset, so it can keep what it needs of the previous step (labels are often about
transitions). ``env`` is the environment this wrapper wraps, as given (use
``env.unwrapped`` to reach the base environment's state under other wrappers). The wrapper
folds the frame into the monitor (NumPy by default, ``backend="jax"`` for a jitted call),
adds the reward family's norm reward to the environment's reward, may end the episode, and
puts into ``info``:

* ``ns``: int8[N], every norm's state (0 n, 1 f, 2 v), as in :mod:`normrl.adapters.gymnasium`;
* ``ns_letters``: the same as one string of ``"n"``/``"f"``/``"v"``; ``ns_final``: bool[N];
* ``cost``: how many norms are v; ``adheres``: every norm is f; ``norm_reward``: the norm part
  of the returned reward.

The arrays are read-only and ``info`` is a :class:`~normrl.adapters.norm_core.StepInfo`, a
dict whose deep copy (SB3's ``DummyVecEnv`` makes one every step) shares them.

``observe_norms`` appends the one-hot norm states to a 1-D Box observation, or adds them under
the key ``"norms"`` of a Dict observation.
"""

from __future__ import annotations

from collections.abc import Hashable
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from normrl.adapters.action_masks import predicted_action_masks
from normrl.adapters.norm_core import (
    NO_REWARD,
    LabelingError,
    NormCore,
    PathLike,
    StepInfo,
    compiled,
    constants_key,
    resolve_setting,
)
from normrl.adapters.norm_spaces import NORMS_KEY, norm_observation_space, with_norms  # noqa: F401
from normrl.errors import NormrlError
from normrl.semantics.automaton import Automaton
from normrl.semantics.timeline import write_trajectory
from normrl.setting import Setting

Labeling = Any  # (obs, action, info, env) -> atoms
class NormWrapper(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Monitor an institution's norms on ``env``, add a norm reward, record for verify.

    The setting comes as positional arguments after ``env`` (see :func:`resolve_setting`) or
    as ``setting=`` (how ``env.spec`` recreates the wrapper). ``backend``: ``"numpy"`` (the
    default: a few microseconds per step, nothing compiles) or ``"jax"`` (one jitted call
    per step).
    """

    def __init__(self, env: gymnasium.Env, *parts: Any, setting: Setting | None = None,
                 labeling: Labeling, reward: str = "adherence",
                 terminate_on_adherence: bool | None = None,
                 terminate_on_violation: bool | None = None, observe_norms: bool = False,
                 record: PathLike | None = None, agent: str | None = None,
                 reward_params: Any = None, backend: str = "numpy",
                 predict: Any = None):
        if (setting is None) == (not parts):
            raise TypeError("give the setting either as arguments after env or as setting=")
        resolved = setting if setting is not None else resolve_setting(*parts)
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, setting=resolved, labeling=labeling, reward=reward,
            terminate_on_adherence=terminate_on_adherence,
            terminate_on_violation=terminate_on_violation, observe_norms=observe_norms,
            record=record, agent=agent, reward_params=reward_params, backend=backend,
            predict=predict)
        gymnasium.Wrapper.__init__(self, env)
        self.core = core = NormCore(resolved, reward, agent, terminate_on_adherence,
                                    terminate_on_violation, reward_params, backend)
        self.labeling = labeling
        self.observe_norms = observe_norms
        if observe_norms:
            self.observation_space = norm_observation_space(env.observation_space,
                                                            core.num_norms)
        self.record = None if record is None else str(record)
        self.episode = -1  # counts resets; the first episode is 0
        self.recorded = 0  # episodes written so far: what ``{episode}`` in ``record`` numbers
        self._t = 0
        self._keys: list[Any] = []
        self._node: Any = None  # NumPy: the automaton's node; JAX: the state on the device
        if backend == "numpy":
            self._automaton = shared_automaton(core)
        else:
            self._advance_jax = compiled(core)[0]
        # the shield from predict(obs, action, info, env) -> atoms: see action_masks
        self.predict, self.shield_fallbacks, self._last = predict, 0, None
        self._ns = core.initial_ns

    @property
    def setting(self) -> Setting:
        return self.core.setting

    def _observation(self, obs: Any, ns: np.ndarray) -> Any:
        if not self.observe_norms:
            return obs
        return with_norms(self.observation_space, obs, self.core.one_hot(ns))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._flush()
        obs, info = self.env.reset(seed=seed, options=options)
        self.episode += 1
        self._t, self._keys = 0, []
        core = self.core
        self._node = self._automaton.initial if core.backend == "numpy" else core.initial
        if hasattr(self.labeling, "reset"):
            self.labeling.reset(obs, info, self.env)
        info = StepInfo(info, **core.initial_info)
        ns = info["ns"]
        self._ns, self._last = ns, (obs, info)
        return self._observation(obs, ns), info

    def step(self, action: Any):
        if self._node is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        core = self.core
        atoms = self.labeling(obs, action, info, self.env)
        key = core.key(self.labeling, atoms, self._t, self.episode)
        edges = getattr(self._node, "edges", None)  # NumPy: a transition seen before, looked up
        edge = edges.get(key) if edges is not None else None
        self._node, (ns, gained, ends, norms) = self._advance(key) if edge is None else edge
        self._t += 1
        if self.record is not None:
            self._keys.append(key)
        terminated = bool(terminated) or ends
        if terminated and core.shapes_potential:  # Phi of a terminal state is 0
            gained = float(core.agent_at_termination(gained, ns))
            norms = dict(norms, norm_reward=gained)
        info = StepInfo(info, **norms)
        if terminated or truncated:
            self._flush()
        self._ns, self._last = ns, (obs, info)
        if self.observe_norms:
            obs = self._observation(obs, ns)
        return obs, float(reward) + gained, terminated, bool(truncated), info

    def _advance(self, key: Hashable) -> tuple[Any, tuple[np.ndarray, float, bool, dict]]:
        """(the monitor's node after the frame of ``key``, :func:`_outcome` of the step); the
        wrapper's own node is left as it is."""
        core = self.core
        if core.backend == "numpy":
            return self._automaton.advance(self._node, key, core.atoms.frame)
        *state, out = self._advance_jax(*self._node, core.atoms.frame(key))
        out = np.asarray(out)
        n = core.num_norms
        ns, final, norm_reward = out[:n], out[n:2 * n] > 0, out[2 * n:]
        gained = float(norm_reward[core.agent]) if core.family != NO_REWARD else 0.0
        return tuple(state), _outcome(core, ns, final, gained)

    def action_masks(self) -> np.ndarray:
        """The actions after which, by ``predict``, no norm would be violated (sb3-contrib's
        MaskablePPO calls this); see :mod:`normrl.adapters.action_masks`."""
        return predicted_action_masks(self)

    def record_path(self, episode: int) -> Path:
        """Where the ``episode``-th recorded episode goes: ``record`` formatted with
        ``episode`` if it has the field, else ``record`` itself (which then holds the latest).
        Only episodes with at least one step are recorded and numbered, so the numbers have
        no gaps (an episode reset before its first step is not one)."""
        assert self.record is not None
        return Path(self.record.format(episode=episode) if "{episode" in self.record
                    else self.record)

    def _flush(self) -> None:
        # written whole at the episode's end (atomically, by write_trajectory): a reader never
        # sees half an episode, and an episode cut short by an outer TimeLimit is written at reset
        if self.record is None or not self._keys:
            return
        path = self.record_path(self.recorded)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_trajectory(path, self.core.domain, self.core.atoms.frames(self._keys))
        self._keys = []
        self.recorded += 1

    def close(self) -> None:
        self._flush()
        super().close()


def _outcome(core: NormCore, ns: np.ndarray, final: np.ndarray,
             gained: float) -> tuple[np.ndarray, float, bool, dict]:
    """(ns, the norm reward gained, whether the norms end the episode, the norm part of
    ``info``) of a step; ns and the arrays of ``info`` are read-only."""
    info = core.info(ns, final, gained)
    ends = ((core.end_on_adherence and info["adheres"])
            or (core.end_on_violation and info["cost"] > 0))
    return info["ns"], gained, bool(ends), info


def _numpy_step(core: NormCore, state: tuple, frame: dict) -> tuple[tuple, tuple]:
    # what a step needs of a transition, computed once per distinct (state, frame)
    state, (ns, final, reward) = core.advance(state, frame)
    gained = float(reward[core.agent]) if core.family != NO_REWARD else 0.0
    return state, _outcome(core, np.asarray(ns), np.asarray(final), gained)


def shared_automaton(core: NormCore) -> Any:
    """The NumPy backend's memo of :func:`_numpy_step`, one per setting, reward and agent in
    this process: the copies of an environment in a vector env (SB3's ``DummyVecEnv``, say)
    share what each of them has computed, as the JAX backend shares one compilation."""
    key = (constants_key(core), core.family, core.agent, core.end_on_adherence,
           core.end_on_violation)
    automaton = _AUTOMATA.get(key)
    if automaton is None:
        automaton = _AUTOMATA[key] = Automaton(partial(_numpy_step, core), core.initial)
    return automaton


_AUTOMATA: dict[tuple, Any] = {}


__all__ = ["LabelingError", "NormCore", "NormWrapper", "NormrlError", "norm_observation_space",
           "resolve_setting", "with_norms"]
