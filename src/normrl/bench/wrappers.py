"""The Python path: what :class:`~normrl.adapters.norm_wrapper.NormWrapper` and
:class:`~normrl.adapters.norm_vector_wrapper.NormVectorWrapper` add to a Gymnasium step,
SB3 PPO on a wrapped environment against the raw one, and ``normrl verify`` on a short file.

Each overhead is (wrapped − raw) CPU time per step, both loops timed in alternation in this
process with the same pre-drawn actions and seeds, the median over rounds of each round's
difference. The NumPy backend's memo of transitions is shared by the wrappers of one setting
in a process (as a user's copies of an env share it), so rounds after the first find most
transitions computed (the SB3 rows keep every round's figure in the details). The wrapped environment ends episodes at a
violation, so the raw loop replays its resets: both do the same environment work, and the
difference is what the wrapper adds (labeling function included). The institution is the
5-norm Store (``institutions/store.yaml``) with ``restart_after_violation``, grounded into
Taxi and into FrozenLake.
"""

from __future__ import annotations

import importlib.util
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from normrl import Grounding, load_institution
from normrl.domain import load_domain, parse_domain
from normrl.setting import Setting

ROOT = Path(__file__).resolve().parents[3]
TAXI_EXAMPLE = ROOT / "examples" / "taxi" / "taxi.py"
VERIFY_FILES = ("institutions/store.yaml", "institutions/store-3.domain.yaml",
                "institutions/store-3.grounding.yaml", "examples/store-robby.jsonl")
OVERHEAD_TARGET_US, VECTOR_TARGET_US, SB3_RATIO_TARGET, VERIFY_TARGET_S = 25.0, 5.0, 0.9, 0.6
REWARD = "restart_after_violation"
# the Store's five norms on Taxi: picking the passenger up is getting the goods, dropping
# them off at the destination is paying, and heading north from the destination is leaving
TAXI_GROUNDING = {"roles": {"Buyer": ["taxi"]},
                  "acts": {"GetGoods": ["pickup"], "Pay": ["dropoff"], "Exit": ["north"]},
                  "arts": {"Goods": ["passenger"], "PayPlace": ["destination"],
                           "ExitPlace": ["destination"]}}
LAKE_DOMAIN = """
domain: lake
agents: [elf]
behaviors: [left, down, right, up]
objects: [start, frozen, hole, goal]
can: {elf: [left, down, right, up]}
"""
LAKE_GROUNDING = {"roles": {"Buyer": ["elf"]},
                  "acts": {"GetGoods": ["down"], "Pay": ["right"], "Exit": ["up"]},
                  "arts": {"Goods": ["frozen"], "PayPlace": ["frozen", "goal"],
                           "ExitPlace": ["goal"]}}
LAKE_TILES = {b"S": "start", b"F": "frozen", b"H": "hole", b"G": "goal"}
LAKE_ACTIONS = ("left", "down", "right", "up")


clock = time.process_time
"""The overheads are CPU time of this process: on a machine shared with other work, wall
time also counts the time others hold the cores."""


