"""The Ride institution on Gymnasium's Taxi, trained with Stable-Baselines3 PPO.

    python examples/taxi/taxi.py [--steps 300000] [--episodes 500] [--seed 0] [--json FILE]
    python examples/taxi/taxi.py --institution store     # the paper's Store institution instead

Taxi is Gymnasium's own environment; normrl sees it only through the files next to this one
(an institution, a domain, a grounding) and :class:`TaxiLabeler`, which reads Taxi's state
and says which atoms are true after each step. Trains PPO through ``NormWrapper`` and then
measures the adherence rate of the greedy policy on fresh episodes. Needs
``pip install normrl[gym,sb3]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from normrl.adapters.norm_wrapper import NormWrapper

HERE = Path(__file__).resolve().parent
ACTIONS = ("south", "north", "east", "west", "pickup", "dropoff")  # Taxi's action order
IN_TAXI = 4  # Taxi's passenger location index meaning "in the taxi"
STATES = 500  # Taxi's state count: 25 cells x 5 passenger locations x 4 destinations
INSTITUTIONS = {
    "ride": (HERE / "ride.yaml", HERE / "taxi.domain.yaml", HERE / "taxi.grounding.yaml"),
    "store": (HERE.parent.parent / "institutions" / "store-basic.yaml",
              HERE / "taxi.domain.yaml", HERE / "store.grounding.yaml"),
}


class TaxiLabeler:
    """Taxi's state -> the atoms of the taxi domain.

    It reads Taxi's state index (``env.unwrapped.s``), not the observation, so it works
    under any observation wrapper. Whether a pickup picked the passenger up depends on where
    the passenger was before the step, so it keeps the previous state (the wrapper calls
    ``reset`` at every episode's start).
    """

    def __init__(self) -> None:
        self.before: tuple[int, int, int, int] | None = None

    def reset(self, obs: Any, info: dict, env: gymnasium.Env) -> None:
        self.before = tuple(env.unwrapped.decode(int(env.unwrapped.s)))

    def __call__(self, obs: Any, action: Any, info: dict, env: gymnasium.Env) -> dict:
        taxi = env.unwrapped
        row, col, passenger, dest = taxi.decode(int(taxi.s))
        was = self.before[2] if self.before is not None else passenger
        self.before = (row, col, passenger, dest)
        behavior = ACTIONS[int(action)]
        cell = (row, col)
        atoms: dict[str, list] = {"active": [("taxi", behavior)], "at": [], "used": []}
        if passenger == IN_TAXI or taxi.locs[passenger] == cell:
            atoms["at"].append(("taxi", "passenger"))
        if taxi.locs[dest] == cell:
            atoms["at"].append(("taxi", "destination"))
        if behavior == "pickup" and was != IN_TAXI and passenger == IN_TAXI:
            atoms["used"].append(("taxi", "pickup", "passenger"))
        if behavior == "dropoff" and was == IN_TAXI and passenger != IN_TAXI:
            atoms["used"].append(("taxi", "dropoff", "passenger"))
        if passenger == IN_TAXI:
            atoms["carries"] = [("taxi", "passenger")]
        return atoms


class BatchTaxiLabeler:
    """:class:`TaxiLabeler` for a vector env of Taxis, in one vectorised pass over the batch
    of observations (Taxi's state indices): each class comes back as a bool array
    ``[num_envs, *shape]``, which :class:`~normrl.adapters.NormVectorWrapper` reads without
    looking atoms up by name. What depends on the state alone (where the taxi is, whether
    it carries the passenger) is a table over Taxi's 500 states, built once; ``used``, which
    also depends on the action and the state before, is a table over (action, carried
    before, carried now). A step is a few array lookups."""

    def __init__(self, num_envs: int, locs: Any = ((0, 0), (0, 4), (4, 0), (4, 3))) -> None:
        self.locs = np.asarray(locs)
        self.was = np.ones(num_envs, np.intp)  # 1 where the passenger was in the taxi
        row, col, passenger, dest = self.decode(np.arange(STATES))
        cell = np.stack([row, col], axis=1)
        carried = passenger == IN_TAXI
        at_stand = (self.locs[np.minimum(passenger, 3)] == cell).all(axis=1) & ~carried
        at_dest = (self.locs[dest] == cell).all(axis=1)
        self._carried = carried.astype(np.intp)  # an index into the used table
        self._at = np.stack([carried | at_stand, at_dest], axis=1)[:, None, :]
        self._carries = np.stack([carried, np.zeros(STATES, bool)], axis=1)[:, None, :]
        self._active = np.eye(len(ACTIONS), dtype=bool)[:, None, :]
        # used[action, carried before, carried now]: objects passenger, destination
        self._used = np.zeros((len(ACTIONS), 2, 2, 1, len(ACTIONS), 2), bool)
        self._used[ACTIONS.index("pickup"), 0, 1, 0, ACTIONS.index("pickup"), 0] = True
        self._used[ACTIONS.index("dropoff"), 1, 0, 0, ACTIONS.index("dropoff"), 0] = True

    @staticmethod
    def decode(states: np.ndarray) -> tuple[np.ndarray, ...]:
        states = np.asarray(states, np.int64)
        dest, states = states % 4, states // 4
        passenger, states = states % 5, states // 5
        return states // 5, states % 5, passenger, dest

    def reset(self, obs: Any, infos: dict, env: Any, mask: np.ndarray) -> None:
        self.was[mask] = self._carried[np.asarray(obs, np.intp)][mask]

    def __call__(self, obs: Any, actions: Any, infos: dict, env: Any) -> dict:
        states, actions = np.asarray(obs, np.intp), np.asarray(actions, np.intp)
        carried = self._carried[states]
        used = self._used[actions, self.was, carried]
        self.was = carried
        return {"active": self._active[actions], "used": used, "at": self._at[states],
                "carries": self._carries[states]}


class TaxiFeatures(gymnasium.ObservationWrapper, gymnasium.utils.RecordConstructorArgs):
    """Taxi's state index as a Box that ``observe_norms`` can extend: ``onehot`` over the 500
    states (a table, in effect), or ``factored`` one-hots of row, column, passenger location
    and destination (19 numbers; the network must learn the conjunctions itself)."""

    def __init__(self, env: gymnasium.Env, features: str = "onehot"):
        gymnasium.utils.RecordConstructorArgs.__init__(self, features=features)
        gymnasium.ObservationWrapper.__init__(self, env)
        if features == "onehot":
            self._table = np.eye(500, dtype=np.float32)
        elif features == "factored":
            self._table = np.stack([self._factored(s) for s in range(500)])
        else:
            raise ValueError(f"features must be 'onehot' or 'factored', not {features!r}")
        size = self._table.shape[1]
        self.observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)

    def _factored(self, state: int) -> np.ndarray:
        row, col, passenger, dest = self.env.unwrapped.decode(state)
        out = np.zeros(19, np.float32)
        out[[row, 5 + col, 10 + passenger, 15 + dest]] = 1.0
        return out

    def observation(self, observation: Any) -> np.ndarray:
        return self._table[int(observation)]


def taxi_id() -> str:
    """Taxi-v4 where this gymnasium has it, else Taxi-v3 (gymnasium before 1.3, such as the
    one Ray pins). v4 changed only the ``is_rainy`` and ``fickle_passenger`` options, both off
    here, so the two play the same deterministic Taxi."""
    return "Taxi-v4" if "Taxi-v4" in gymnasium.registry else "Taxi-v3"


def make_env(institution: str = "ride", reward: str = "restart_after_violation",
             record: str | None = None, observe_norms: bool = True, taxi_reward: bool = False,
             features: str = "onehot", terminate_on_violation: bool = True) -> NormWrapper:
    """The Taxi with the institution's norms, ending at adherence and at the first violation.

    ``taxi_reward``: keep Taxi's own reward (-1 a step, -10 a bad pickup or dropoff, +20 a
    delivery) under the norm reward. Off by default: with it, ending an episode early by a
    violation (-10) beats wandering for 200 steps (-200), and PPO learns exactly that first;
    with the norm reward alone the institution is the whole task, as in the paper's store."""
    env = gymnasium.make(taxi_id())
    if not taxi_reward:
        env = gymnasium.wrappers.TransformReward(env, lambda r: 0.0)
    env = TaxiFeatures(env, features)
    return NormWrapper(env, *INSTITUTIONS[institution], labeling=TaxiLabeler(), reward=reward,
                       observe_norms=observe_norms, record=record,
                       terminate_on_violation=terminate_on_violation)


def shortest_ride(env: gymnasium.Env) -> int:
    """Steps of the shortest adherent episode from the current state: breadth-first search on
    Taxi's own transition model (``P``) to its successful dropoff. Bad pickups and dropoffs
    never shorten a ride, so the shortest episode Taxi ends is the shortest adherent one."""
    taxi = env.unwrapped
    frontier, seen, depth = [int(taxi.s)], {int(taxi.s)}, 0
    while frontier:
        depth += 1
        following = []
        for state in frontier:
            for transitions in taxi.P[state].values():
                _, nxt, _, terminated = transitions[0]
                if terminated:
                    return depth
                if nxt not in seen:
                    seen.add(nxt)
                    following.append(nxt)
        frontier = following
    raise ValueError("no ride from this state")


def adherence_rate(model: Any, episodes: int, seed: int, record: str | None = None,
                   **env_options: Any) -> dict[str, float]:
    """The greedy policy on fresh episodes: how many adhere at their end, and their length."""
    env = make_env(record=record, **env_options)
    adhered, steps, shortest = 0, [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=10_000 + seed * episodes + episode)
        shortest.append(shortest_ride(env))
        done, t = False, 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            done, t = terminated or truncated, t + 1
        adhered += info["adheres"]
        steps.append(t)
    env.close()
    return {"adherence_rate": adhered / episodes, "mean_steps": float(np.mean(steps)),
            "shortest_mean_steps": float(np.mean(shortest)), "episodes": episodes}


def train(steps: int, seed: int, n_envs: int = 8, **env_options: Any) -> Any:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)  # a 2x64 MLP gains nothing from more threads
    vec = make_vec_env(lambda: make_env(**env_options), n_envs=n_envs, seed=seed)
    model = PPO("MlpPolicy", vec, n_steps=256, batch_size=512, n_epochs=4, learning_rate=1e-3,
                gamma=0.99, ent_coef=0.01, policy_kwargs={"net_arch": [64, 64]}, seed=seed,
                verbose=0)
    model.learn(total_timesteps=steps)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--episodes", type=int, default=500, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--institution", choices=sorted(INSTITUTIONS), default="ride")
    parser.add_argument("--reward", default="restart_after_violation", help="norm reward family")
    parser.add_argument("--features", choices=("onehot", "factored"), default="onehot")
    parser.add_argument("--taxi-reward", action="store_true",
                        help="add Taxi's own reward to the norm reward")
    parser.add_argument("--record", help="record evaluation episodes, e.g. 'runs/ep{episode}.jsonl'")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = parser.parse_args()
    options = {"institution": args.institution, "reward": args.reward,
               "features": args.features, "taxi_reward": args.taxi_reward}
    start = time.perf_counter()
    model = train(args.steps, args.seed, **options)
    seconds = time.perf_counter() - start
    result = {**options, "train_steps": args.steps, "seed": args.seed,
              "train_seconds": seconds, "env_steps_per_s": args.steps / seconds,
              **adherence_rate(model, args.episodes, args.seed, args.record, **options)}
    print(f"{options}: {args.steps:,} PPO steps in {seconds:.0f} s "
          f"({result['env_steps_per_s']:,.0f} steps/s); the greedy policy adheres in "
          f"{result['adherence_rate']:.1%} of {args.episodes} episodes, "
          f"{result['mean_steps']:.2f} steps on average (shortest: "
          f"{result['shortest_mean_steps']:.2f})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
