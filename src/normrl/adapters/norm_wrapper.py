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
transitions). The wrapper folds the frame into the jitted monitor, adds the reward family's
norm reward to the environment's reward, may end the episode, and puts into ``info``:

* ``ns``: int8[N], every norm's state (0 n, 1 f, 2 v), as in :mod:`normrl.adapters.gymnasium`;
* ``ns_letters``: the same as a list of ``"n"``/``"f"``/``"v"``; ``ns_final``: bool[N];
* ``cost``: how many norms are v; ``adheres``: every norm is f; ``norm_reward``: the norm part
  of the returned reward.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from normrl.domain import Domain, load_domain
from normrl.errors import NormrlError, TrajectoryError
from normrl.grounding import Grounding, load_grounding
from normrl.institution import Institution, load_institution
from normrl.semantics.reference import FULFILLED, STATE_LETTERS, VIOLATED
from normrl.semantics.timeline import frame_from_atoms, write_trajectory
from normrl.setting import Setting, load_setting

NO_REWARD = "none"
PathLike = str | os.PathLike
Labeling = Callable[[Any, Any, dict, gymnasium.Env], Mapping[str, Any]]


class LabelingError(TrajectoryError):
    """A labeling function returned something that is not a frame of the domain."""


def resolve_setting(*parts: Any) -> Setting:
    """A Setting from a Setting, file paths (any split), or institution, domain, grounding."""
    if len(parts) == 1 and isinstance(parts[0], Setting):
        return parts[0]
    if parts and all(isinstance(p, PathLike) for p in parts):
        return load_setting(*parts)
    if len(parts) != 3:
        raise TypeError("expected a Setting, the paths of setting files, or an institution, a "
                        f"domain and a grounding (objects or paths); got {len(parts)} arguments")
    institution, domain, grounding = parts
    if isinstance(institution, PathLike):
        institution = load_institution(institution)
    if isinstance(domain, PathLike):
        domain = load_domain(domain)
    if isinstance(grounding, PathLike):
        grounding = load_grounding(grounding)
    elif isinstance(grounding, Mapping):
        grounding = Grounding.from_dict(grounding)
    for value, kind in ((institution, Institution), (domain, Domain), (grounding, Grounding)):
        if not isinstance(value, kind):
            raise TypeError(f"expected a {kind.__name__} or its file's path, got "
                            f"{type(value).__name__}")
    return Setting(institution, domain, grounding)


_COMPILED: dict[tuple, tuple[Callable, Callable]] = {}


def _compiled(core: NormCore) -> tuple[Callable, Callable]:
    """(monitor step + norm reward) jitted, single and vmapped, for ``core``'s institution,
    grounding and reward. The constants (triple masks, reward parameters) are baked in rather
    than passed, since each argument leaf costs dispatch time on every step; the cache makes
    the eight copies of an environment in a vector env compile once."""
    import jax
    import jax.numpy as jnp

    from normrl.rewards import norm_reward
    from normrl.semantics.monitor import MonitorState, step_state

    leaves = jax.tree_util.tree_leaves((core.initial_state.triples, core.params,
                                        core.norm_agents, core.role_agents))
    key = (core.monitor.program, tuple((np.asarray(x).tobytes(), np.shape(x)) for x in leaves))
    if key in _COMPILED:
        return _COMPILED[key]
    program, triples = core.monitor.program, core.initial_state.triples
    params, norm_agents, role_agents = core.params, core.norm_agents, core.role_agents

    def advance(summaries, ns, final, carry, frame):
        state, ns_after, final_after = step_state(
            program, MonitorState(triples, summaries, ns, final), frame)
        carry, reward, _ = norm_reward(params, carry, ns, ns_after, norm_agents, role_agents)
        # one array back to the host instead of three
        out = jnp.concatenate([ns_after.astype(jnp.float32), final_after.astype(jnp.float32),
                               reward])
        return state.summaries, ns_after, final_after, carry, out

    _COMPILED[key] = (jax.jit(advance), jax.jit(jax.vmap(advance)))
    return _COMPILED[key]


def _preview(value: Any, limit: int = 200) -> str:
    try:
        text = json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else repr(v))
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