def _taxi_module():
    if not TAXI_EXAMPLE.exists():
        raise ImportError("the wrapper figures need a source checkout (examples/taxi/taxi.py)")
    spec = importlib.util.spec_from_file_location("normrl_bench_taxi", TAXI_EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class LakeLabeler:
    """FrozenLake's state -> atoms: the move, the tile it lands on, which it uses."""

    def __call__(self, obs: Any, action: Any, info: dict, env: Any) -> dict:
        lake = env.unwrapped
        ncol = lake.desc.shape[1]
        tile = LAKE_TILES[bytes(lake.desc[int(obs) // ncol, int(obs) % ncol])]
        behavior = LAKE_ACTIONS[int(action)]
        return {"active": [("elf", behavior)], "at": [("elf", tile)],
                "used": [("elf", behavior, tile)]}


def _setting(domain, grounding):
    institution = load_institution(ROOT / "src" / "normrl" / "institutions" / "store.yaml")
    return Setting(institution, domain, Grounding.from_dict(grounding))


def _envs(name: str) -> tuple[Callable[[], Any], Callable[..., Any]]:
    """(make the raw env, wrap an env given the keyword arguments of NormWrapper)."""
    # lazy: keeps the gym extra optional
    import gymnasium

    # lazy: keeps the gym extra optional
    from normrl.adapters.norm_wrapper import NormWrapper

    if name == "taxi":
        taxi = _taxi_module()
        setting = _setting(load_domain(TAXI_EXAMPLE.parent / "taxi.domain.yaml"), TAXI_GROUNDING)
        make, labeler = (lambda: gymnasium.make(taxi.taxi_id())), taxi.TaxiLabeler
    else:
        setting = _setting(parse_domain(LAKE_DOMAIN), LAKE_GROUNDING)
        make, labeler = (lambda: gymnasium.make("FrozenLake-v1")), LakeLabeler
    return make, lambda env, **kw: NormWrapper(env, setting, labeling=labeler(),
                                               **{"reward": REWARD, **kw})


def _schedule(env, actions: np.ndarray, seed: int) -> np.ndarray:
    """bool[steps]: after which steps the wrapped env's episodes end (by Taxi or the norms)."""
    ends = np.zeros(len(actions), bool)
    env.reset(seed=seed)
    for t, action in enumerate(actions.tolist()):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            ends[t] = True
            env.reset()
    return ends


def _loop(env, actions: np.ndarray, ends: np.ndarray, seed: int) -> float:
    """Seconds to step ``env`` through ``actions``, resetting after the steps ``ends`` marks,
    so that the raw env does exactly the wrapped env's work below the wrapper."""
    start = clock()
    env.reset(seed=seed)
    for action, end in zip(actions.tolist(), ends.tolist()):
        env.step(action)
        if end:
            env.reset()
    return clock() - start


def _medians(times: dict[str, list[float]], work: int) -> dict[str, Any]:
    """Steps/s from the median time of each loop, and each wrapped loop's overhead in µs per
    step as the median over rounds of (wrapped − raw) in the same round."""
    out: dict[str, Any] = {"raw_steps_per_s": work / float(np.median(times["raw"]))}
    for key, wrapped in times.items():
        if key != "raw":
            out[f"{key}_steps_per_s"] = work / float(np.median(wrapped))
            out[f"{key}_overhead_us"] = float(np.median(
                np.subtract(wrapped, times["raw"]))) / work * 1e6
    return out


def overhead(name: str, steps: int, rounds: int, backends=("numpy",)) -> dict[str, Any]:
    """Raw and wrapped steps/s of one env, and the overhead per step, medians of ``rounds``
    alternating rounds; per backend. The raw env resets where the wrapped one ended an
    episode (at adherence, at a violation, or where Taxi itself ends it)."""
    make, wrap = _envs(name)
    raw = make()
    actions = np.random.default_rng(0).integers(raw.action_space.n, size=steps)
    wrapped = {b: wrap(make(), backend=b) for b in backends}
    ends = {r: _schedule(wrapped[backends[0]], actions, seed=r) for r in range(rounds)}
    for env in (raw, *wrapped.values()):  # warm up: compile (JAX), first transitions (NumPy)
        _loop(env, actions[:2000], ends[0][:2000], seed=0)
    times: dict[str, list[float]] = {"raw": [], **{b: [] for b in backends}}
    for r in range(rounds):
        times["raw"].append(_loop(raw, actions, ends[r], seed=r))
        for b, env in wrapped.items():
            times[b].append(_loop(env, actions, ends[r], seed=r))
    return {"env": raw.spec.id, "steps": steps, "rounds": rounds,
            "episodes": int(ends[0].sum()) + 1, **_medians(times, steps)}


def vector_overhead(num_envs: int, steps: int, rounds: int, backends=("numpy",),
                    labeling: str = "arrays") -> dict[str, Any]:
    """Per sub-environment step: NormVectorWrapper on ``num_envs`` Taxis in a SyncVectorEnv
    (AutoresetMode.DISABLED, ended sub-envs reset by mask), minus the raw vector env, with
    the example's batch labeler (``"arrays"``: bool arrays for the batch) or its per-env
    labeler (``"atoms"``)."""
    # lazy: keeps the gym extra optional
    import gymnasium
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    # lazy: keeps the gym extra optional
    from normrl.adapters.norm_vector_wrapper import NormVectorWrapper

    taxi = _taxi_module()
    setting = _envs("taxi")[1](gymnasium.make(taxi.taxi_id())).setting

    class BatchTaxi:  # the example's TaxiLabeler, one sub-env at a time
        def __init__(self):
            self.labelers = [taxi.TaxiLabeler() for _ in range(num_envs)]

        def reset(self, obs, infos, env, mask):
            for i in np.flatnonzero(mask):
                self.labelers[i].reset(None, {}, env.envs[i])

        def __call__(self, obs, actions, infos, env):
            return [lab(None, a, {}, e) for lab, a, e in zip(self.labelers, actions.tolist(),
                                                             env.envs)]

    labelers = {"atoms": BatchTaxi, "arrays": lambda: taxi.BatchTaxiLabeler(num_envs)}

    def make():
        return SyncVectorEnv([lambda: gymnasium.make(taxi.taxi_id()) for _ in range(num_envs)],
                             autoreset_mode=AutoresetMode.DISABLED)

    actions = np.random.default_rng(0).integers(6, size=(steps, num_envs))

    def schedule(env, seed):  # the wrapped env's ends, which the raw env then replays
        ends = np.zeros((steps, num_envs), bool)
        env.reset(seed=seed)
        for t, a in enumerate(actions):
            _, _, terminated, truncated, _ = env.step(a)
            ends[t] = terminated | truncated
            if ends[t].any():
                env.reset(options={"reset_mask": ends[t]})
        return ends

    def loop(env, ends, seed):
        start = clock()
        env.reset(seed=seed)
        for a, done in zip(actions, ends):
            env.step(a)
            if done.any():
                env.reset(options={"reset_mask": done})
        return clock() - start

    envs = {"raw": make(), **{b: NormVectorWrapper(make(), setting=setting,
                                                   labeling=labelers[labeling](), reward=REWARD,
                                                   backend=b) for b in backends}}
    ends = {r: schedule(envs[backends[0]], seed=r) for r in range(rounds)}
    for env in envs.values():
        loop(env, ends[0], seed=0)
    times: dict[str, list[float]] = {k: [] for k in envs}
    for r in range(rounds):  # alternating, so that a busy spell of the machine hits all alike
        for k, env in envs.items():
            times[k].append(loop(env, ends[r], seed=r))
    figures = _medians(times, steps * num_envs)  # per sub-environment step
    return {"num_envs": num_envs, "steps": steps, "rounds": rounds,
            **{k.replace("steps_per_s", "sub_env_steps_per_s").replace(
                "overhead_us", "overhead_us_per_sub_env"): v for k, v in figures.items()}}


def sb3_wrapped(steps: int, n_envs: int = 8, rounds: int = 2,
                rewards: tuple[str, ...] = ("stop_after_violation", REWARD)) -> dict[str, Any]:
    """SB3 PPO env steps/s on Taxi (one-hot states) raw and under NormWrapper with each of
    ``rewards``, the same PPO. ``stop_after_violation`` leaves the episodes as long as Taxi's
    own (until adherence); ``restart_after_violation`` ends them at the first violation, so
    the wrapped run also pays for many more of Taxi's resets. CPU time of this process (PPO
    on one torch thread). One model per side learns in chunks of one rollout and its update,
    the sides' chunks in alternation (raw, each wrapped, raw, ...), so that a busy spell of the
    machine falls on all alike; ``rounds`` times over, ``steps`` env steps per side in all.
    Each side's rate is its env steps over its summed time, the ratio that of the rates; the
    range of the rounds' ratios goes beside it."""
    # lazy: keeps the sb3 extra optional
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    taxi = _taxi_module()
    make, wrap = _envs("taxi")
    torch.set_num_threads(1)
    n_steps = 256
    chunk = n_steps * n_envs
    chunks = max(rounds, -(-steps // chunk))

    def model(factory):
        m = PPO("MlpPolicy", DummyVecEnv([factory] * n_envs), n_steps=n_steps, batch_size=512,
                n_epochs=4, seed=0, policy_kwargs={"net_arch": [64, 64]}, verbose=0)
        m.learn(total_timesteps=chunk)  # warm-up rollout and update
        return m

    factories = {"raw": lambda: taxi.TaxiFeatures(make()),
                 **{r: (lambda r=r: wrap(taxi.TaxiFeatures(make()), reward=r)) for r in rewards}}
    models = {k: model(factory) for k, factory in factories.items()}
    times: dict[str, list[float]] = {k: [] for k in factories}
    for _ in range(chunks):
        for k, m in models.items():
            start = clock()
            m.learn(total_timesteps=chunk, reset_num_timesteps=False)
            times[k].append(clock() - start)
    done = {k: models[k].num_timesteps - chunk for k in models}
    rate = {k: done[k] / sum(times[k]) for k in models}
    split = {k: np.array_split(np.asarray(t), rounds) for k, t in times.items()}
    out: dict[str, Any] = {"raw_env_steps_per_s": rate["raw"], "n_envs": n_envs,
                           "steps": chunks * chunk, "chunks": chunks, "rounds": rounds,
                           "times_s": times}
    for reward in rewards:
        ratios = [r.sum() / w.sum() for r, w in zip(split["raw"], split[reward])]
        out[reward] = {"wrapped_env_steps_per_s": rate[reward],
                       "ratio": rate[reward] / rate["raw"],
                       "ratio_range": (float(min(ratios)), float(max(ratios)))}
    return out


def verify_wall(repeats: int) -> dict[str, Any]:
    """``normrl verify`` on the 42-step example in a fresh interpreter, as a user runs it:
    median wall time and CPU time of the child, and whether JAX was imported. Python reads
    normrl's bytecode from a cache, as it does for an installed package (a first, untimed
    run writes it to a temporary ``PYTHONPYCACHEPREFIX``; a machine that sets
    ``PYTHONDONTWRITEBYTECODE`` would otherwise compile every module at every start)."""
    probe = ("import sys\nfrom normrl.cli import main\ncode = main(['verify', *sys.argv[1:]])\n"
             "print('jax imported:', 'jax' in sys.modules, file=sys.stderr)\nsys.exit(code)")
    command = [sys.executable, "-m", "normrl.cli", "verify", *VERIFY_FILES]
    cache = tempfile.TemporaryDirectory(prefix="normrl-bench-pycache-")
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
           "PYTHONPYCACHEPREFIX": cache.name}
    subprocess.run(command, cwd=ROOT, capture_output=True, env=env, check=False)  # writes the cache
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        if done.returncode not in (0, 1):
            raise RuntimeError(f"normrl verify failed: {done.stderr.strip()}")
    check = subprocess.run([sys.executable, "-c", probe, *VERIFY_FILES], cwd=ROOT,
                           capture_output=True, text=True, env=env)
    cache.cleanup()
    return {"wall_s": float(np.median(walls)), "cpu_s": float(np.median(cpus)), "walls": walls,
            "best_wall_s": min(walls), "jax_imported": "jax imported: True" in check.stderr}


def wrappers_section(quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:

    steps, rounds = (3000, 3) if quick else (20_000, 5)
    figures: dict[str, Any] = {}
    details: dict[str, Any] = {"load_before": os.getloadavg()}
    log(f"load average {details['load_before'][0]:.1f} on {os.cpu_count()} cores")
    for name in ("taxi", "lake"):
        row = overhead(name, steps, rounds, backends=("numpy", "jax"))
        details[name] = row
        log(f"{row['env']}: raw {row['raw_steps_per_s']:,.0f} steps/s, wrapped (NumPy) "
            f"{row['numpy_steps_per_s']:,.0f} steps/s: {row['numpy_overhead_us']:.1f} µs/step "
            f"(JAX backend {row['jax_overhead_us']:.0f} µs/step)")
        figures.update({f"{name}_raw_steps_per_s": row["raw_steps_per_s"],
                        f"{name}_wrapped_steps_per_s": row["numpy_steps_per_s"],
                        f"{name}_overhead_us": row["numpy_overhead_us"],
                        f"{name}_jax_overhead_us": row["jax_overhead_us"]})
    vector_steps = 100 if quick else 400
    sizes = (16, 64, 256) if quick else (16, 64, 256, 1024)
    crossover = []
    for num_envs in sizes:
        row = vector_overhead(num_envs, max(20, vector_steps * 64 // num_envs // 4),
                              3 if quick else 5, backends=("numpy", "jax"))
        crossover.append(row)
        log(f"NormVectorWrapper, {num_envs} Taxis: raw {row['raw_sub_env_steps_per_s']:,.0f}, "
            f"wrapped (NumPy) {row['numpy_sub_env_steps_per_s']:,.0f} sub-env steps/s: "
            f"{row['numpy_overhead_us_per_sub_env']:.2f} µs, JAX "
            f"{row['jax_overhead_us_per_sub_env']:.2f} µs per sub-env step")
    # the headline figure: longer loops, raw and NumPy only, since on a shared machine the
    # raw loop's spread is a few µs per sub-env step at the crossover table's length
    at64 = vector_overhead(64, 100 if quick else 400, 3 if quick else 7)
    log(f"NormVectorWrapper, 64 Taxis, {at64['steps']} steps x {at64['rounds']} rounds: raw "
        f"{at64['raw_sub_env_steps_per_s']:,.0f}, wrapped {at64['numpy_sub_env_steps_per_s']:,.0f}"
        f" sub-env steps/s: {at64['numpy_overhead_us_per_sub_env']:.2f} µs per sub-env step")
    figures["vector64_raw_steps_per_s"] = at64["raw_sub_env_steps_per_s"]
    figures["vector64_wrapped_steps_per_s"] = at64["numpy_sub_env_steps_per_s"]
    figures["vector64_overhead_us"] = at64["numpy_overhead_us_per_sub_env"]
    figures["vector64_jax_overhead_us"] = next(
        r for r in crossover if r["num_envs"] == 64)["jax_overhead_us_per_sub_env"]
    details["vector"], details["vector64"] = crossover, at64
    try:
        # lazy: keeps the sb3 extra optional
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        figures["sb3_skipped"] = 'Stable-Baselines3 is not installed (pip install "normrl[sb3]")'
    else:
        row = sb3_wrapped(4096 if quick else 20_000, rounds=1 if quick else 5)
        details["sb3"] = row
        figures["sb3_raw_steps_per_s"] = row["raw_env_steps_per_s"]
        figures["sb3_wrapped_steps_per_s"] = row["stop_after_violation"]["wrapped_env_steps_per_s"]
        figures["sb3_wrapped_ratio"] = row["stop_after_violation"]["ratio"]
        figures["sb3_restart_ratio"] = row[REWARD]["ratio"]
        log(f"SB3 PPO on Taxi: raw {row['raw_env_steps_per_s']:,.0f} env steps/s; wrapped, "
            + ", ".join(f"{r} {row[r]['wrapped_env_steps_per_s']:,.0f} ({row[r]['ratio']:.1%})"
                        for r in ("stop_after_violation", REWARD)))
    row = verify_wall(3 if quick else 7)
    details["verify"] = row
    figures["verify42_wall_s"] = row["wall_s"]
    figures["verify42_cpu_s"] = row["cpu_s"]
    figures["verify_imports_jax"] = float(row["jax_imported"])
    log(f"normrl verify, 42 steps: {row['wall_s']:.2f} s wall, {row['cpu_s']:.2f} s CPU; JAX "
        f"imported: {row['jax_imported']}")
    details["load_after"] = os.getloadavg()
    figures["load_average"] = (details["load_before"][0] + details["load_after"][0]) / 2
    log(f"load average {details['load_after'][0]:.1f} at the end")
    figures["details"] = details
    return figures
