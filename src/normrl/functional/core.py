"""``wrap(env, *setting, labeling=...)``: an institution around a functional JAX environment.

The inner environment follows the gymnax protocol::

    obs, state = env.reset(key, params)
    obs, state, reward, done, info = env.step(key, state, action, params)        # gymnax
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

and the labeling function ``labeling(state, action, next_state, info) -> Frame`` says, in JAX,
which state variables hold after the step. The wrapped environment has normrl's protocol
(:mod:`normrl.functional.base`, the 6-tuple step; :meth:`NormEnv.gymnax_step` gives the 5-tuple):
each step runs the inner step, the labeling, the monitor, the norm reward
(:mod:`normrl.rewards`) and the endings, and adds ``ns``, ``cost``, ``cost_vector`` (int32[N],
1 where the norm is in v; it sums to ``cost``), ``adheres`` and ``final`` to the inner ``info``.

The state is :class:`NormState` (the inner state, the episode's grounding, the monitor, the
reward carry) and the params :class:`NormParams` (the inner params, G candidate groundings with
their log-weights, the reward parameters). Both are pytrees, so everything jits and vmaps over
keys, states and params; the groundings are data, and changing them or their weights (same G)
never recompiles. Both read through to the inner ones: ``state.pos`` is ``state.inner.pos``.

What changes only with the grounding is not carried per environment: the state's monitor
holds no triple masks (the step derives them from the grounding), and with one candidate
grounding (G = 1) the step reads it from the params, which a batch shares, so its masks,
triples and reward routing are computed once per batch step, not once per environment.

A world whose observation or actions depend on the grounding (normrl's abstract view) defines
``ground(params, masks) -> params``; the wrapper calls it with each episode's grounding.

``extras=[(institution, grounding), ...]`` monitors further institutions on the same
trajectory, each with one fixed grounding (:mod:`normrl.functional.institutions`): the state
keeps their groundings, monitors and norm states in ``extra_masks``, ``extra_monitor`` and
``extra_ns``, the params their groundings in ``extra_groundings``, ``info["institutions"]``
has each institution's ``ns``, ``cost``, ``adheres`` and ``final`` by name, and the reward and
the endings are over the norms of all of them. Without extras these are empty and the wrapper
is the single-institution one.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable, Sequence
from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np

from normrl.functional.base import (
    Environment,
    ProtocolError,
    Wrapper,
    grounding_candidates,
    norm_info,
    sample_grounding,
    split_part,
    split_step,
)
from normrl.grounding import Grounding, GroundingMasks
from normrl.rewards import RewardCarry, RewardParams, at_termination, norm_reward, reward_init
from normrl.monitor import Monitor, MonitorState
from normrl.setting import resolve_setting
from normrl.functional import institutions as several
from normrl.functional.frame import FrameSpec, LabelingError, as_frame
from normrl.functional.shield import VIOLATED

Labeling = Callable[[Any, Any, Any, dict], Any]
_TRACE_ERRORS = (jax.errors.ConcretizationTypeError, jax.errors.TracerBoolConversionError,
                 jax.errors.TracerIntegerConversionError, jax.errors.TracerArrayConversionError)


class _ReadThrough:
    """Fields not of the wrapper's own are the inner object's, for reading and ``replace``."""

    def __getattr__(self, name: str):
        if name.startswith("__") or name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def _replace_through(self, **changes):
        own = {f.name for f in dataclasses.fields(self)}
        inner = {k: v for k, v in changes.items() if k not in own}
        mine = {k: v for k, v in changes.items() if k in own}
        if inner:
            mine["inner"] = self.inner.replace(**inner)
        return dataclasses.replace(self, **mine)


@chex.dataclass(frozen=True, mappable_dataclass=False)
class NormState(_ReadThrough):
    inner: Any  # the inner environment's state
    masks: GroundingMasks  # this episode's grounding
    monitor: MonitorState
    carry: RewardCarry
    ns: jax.Array  # int8[N]: each norm's state after the last step
    # per extra institution, in ``NormEnv.extras`` order: its grounding, monitor and states
    extra_masks: tuple[GroundingMasks, ...] = ()
    extra_monitor: tuple[MonitorState, ...] = ()
    extra_ns: tuple[jax.Array, ...] = ()


@chex.dataclass(frozen=True, mappable_dataclass=False)
class NormParams(_ReadThrough):
    inner: Any  # the inner environment's params
    groundings: GroundingMasks  # G stacked candidates, leading axis G
    grounding_logits: jax.Array  # float32[G]: their log-weights
    reward: RewardParams  # over the norms of every institution, the main one's first
    extra_groundings: tuple[GroundingMasks, ...] = ()  # one per extra institution


# chex sets its own ``replace`` on the class; this one also reaches the inner fields
NormState.replace = NormParams.replace = _ReadThrough._replace_through


def _fixed(params: NormParams) -> bool:
    """One candidate grounding (G is a shape, so this is known when tracing)."""
    return params.grounding_logits.shape[0] == 1


def _name(fn: Any) -> str:
    return getattr(fn, "__qualname__", None) or type(fn).__name__


def _default_params(env: Any):
    params = getattr(env, "default_params", None)
    return params() if callable(params) else params


def _example_action(env: Any, params: Any):
    if hasattr(env, "num_actions"):
        agents = getattr(env, "num_agents", 1)
        return jnp.zeros((agents,) if agents > 1 else (), jnp.int32)
    space = env.action_space(params)
    return space.sample(jax.random.key(0))


def check_protocol(env: Any) -> None:
    """One :class:`ProtocolError` naming what ``env`` lacks of the functional protocol."""
    kind = type(env).__name__
    for method, args in (("reset", ("key", "params")),
                         ("step", ("key", "state", "action", "params"))):
        fn = getattr(env, method, None)
        if not callable(fn):
            raise ProtocolError(f"environment {kind} has no {method}({', '.join(args)}); a "
                                "functional environment needs reset(key, params) -> (obs, "
                                "state) and step(key, state, action, params)")
        try:
            parameters = list(inspect.signature(fn).parameters.values())
        except (TypeError, ValueError):
            continue
        positional = [p for p in parameters
                      if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        required = [p for p in positional if p.default is p.empty]
        varargs = any(p.kind == p.VAR_POSITIONAL for p in parameters)
        # gymnax gives ``params`` a default: it may be optional, but it must be there
        if len(required) > len(args) or (len(positional) < len(args) and not varargs):
            raise ProtocolError(f"environment {kind}.{method} takes {len(positional)} "
                                f"arguments ({', '.join(p.name for p in positional)}); "
                                f"expected {method}({', '.join(args)})")


class NormEnv(Wrapper):
    """An institution around a functional environment (see the module docstring). What it
    does not change (the actions, the world's other attributes) is the inner environment's;
    to the wrappers above it, it is the innermost normrl environment (its planner, viewer and
    grounding are its own), so :attr:`unwrapped` is itself."""

    def __init__(self, env: Any, institution, domain, grounding: Grounding, labeling: Labeling,
                 reward: str = "adherence", groundings: Grounding | Sequence[Grounding] | None
                 = None, weights: Sequence[float] | None = None, observe_norms: bool = False,
                 extras: Sequence[tuple[Any, Grounding]] = ()):
        check_protocol(env)
        if not callable(labeling):
            raise LabelingError(f"labeling must be a function (state, action, next_state, "
                                f"info) -> Frame; got {type(labeling).__name__}")
        super().__init__(env)
        self.institution, self.domain = institution, domain
        self.grounding, self.labeling, self.observe_norms = grounding, labeling, observe_norms
        self.reward_family = reward
        RewardParams.for_family(reward, len(institution.norms))  # one error for a bad family
        self.monitor = Monitor(institution)
        self.extras = tuple(i for i, _ in extras)
        several.check_names((institution,) + self.extras)
        self.extra_monitors = tuple(Monitor(i) for i in self.extras)
        # refused here if not admissible, as the main grounding is
        self._extra_masks = tuple(self._extra_masks_of(i, g) for i, g in extras)
        self.spec = FrameSpec.of(domain)
        self._candidates = (groundings, weights)
        self._kind = type(env).__name__
        # the default grounding and candidates are refused here if they are not admissible
        grounding_candidates(self, groundings, weights)

    # -- what the wrapper adds ----------------------------------------------------------------
    @property
    def num_norms(self) -> int:
        return self.monitor.num_norms

    @property
    def num_agents(self) -> int:
        return len(self.domain.agents)

    @property
    def monitors(self) -> tuple[Monitor, ...]:
        """The main institution's monitor, then the extras'."""
        return (self.monitor,) + self.extra_monitors

    @property
    def institutions(self) -> tuple:
        """The main institution, then the extras."""
        return (self.institution,) + self.extras

    def _extra_masks_of(self, institution, grounding: Grounding) -> GroundingMasks:
        return several.fixed_masks(grounding.masks(institution, self.domain))

    def default_grounding(self) -> Grounding:
        return self.grounding

    def make_params(self, groundings: Grounding | Sequence[Grounding] | None = None,
                    weights: Sequence[float] | None = None, reward_family: str | None = None,
                    inner: Any = None, reward: RewardParams | None = None,
                    extra_groundings: Sequence[Grounding | None] | None = None,
                    **inner_kwargs: Any) -> NormParams:
        """Params for a fixed grounding or a sampler over several (drawn with ``weights``);
        ``inner`` (default: the inner env's ``make_params(**inner_kwargs)`` or its default
        params), ``reward`` (default: ``reward_family``'s parameters over every institution's
        norms) and ``extra_groundings``, one per extra institution (None: the one it was
        wrapped with)."""
        if groundings is None and weights is None:
            groundings, weights = self._candidates
        masks, logits = grounding_candidates(self, groundings, weights)
        if inner is None:
            make = getattr(self.env, "make_params", None)
            inner = make(**inner_kwargs) if make is not None else _default_params(self.env)
        elif inner_kwargs:
            raise TypeError(f"give either inner params or {', '.join(inner_kwargs)}, not both")
        if reward is None:
            reward = several.joint_reward_params(reward_family or self.reward_family,
                                                 self.monitors)
        given = list(extra_groundings or [None] * len(self.extras))
        if len(given) != len(self.extras):
            raise ValueError(f"{len(given)} extra groundings for {len(self.extras)} extra "
                             "institutions")
        extra = tuple(default if g is None else self._extra_masks_of(i, g)
                      for i, g, default in zip(self.extras, given, self._extra_masks))
        return NormParams(inner=inner, groundings=masks, grounding_logits=logits, reward=reward,
                          extra_groundings=extra)

    def default_params(self) -> NormParams:
        return self.make_params()

    # -- the protocol ---------------------------------------------------------------------
    def _ground(self, params: NormParams, masks: GroundingMasks):
        ground = getattr(self.env, "ground", None)
        return params.inner if ground is None else ground(params.inner, masks)

    def _observe(self, obs: jax.Array, ns: jax.Array) -> jax.Array:
        if not self.observe_norms:
            return obs
        one_hot = jax.nn.one_hot(ns, 3, dtype=obs.dtype).reshape(-1)
        return jnp.concatenate([obs, jnp.broadcast_to(one_hot, obs.shape[:-1] + one_hot.shape)],
                               axis=-1)

    def reset(self, key: jax.Array, params: NormParams) -> tuple[jax.Array, NormState]:
        # split(key)'s two keys, each hashed alone: a fixed grounding reads no key
        masks = sample_grounding(split_part(key, 0), params.groundings, params.grounding_logits)
        obs, inner = self.env.reset(split_part(key, 1), self._ground(params, masks))
        monitor = self.monitor.init(masks)
        extra = tuple(m.init(g) for m, g in zip(self.extra_monitors, params.extra_groundings))
        extra_ns = tuple(e.ns for e in extra)
        every_ns = several.joined((monitor.ns,) + extra_ns)
        state = NormState(inner=inner, masks=masks, monitor=monitor._replace(triples=()),
                          carry=reward_init(every_ns), ns=monitor.ns,
                          extra_masks=params.extra_groundings, extra_monitor=extra,
                          extra_ns=extra_ns)
        return self._observe(obs, every_ns), state

    def label(self, state: Any, action: Any, next_state: Any, info: dict) -> dict:
        """The labeling function's frame, checked against the domain."""
        name = f"labeling function {_name(self.labeling)}"
        try:
            out = self.labeling(state, action, next_state, info)
        except _TRACE_ERRORS as exc:
            first = str(exc).strip().splitlines()[0]
            raise LabelingError(f"{name} is not traceable: it uses a traced value in Python "
                                f"control flow or NumPy ({first}); write it with jnp.where, "
                                "jnp.logical_and or jax.lax.cond") from None
        return as_frame(self.spec, out, name)

    def step(self, key: jax.Array, state: NormState, action: jax.Array, params: NormParams):
        masks = (sample_grounding(None, params.groundings, params.grounding_logits)
                 if _fixed(params) else state.masks)
        out = self.env.step(key, state.inner, action, self._ground(params, masks))
        obs, inner, reward, terminated, truncated, info = split_step(out, f"environment {self._kind}")
        frame = self.label(state.inner, action, inner, info)
        monitor, ns, final = self.monitor.step(
            state.monitor._replace(triples=self.monitor.triples(masks)), frame)
        # every extra institution reads the same frame: one trajectory, several normative views
        extra = [m.step(s, frame) for m, s in zip(self.extra_monitors, state.extra_monitor)]
        extra_ns = tuple(e[1] for e in extra)
        every_ns = several.joined((ns,) + extra_ns)
        all_masks = (masks,) + state.extra_masks
        routing = several.norm_agents(self.monitors, all_masks)
        carry, norm, ends = norm_reward(params.reward, state.carry,
                                        several.joined((state.ns,) + state.extra_ns), every_ns,
                                        routing, several.role_agents(all_masks))
        terminated = terminated | ends
        norm = at_termination(params.reward, norm, every_ns, routing, terminated)
        truncated = truncated & ~terminated
        state = NormState(inner=inner, masks=state.masks, monitor=monitor._replace(triples=()),
                          carry=carry, ns=ns, extra_masks=state.extra_masks,
                          extra_monitor=tuple(e[0] for e in extra), extra_ns=extra_ns)
        info.update(norm_info(ns, final), cost_vector=(ns == VIOLATED).astype(jnp.int32))
        if self.extras:
            info["institutions"] = several.institutions_info(
                self.institutions, (ns,) + extra_ns, (final,) + tuple(e[2] for e in extra))
        return self._observe(obs, every_ns), state, self._add_reward(reward, norm), \
            terminated, truncated, info

    def _add_reward(self, reward, norm: jax.Array) -> jax.Array:
        reward = jnp.asarray(reward, jnp.float32)
        if reward.ndim == 0:
            if norm.shape[0] != 1:
                raise ProtocolError(f"environment {self._kind}.step returns one reward but the "
                                    f"domain '{self.domain.name}' has {norm.shape[0]} agents; "
                                    "return one reward per agent")
            return reward + norm[0]
        return reward + norm

    def gymnax_step(self, key, state, action, params):
        """:meth:`step` as gymnax's 5-tuple ``(obs, state, reward, done, info)``."""
        obs, state, reward, terminated, truncated, info = self.step(key, state, action, params)
        return obs, state, reward, terminated | truncated, info

    def observe(self, state: NormState, params: NormParams) -> jax.Array:
        """The observation of ``state``, for an inner world that has ``observe(state, params)``."""
        return self._observe(self.env.observe(state.inner, self._ground(params, state.masks)),
                             several.joined((state.ns,) + state.extra_ns))

    # -- what the inner environment has ----------------------------------------------------
    @property
    def observation_size(self) -> int:
        size = self.env.observation_size
        every = sum(m.num_norms for m in self.monitors)
        return size + 3 * every if self.observe_norms else size

    unwrapped = Environment.unwrapped
    unwrapped_state = Environment.unwrapped_state

    def plan(self, params: NormParams, state: NormState):
        """The inner world's planner over this wrapper's step (it needs the monitor)."""
        planner = getattr(self.env, "shortest_plan", None)
        if planner is None:
            raise AttributeError(f"{self._kind} has no planner")
        return planner(self, params, state)

    def render(self, state: NormState, extra: tuple[str, ...] = ()) -> np.ndarray:
        return self.env.render(state, extra)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("env", "_kind"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def check(self, params: NormParams | None = None) -> None:
        """Trace reset and step once without running them: a protocol or labeling error shows
        here, once, instead of inside a training run."""
        params = self.make_params() if params is None else params
        key = jax.random.key(0)
        _, state = jax.eval_shape(self.reset, key, params)
        action = _example_action(self.env, params.inner)
        jax.eval_shape(self.step, key, state, action, params)


def wrap(env: Any, *setting: Any, labeling: Labeling, reward: str = "adherence",
         groundings: Grounding | Sequence[Grounding] | None = None,
         weights: Sequence[float] | None = None, observe_norms: bool = False,
         extras: Sequence[tuple[Any, Any]] = (), check: bool = True) -> NormEnv:
    """``env`` with the institution of ``setting`` (a Setting, setting file paths, or an
    institution, a domain and a grounding, objects or paths, as ``load_setting`` takes them).

    ``labeling(state, action, next_state, info)`` returns a :class:`~normrl.functional.Frame` or a
    mapping ``{class: bool array}``; it must be pure JAX. ``reward`` is a family of
    :mod:`normrl.rewards`, added to the inner reward. ``groundings``/``weights``: the candidate
    groundings an episode draws from (default: the setting's). ``observe_norms`` appends each
    norm's state, one-hot, to the observation. ``extras``: further ``(institution, grounding)``
    pairs (objects or paths) monitored on the same trajectory, over the setting's domain
    (:mod:`normrl.functional.institutions`). With ``check`` the step is traced once here
    (:meth:`NormEnv.check`), so bad input fails at wrap time.
    """
    s = resolve_setting(*setting)
    pairs = [(e.institution, e.grounding)
             for e in (resolve_setting(i, s.domain, g) for i, g in extras)]
    wrapped = NormEnv(env, s.institution, s.domain, s.grounding, labeling, reward, groundings,
                      weights, observe_norms, pairs)
    if check:
        wrapped.check()
    return wrapped
