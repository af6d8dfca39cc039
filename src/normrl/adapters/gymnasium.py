"""normrl environments as ``gymnasium.Env`` and ``gymnasium.vector.VectorEnv``.

    env = GymnasiumEnv("Store-v0", institution="store", view="abstract", render_mode="rgb_array")
    vec = GymnasiumVectorEnv("Store-v0", num_envs=1024)      # one jitted, vmapped step

After :func:`register_envs` (``import normrl`` has it called when gymnasium is imported) the same
environments are ``gymnasium.make("normrl/Store-v0", **params)`` and
``gymnasium.make_vec("normrl/Store-v0", num_envs=..., vectorization_mode="vector_entry_point")``.
Keyword arguments are those of :func:`normrl.envs.make`. ``info`` holds ``ns`` (each norm's
state), ``cost`` (norms in v) and ``adheres`` as NumPy values. The vector env resets an
ended sub-environment in the same step (``AutoresetMode.SAME_STEP``): the returned
observation starts the new episode and ``info["final_obs"]`` is the ended one's last;
``reset_ratio`` > 1 turns on optimistic resets (:func:`normrl.functional.base.batch_step_autoreset`).

gymnasium is an optional extra (``pip install normrl[gym]``); JAX loads on first use.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from normrl.envs.registry import ENV_IDS, make
from normrl.semantics.reference import FULFILLED, VIOLATED

ENTRY = "normrl.adapters.gymnasium"


def _spaces(env) -> tuple[spaces.Box, spaces.Discrete]:
    # every feature is a one-hot, a flag, a normalised distance, sin/cos or a unit motion
    box = spaces.Box(-1.0, 1.0, shape=(env.observation_size,), dtype=np.float32)
    return box, spaces.Discrete(env.num_actions)


def _info(info: dict, index: Any = ()) -> dict[str, Any]:
    return {k: np.asarray(info[k])[index] for k in ("ns", "cost", "adheres")}


def _reset_info(ns: np.ndarray) -> dict[str, Any]:
    return {"ns": ns, "cost": (ns == VIOLATED).sum(-1), "adheres": (ns == FULFILLED).all(-1)}


class _KeyStream:
    """A JAX key per call, split off ``self._key`` (both adapters keep their RNG this way)."""

    _key: Any

    def _next_key(self):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        self._key, key = jax.random.split(self._key)
        return key


class GymnasiumEnv(_KeyStream, gymnasium.Env):
    """One normrl environment; seeding goes through ``reset(seed=...)`` as usual."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, env_id: str = "Store-v0", render_mode: str | None = None, **kwargs: Any):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.env, self.params = make(env_id, **kwargs)
        self.render_mode = render_mode
        self.observation_space, self.action_space = _spaces(self.env)
        self._reset, self._step = self.env.jit_reset, self.env.jit_step
        self._key = jax.random.key(0)
        self._state = None


    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.key(seed)
        elif self._state is None:  # unseeded first reset: draw from gymnasium's own RNG
            self._key = jax.random.key(int(self.np_random.integers(2**31)))
        obs, self._state = self._reset(self._next_key(), self.params)
        return np.asarray(obs), _reset_info(np.asarray(self._state.ns))

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        obs, self._state, reward, terminated, truncated, info = self._step(
            self._next_key(), self._state, int(action), self.params)
        return (np.asarray(obs), float(reward), bool(terminated), bool(truncated), _info(info))

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return self.env.render(self._state)


class GymnasiumVectorEnv(_KeyStream, gymnasium.vector.VectorEnv):
    """``num_envs`` copies stepped together by one jitted, vmapped ``step_autoreset``."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"], "render_fps": 8,
        "autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(self, env_id: str = "Store-v0", num_envs: int = 16,
                 render_mode: str | None = None, reset_ratio: int = 1, **kwargs: Any):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        self.env, self.params = make(env_id, **kwargs)
        self.num_envs, self.render_mode, self.reset_ratio = num_envs, render_mode, reset_ratio
        self.single_observation_space, self.single_action_space = _spaces(self.env)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)
        self._key = jax.random.key(0)
        self._state = None


    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        if seed is not None:
            self._key = jax.random.key(seed if isinstance(seed, int) else int(seed[0]))
        keys = jax.random.split(self._next_key(), self.num_envs)
        obs, self._state = self.env.jit_batch_reset(keys, self.params)
        return np.asarray(obs), _reset_info(np.asarray(self._state.ns))

    def step(self, actions):
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax.numpy as jnp

        obs, self._state, reward, terminated, truncated, info = self.env.jit_batch_step(
            self._next_key(), self._state, jnp.asarray(actions, dtype=jnp.int32), self.params,
            reset_ratio=self.reset_ratio)
        out = _info(info)
        out["final_obs"] = np.asarray(info["final_obs"])
        return (np.asarray(obs), np.asarray(reward), np.asarray(terminated),
                np.asarray(truncated), out)

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        # lazy: keeps import normrl free of JAX (it registers these ids)
        import jax

        return self.env.render(jax.tree_util.tree_map(lambda x: x[0], self._state))


def register_envs() -> None:
    """Register ``normrl/Store-v0``, ``normrl/Store3-v0``, ``normrl/FactoryYard-v0``."""
    for env_id in ENV_IDS:
        name = f"normrl/{env_id}"
        if name in gymnasium.registry:
            continue
        gymnasium.register(id=name, entry_point=f"{ENTRY}:GymnasiumEnv",
                           vector_entry_point=f"{ENTRY}:GymnasiumVectorEnv",
                           kwargs={"env_id": env_id}, max_episode_steps=None,
                           disable_env_checker=True)