class NormCore:
    """What the single and vector wrappers share: the setting, the monitor's program and
    masks as device arrays, the reward parameters, and the labeling check."""

    def __init__(self, setting: Setting, reward: str, agent: str | None,
                 terminate_on_adherence: bool | None, terminate_on_violation: bool | None,
                 reward_params: Any = None):
        import jax.numpy as jnp

        from normrl.rewards import FAMILIES, RewardParams, reward_init
        from normrl.semantics.monitor import Monitor

        if reward != NO_REWARD and reward not in FAMILIES:
            raise ValueError(f"unknown reward family '{reward}'; expected one of "
                             f"{', '.join(FAMILIES)} or '{NO_REWARD}' (monitor only)")
        self.setting, self.domain, self.family = setting, setting.domain, reward
        masks = setting.masks  # checks admissibility once, here
        self.monitor = Monitor(setting.institution)
        self.num_norms = self.monitor.num_norms
        self.params = reward_params or RewardParams.for_family(
            "adherence" if reward == NO_REWARD else reward, self.num_norms)
        self.norm_agents = self.monitor.norm_agents(masks)
        role_agents = np.asarray(masks.role).any(axis=0)
        self.role_agents = jnp.asarray(role_agents)
        self.initial_state = self.monitor.init(masks)
        self.initial_carry = reward_init(self.initial_state.ns)
        self.initial_ns = np.asarray(self.initial_state.ns)
        state = self.initial_state
        self.initial = (state.summaries, state.ns, state.final, self.initial_carry)
        # semantics.md §5: every family ends at adherence, restart_after_violation also at v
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

    def to_frame(self, labeling: Any, atoms: Any, step: int, episode: int) -> dict[str, np.ndarray]:
        """The labeling function's output as a frame; one clear error if it is not one."""
        name = getattr(labeling, "__qualname__", type(labeling).__name__)
        try:
            if not isinstance(atoms, Mapping):
                raise TrajectoryError(f"expected a dict mapping classes to atoms, got "
                                      f"{type(atoms).__name__}")
            arrays = {c: np.asarray(v) for c, v in atoms.items() if isinstance(v, np.ndarray)}
            record = {c: [list(a) if isinstance(a, tuple) else a for a in v]
                      if isinstance(v, (list, tuple)) else v
                      for c, v in atoms.items() if c not in arrays}
            frame = frame_from_atoms(self.domain, record, path="", line=None)
            for cls, values in arrays.items():
                if cls not in frame or values.shape != frame[cls].shape:
                    raise TrajectoryError(f"class '{cls}' given as an array of shape "
                                          f"{values.shape}; the domain's '{cls}' is "
                                          f"{self.domain.shape(cls) if cls in frame else 'unknown'}")
                frame[cls] = values.astype(bool)
        except TrajectoryError as exc:
            example = {"active": [[self.domain.agents[0], self.domain.behaviors[0]]]}
            raise LabelingError(
                f"labeling function {name} returned {_preview(atoms)} at step {step} of episode "
                f"{episode}: {exc.message}. Expected one line of a `normrl verify` trajectory: a "
                f"dict mapping a class of domain '{self.domain.name}' "
                f"({', '.join(self.domain.classes)}) to a list of its true atoms, e.g. "
                f"{json.dumps(example)}") from None
        return frame

    def one_hot(self, ns: np.ndarray) -> np.ndarray:
        return np.eye(3, dtype=np.float32)[ns.astype(np.int64)].reshape(*ns.shape[:-1], -1)

    def info(self, ns: np.ndarray, final: np.ndarray, norm_reward: Any) -> dict[str, Any]:
        return {"ns": ns, "ns_letters": [STATE_LETTERS[s] for s in ns.tolist()],
                "ns_final": final, "cost": int((ns == VIOLATED).sum()),
                "adheres": bool((ns == FULFILLED).all()), "norm_reward": float(norm_reward)}


def norm_observation_space(space: gymnasium.Space, num_norms: int) -> spaces.Box:
    """``space`` with one one-hot (n, f, v) per norm appended."""
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"observe_norms needs a 1-D Box observation space, got {space}; wrap "
                         "the environment in gymnasium.wrappers.FlattenObservation (or encode a "
                         "Discrete observation as a Box) first")
    dtype = space.dtype if np.issubdtype(space.dtype, np.floating) else np.float32
    low = np.concatenate([space.low.astype(dtype), np.zeros(3 * num_norms, dtype)])
    high = np.concatenate([space.high.astype(dtype), np.ones(3 * num_norms, dtype)])
    return spaces.Box(low, high, dtype=dtype)


