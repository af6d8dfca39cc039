"""normrl's multi-agent environments as a PettingZoo ``ParallelEnv``.

    env = parallel_env("Market-v0", view="abstract", render_mode="rgb_array")
    observations, infos = env.reset(seed=0)
    observations, rewards, terminations, truncations, infos = env.step(
        {agent: env.action_space(agent).sample() for agent in env.agents})

Keyword arguments are those of :func:`normrl.envs.market.make.make_market` (``institution``,
``items``, ``view``, ``reward``, ``grounding``, ``goods``, ``max_steps``, ranges). Agents are
the domain's (``robby``, ``kobby``); both act at every step and the episode ends for both
together (the trajectory, and so the adherence, is joint). Each agent's ``info`` holds the
shared ``ns``, ``cost`` and ``adheres`` as NumPy values. Action spaces are per agent: in the
standard view each robot's own behaviors (8 and 7), in the abstract view movement + acts.

pettingzoo is an optional extra (``pip install normrl[pettingzoo]``); JAX loads on first use.
"""

from __future__ import annotations

from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from normrl.envs.market.make import ENV_ID, make_market
from normrl.semantics.reference import FULFILLED, VIOLATED


def _make(env_id: str, **kwargs: Any):
    if env_id.removeprefix("normrl/") != ENV_ID:
        # the single-agent worlds are gymnasium environments (normrl.adapters.gymnasium)
        raise ValueError(f"'{env_id}' is not a multi-agent environment; expected {ENV_ID}")
    return make_market(env_id, **kwargs)


class NormParallelEnv(ParallelEnv):
    """One normrl environment with an agent axis, stepped by its jitted ``step``."""

    metadata: ClassVar[dict[str, Any]] = {"name": "normrl_market_v0", "render_modes": ["rgb_array"],
                                          "render_fps": 8, "is_parallelizable": True}

    def __init__(self, env_id: str = "Market-v0", render_mode: str | None = None,
                 **kwargs: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.env, self.params = _make(env_id, **kwargs)
        self.render_mode = render_mode
        self.possible_agents = list(self.env.agents)
        self.agents: list[str] = []
        valid = np.asarray(self.env.valid_actions)
        # every feature is a one-hot, a flag, a normalised distance, sin/cos or a unit motion
        box = spaces.Box(-1.0, 1.0, shape=(self.env.observation_size,), dtype=np.float32)
        self.observation_spaces = {a: box for a in self.possible_agents}
        # the padded actions sit at the end of each row, so the first n are the real ones
        self.action_spaces = {a: spaces.Discrete(int(valid[i].sum()))
                              for i, a in enumerate(self.possible_agents)}
        self._key = jax.random.key(0)
        self._state = None

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def _next_key(self):
        self._key, key = jax.random.split(self._key)
        return key

    def _split(self, obs) -> dict[str, np.ndarray]:
        obs = np.asarray(obs)
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def _infos(self, ns: np.ndarray) -> dict[str, dict[str, Any]]:
        shared = {"ns": ns, "cost": int((ns == VIOLATED).sum()), "adheres": bool((ns == FULFILLED).all())}
        return {a: dict(shared) for a in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._key = jax.random.key(seed)
        obs, self._state = self.env.jit_reset(self._next_key(), self.params)
        self.agents = list(self.possible_agents)
        return self._split(obs), self._infos(np.asarray(self._state.ns))

    def step(self, actions: dict[str, Any]):
        if self._state is None or not self.agents:
            raise RuntimeError("call reset() before step()")
        joint = jnp.asarray([int(actions[a]) for a in self.possible_agents], jnp.int32)
        obs, self._state, reward, terminated, truncated, _ = self.env.jit_step(
            self._next_key(), self._state, joint, self.params)
        reward = np.asarray(reward)
        terminated, truncated = bool(terminated), bool(truncated)
        observations = self._split(obs)
        rewards = {a: float(reward[i]) for i, a in enumerate(self.possible_agents)}
        terminations = {a: terminated for a in self.agents}
        truncations = {a: truncated for a in self.agents}
        infos = self._infos(np.asarray(self._state.ns))
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return self.env.render(self._state)

    def close(self) -> None:
        self._state = None


def parallel_env(env_id: str = "Market-v0", render_mode: str | None = None,
                 **kwargs: Any) -> NormParallelEnv:
    """A PettingZoo ``ParallelEnv`` of a normrl multi-agent environment."""
    return NormParallelEnv(env_id, render_mode=render_mode, **kwargs)
