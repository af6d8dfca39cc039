"""Multi-agent PPO on the market with RLlib (Ray), the way to train past one machine.

    from normrl.adapters.rllib import train_market
    for row in train_market(iterations=2, seed=0, env_config={"items": 3, "max_steps": 100}):
        print(row["iteration"], row["return_mean"], row["env_steps_sampled"], row["adherence"])

Each agent of the market (``robby`` the buyer, ``kobby`` the seller) gets its own RLModule
(independent PPO learners, mapped by agent id), on RLlib's new API stack. The environment is
:func:`normrl.adapters.pettingzoo.parallel_env` wrapped in RLlib's ``ParallelPettingZooEnv``.
To use a multi-node Ray cluster, start Ray there and pass ``address="auto"`` (or
``"ray://head:10001"``) and ``num_env_runners=N``: sampling is then spread over N actors.

Ray is an optional extra (``pip install "normrl[rllib]"``); nothing is imported until used.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ray.rllib.algorithms.ppo import PPOConfig

ENV_NAME = "normrl_market"
"""The name :func:`register_market` registers the market under with Ray Tune's registry."""

_INSTALL = 'RLlib training needs Ray with RLlib: pip install "normrl[rllib]"'


def _require_ray() -> None:
    try:
        # lazy: keeps the rllib extra optional
        import ray
        import ray.rllib  # noqa: F401
    except ImportError as error:
        raise ImportError(_INSTALL) from error
    try:
        # lazy: keeps the sb3 extra optional
        import torch  # noqa: F401
    except ImportError as error:
        # ray[rllib] does not require a framework, and a plain "torch" requirement would pull
        # the multi-gigabyte CUDA build onto CPU-only machines, so the choice is left to users
        raise ImportError("RLlib's PPO here runs on PyTorch, which is not installed: "
                          "pip install torch (the CPU build is enough)") from error


def _make_env(env_config: Mapping[str, Any]):
    # lazy: keeps the rllib extra optional
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    # lazy: keeps the gym and pettingzoo extras optional
    from normrl.adapters.pettingzoo import parallel_env

    # env_config is an EnvContext on the runners; only its items are make_market's kwargs
    return ParallelPettingZooEnv(parallel_env("Market-v0", **dict(env_config)))


def register_market(name: str = ENV_NAME) -> str:
    """Register the market (a ``ParallelPettingZooEnv``) as an RLlib environment; its name."""
    _require_ray()
    # lazy: keeps the rllib extra optional
    from ray.tune.registry import register_env

    register_env(name, _make_env)
    return name


def _module_per_agent(agent_id: str, *args: Any, **kwargs: Any) -> str:
    # module-level (not a lambda) so remote env runners unpickle it by reference
    return agent_id


def _log_adherence(*, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
    # the trajectory is joint, so every agent's last info holds the same verdict
    if metrics_logger is None:
        return
    infos = episode.get_infos(-1)
    info = next(iter(infos.values()), None) if infos else None
    if info and "adheres" in info:
        metrics_logger.log_value("adherence", float(info["adheres"]), reduce="mean")


def market_ppo_config(*, seed: int = 0, env_config: Mapping[str, Any] | None = None,
                      hidden: Sequence[int] = (64, 64), num_env_runners: int = 0,
                      num_envs_per_env_runner: int = 1, train_batch_size: int = 1000,
                      minibatch_size: int = 250, num_epochs: int = 4,
                      lr: float = 3e-4) -> PPOConfig:
    """A PPOConfig with one RLModule per market agent, a small MLP and the adherence callback.

    ``env_config`` is passed to :func:`normrl.envs.market.make.make_market` (``items``, ``view``,
    ``reward``, ``max_steps``...). ``num_env_runners=0`` samples in the driver process (one
    CPU); on a cluster raise it, each runner being a Ray actor with one CPU.
    """
    _require_ray()
    # lazy: keeps the rllib extra optional
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    # lazy: keeps the gym and pettingzoo extras optional
    from normrl.adapters.pettingzoo import parallel_env

    env_config = dict(env_config or {})
    # building the env only reads the domain (no JAX compilation), and the institution decides
    # who the agents are
    agents = list(parallel_env("Market-v0", **env_config).possible_agents)
    return (
        PPOConfig()
        .environment(register_market(), env_config=env_config)
        .framework("torch")
        .env_runners(num_env_runners=num_env_runners,
                     num_envs_per_env_runner=num_envs_per_env_runner)
        .multi_agent(policies=set(agents), policy_mapping_fn=_module_per_agent)
        .rl_module(rl_module_spec=MultiRLModuleSpec(
                       rl_module_specs={agent: RLModuleSpec() for agent in agents}),
                   model_config=DefaultModelConfig(fcnet_hiddens=list(hidden)))
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size,
                  num_epochs=num_epochs, lr=lr)
        .callbacks(on_episode_end=_log_adherence)
        .debugging(seed=seed)
    )


def _row(iteration: int, result: Mapping[str, Any], seconds: float) -> dict[str, Any]:
    runners = result.get("env_runners", {})
    return {
        "iteration": iteration,
        # absent until the first episode ends (an episode can outlast a training batch)
        "return_mean": {str(a): float(r)
                        for a, r in runners.get("agent_episode_returns_mean", {}).items()},
        "episodes": int(runners.get("num_episodes_lifetime", 0)),
        "env_steps_sampled": int(runners.get("num_env_steps_sampled_lifetime", 0)),
        "adherence": (float(runners["adherence"]) if "adherence" in runners else None),
        "seconds": seconds,
    }


def train_market(iterations: int, seed: int = 0, *, address: str | None = None,
                 num_cpus: int | None = 1, **config: Any) -> list[dict[str, Any]]:
    """Train multi-agent PPO on the market for ``iterations``; one metrics dict per iteration.

    Each row holds ``return_mean`` (episode return mean per agent id), ``episodes`` and
    ``env_steps_sampled`` (lifetime counts), ``adherence`` (the mean of the final ``adheres``
    of the episodes in the reporting window, None before one ends) and ``seconds`` (wall time
    of that iteration). Ray is started locally with ``num_cpus`` (``address=None``) or joined
    at ``address``, and shut down afterwards if this call started it. ``config`` goes to
    :func:`market_ppo_config`.
    """
    _require_ray()
    # lazy: keeps the rllib extra optional
    import ray

    started = not ray.is_initialized()
    if started:
        if address is None:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False)
    try:
        algo = market_ppo_config(seed=seed, **config).build_algo()
        try:
            rows = []
            for iteration in range(1, iterations + 1):
                start = time.perf_counter()
                result = algo.train()
                rows.append(_row(iteration, result, time.perf_counter() - start))
            return rows
        finally:
            algo.stop()
    finally:
        if started:
            ray.shutdown()