class NormWrapper(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Monitor an institution's norms on ``env``, add a norm reward, record for verify.

    The setting comes as positional arguments after ``env`` (see :func:`resolve_setting`) or
    as ``setting=`` (how ``env.spec`` recreates the wrapper).
    """

    def __init__(self, env: gymnasium.Env, *parts: Any, setting: Setting | None = None,
                 labeling: Labeling, reward: str = "adherence",
                 terminate_on_adherence: bool | None = None,
                 terminate_on_violation: bool | None = None, observe_norms: bool = False,
                 record: PathLike | None = None, agent: str | None = None,
                 reward_params: Any = None, predict: Any = None):
        if (setting is None) == (not parts):
            raise TypeError("give the setting either as arguments after env or as setting=")
        resolved = setting if setting is not None else resolve_setting(*parts)
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, setting=resolved, labeling=labeling, reward=reward,
            terminate_on_adherence=terminate_on_adherence,
            terminate_on_violation=terminate_on_violation, observe_norms=observe_norms,
            record=record, agent=agent, reward_params=reward_params, predict=predict)
        gymnasium.Wrapper.__init__(self, env)
        self.core = NormCore(resolved, reward, agent, terminate_on_adherence,
                             terminate_on_violation, reward_params)
        self.labeling = labeling
        self.observe_norms = observe_norms
        if observe_norms:
            self.observation_space = norm_observation_space(env.observation_space,
                                                            self.core.num_norms)
        self.record = None if record is None else str(record)
        self.episode = -1  # counts resets; the first episode is 0
        self._t = 0
        self._frames: list[dict[str, np.ndarray]] = []
        self._state: tuple | None = None  # (summaries, ns, final, reward carry) on the device
        self._advance, self._advance_all = _compiled(self.core)
        # the shield from predict(obs, action, info, env) -> atoms: see action_masks
        self.predict, self.shield_fallbacks, self._last = predict, 0, None

    @property
    def setting(self) -> Setting:
        return self.core.setting

    def _observation(self, obs: Any, ns: np.ndarray) -> Any:
        if not self.observe_norms:
            return obs
        dtype = self.observation_space.dtype
        return np.concatenate([np.asarray(obs, dtype=dtype).ravel(),
                               self.core.one_hot(ns).astype(dtype)])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._flush()
        obs, info = self.env.reset(seed=seed, options=options)
        self.episode += 1
        self._t, self._frames = 0, []
        core = self.core
        self._state = core.initial
        if hasattr(self.labeling, "reset"):
            self.labeling.reset(obs, info, self.env)
        ns = core.initial_ns.copy()
        info = {**info, **core.info(ns, np.zeros(ns.shape, bool), 0.0)}
        self._last = (obs, info)
        return self._observation(obs, ns), info

    def step(self, action: Any):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        core = self.core
        frame = core.to_frame(self.labeling, self.labeling(obs, action, info, self.env),
                              self._t, self.episode)
        *self._state, out = self._advance(*self._state, frame)
        out = np.asarray(out)
        n = core.num_norms
        ns, final, norm_reward = out[:n].astype(np.int8), out[n:2 * n] > 0, out[2 * n:]
        self._t += 1
        if self.record is not None:
            self._frames.append(frame)
        gained = float(norm_reward[core.agent]) if core.family != NO_REWARD else 0.0
        info = {**info, **core.info(ns, final, gained)}
        self._last = (obs, info)
        terminated = (bool(terminated) or (core.end_on_adherence and info["adheres"])
                      or (core.end_on_violation and info["cost"] > 0))
        if terminated or truncated:
            self._flush()
        return (self._observation(obs, ns), float(reward) + gained, terminated, bool(truncated),
                info)

    def action_masks(self) -> np.ndarray:
        """The actions after which, by ``predict``, no norm would be violated (sb3-contrib's
        MaskablePPO calls this); see :mod:`normrl.adapters.action_masks`."""
        from normrl.adapters.action_masks import predicted_action_masks

        return predicted_action_masks(self)

    def record_path(self, episode: int) -> Path:
        """Where episode ``episode`` is recorded: ``record`` formatted with ``episode`` if it
        has the field, else ``record`` itself (which then holds the latest episode)."""
        assert self.record is not None
        return Path(self.record.format(episode=episode) if "{episode" in self.record
                    else self.record)

    def _flush(self) -> None:
        # written whole at the episode's end (atomically, by write_trajectory): a reader never
        # sees half an episode, and an episode cut short by an outer TimeLimit is written at reset
        if self.record is None or not self._frames:
            return
        path = self.record_path(self.episode)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_trajectory(path, self.core.domain, self._frames)
        self._frames = []

    def close(self) -> None:
        self._flush()
        super().close()


__all__ = ["LabelingError", "NormCore", "NormWrapper", "NormrlError", "norm_observation_space",
           "resolve_setting"]


def __getattr__(name: str) -> Any:
    # the vector wrapper has its own module; importing it from here keeps working
    if name in ("NormVectorWrapper", "BatchLabeling"):
        from normrl.adapters import norm_vector_wrapper

        return getattr(norm_vector_wrapper, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
