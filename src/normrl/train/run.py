"""``normrl train``: a PPO run over N seeds with metrics, checkpoints and a summary.

The run advances in chunks of ``log_every`` updates (one compiled call for all seeds); after
each chunk it writes one metrics row per seed, and every ``checkpoint_every`` updates, or at
the end of the first chunk after ``checkpoint_seconds``, an atomic checkpoint of everything
the run needs to continue (parameters, optimiser state, environment states, RNG, step count,
config). ``--resume`` restarts from it and, since chunk boundaries (which the time-based
checkpoints do not move) and RNG streams are the same, ends with the same metrics as an
uninterrupted run. A resume validates the checkpoint, the run's config.json and its metrics
before it changes anything in the directory.
A watchdog aborts with a stack dump if a chunk takes far longer than it should, so a stalled
XLA thread pool fails loudly instead of hanging.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from normrl._io import DirectoryLock, prepare_out, write_json_atomic
from normrl.errors import NormrlError
from normrl.train.config import TrainConfig
from normrl.train.devices import mesh_size, seed_mesh, shard_over_seeds
from normrl.train.metrics import (
    POOLED_EPISODES_99,
    MetricsWriter,
    aggregate,
    columns,
    pooled,
    read_metrics,
    rows_to_keep,
    steps_to,
)
from normrl.train.tensorboard import trim_events
from normrl.train.trainer import make_env, trainer_for

CHECKPOINT = "checkpoint.npz"
# besides every --checkpoint-every updates: a kill loses at most about this much work
CHECKPOINT_SECONDS = 60.0


@dataclass
class TrainResult:
    summary: dict[str, Any]
    runners: Any
    trainer: Any


def steps_to_threshold(rows: list[dict], seed: int, min_episodes: float,
                       threshold: float = 0.9) -> int | None:
    """The first logged env step with adherence ≥ threshold over at least ``min_episodes``
    finished episodes: early rows hold only the episodes that ended early, which under the
    adherence reward are the adherent ones, so a row of a handful of episodes reads high."""
    for row in rows:
        if (row["seed"] == seed and row["episodes"] >= min_episodes
                and row["adherence_rate"] >= threshold):
            return int(row["env_steps"])
    return None


def check_frame(config: TrainConfig) -> None:
    """Refuse to fine-tune a policy in the other observation frame (the same size, so the
    layout check lets it through)."""
    # lazy: the normrl command starts without JAX
    from normrl.train.checkpoint import read_header

    source = read_header(config.init_from)["config"]
    if bool(source.get("egocentric", False)) != config.egocentric:
        flag = "--egocentric" if config.egocentric else "--no-egocentric"
        raise NormrlError(f"{config.init_from}: its policy was trained with the other "
                          f"observation frame than this run's {flag}; pass the same")


def run_training(config: TrainConfig, resume: bool = False, progress: bool | None = None,
                 stall_timeout: float = 1800.0,
                 checkpoint_seconds: float = CHECKPOINT_SECONDS) -> TrainResult:
    """Train ``config`` into ``config.out`` (a lock there keeps a second run out); ``resume``
    continues the run saved there, wherever the directory now is."""
    out = Path(config.out)
    if resume and not (out / CHECKPOINT).is_file():
        raise NormrlError(f"{out}: no {CHECKPOINT} to resume from (a run writes its first "
                          "checkpoint after --checkpoint-every updates or a minute)")
    prepare_out(out)
    with DirectoryLock(out, "training run"):
        return _run(config, out, resume, progress, stall_timeout, checkpoint_seconds)


def _run(config: TrainConfig, out: Path, resume: bool, progress: bool | None,
         stall_timeout: float, checkpoint_seconds: float) -> TrainResult:
    # lazy: the normrl command starts without JAX, so the host device count stays settable
    import jax

    # lazy: the normrl command starts without JAX
    from normrl.train.checkpoint import (check_against_run, load_checkpoint, read_header,
                                         save_checkpoint)
    from normrl.train.ppo import init_vmapped, train_chunk_vmapped

    checkpoint_path = out / CHECKPOINT
    if resume:
        header = read_header(checkpoint_path)
        # every setting but where it writes: a moved or copied run resumes where it now is
        check_against_run(checkpoint_path, header, [k for k in header["config"] if k != "out"])
        config = dataclasses.replace(TrainConfig.from_json(header["config"]), out=str(out))
    elif checkpoint_path.exists():
        raise NormrlError(f"{out} already holds a run; pass --resume to continue it or choose "
                          "another --out")
    else:  # the checkpoint records the precision that ran, so a resume runs the same
        config = config.resolved()
    env, _ = make_env(config)
    trainer = trainer_for(config)
    keys = jax.vmap(lambda s: jax.random.PRNGKey(s))(np.arange(config.seeds) + config.seed)

    if config.init_from and not resume:
        check_frame(config)
    start = time.perf_counter()
    runners = init_vmapped(trainer, keys)
    if config.init_from and not resume:
        # lazy: the normrl command starts without JAX
        from normrl.train.evaluate import check_layout, load_trial_params

        source_params, source_header = load_trial_params(config.init_from, config.seeds)
        check_layout(env, source_header, config.init_from)
        source_recurrent = int(source_header["config"].get("recurrent", 0))
        if source_recurrent != config.recurrent:
            raise NormrlError(f"{config.init_from}: its policy has --recurrent "
                              f"{source_recurrent}, this run --recurrent {config.recurrent}; "
                              "fine-tuning keeps the network, so pass the same")
        runners = runners._replace(params=source_params,
                                   opt_state=jax.vmap(trainer.optimizer.init)(source_params))
    norm_names = [str(n) for n in env.institution.norms]
    done_updates, previous_wall, kept = 0, 0.0, []
    # every violation committed while training, per trial and norm, shielded or not
    violations = np.zeros((config.seeds, len(norm_names)), np.int64)
    if resume:
        first = header
        runners, header = load_checkpoint(checkpoint_path, runners, schema=True)
        if header != first:
            raise NormrlError(f"{checkpoint_path}: it changed while it was being read")
        if header["norms"] != norm_names:
            raise NormrlError(f"{checkpoint_path}: it was trained on the norms "
                              f"{', '.join(header['norms'])}; institution "
                              f"'{config.institution}' now has {', '.join(norm_names)}")
        done_updates, previous_wall = header["updates"], float(header["wall_seconds"])
        violations = committed_violations(header, violations.shape, checkpoint_path)
        kept = rows_to_keep(out / "metrics.csv", columns(norm_names), done_updates,
                            config.seeds)
    # everything is validated: only now does the run directory change
    trim_events(out / "tensorboard", done_updates * config.batch_size)
    mesh = seed_mesh(config.seeds)
    runners = shard_over_seeds(runners, mesh)
    writer = MetricsWriter(out, norm_names, config.seeds, kept)
    write_json_atomic(out / "config.json", config.to_json())

    bar = None
    if progress is not False:
        bar = tqdm(total=config.num_updates * config.batch_size * config.seeds, unit="step",
                   unit_scale=True, initial=done_updates * config.batch_size * config.seeds,
                   desc="training", disable=None if progress is None else False)
    compile_seconds, timed_steps, timed_seconds = None, 0, 0.0
    last_checkpoint = time.monotonic()
    compiled_chunks: set[int] = set()  # each chunk length is one program, compiled at first use
    try:
        while done_updates < config.num_updates:
            until_checkpoint = config.checkpoint_every - done_updates % config.checkpoint_every
            chunk = min(config.log_every, config.num_updates - done_updates, until_checkpoint)
            faulthandler.dump_traceback_later(stall_timeout, exit=True)
            chunk_start = time.perf_counter()
            runners, metrics = train_chunk_vmapped(trainer, runners, chunk, mesh)
            metrics = jax.device_get(metrics)
            if "training_violations" in metrics:  # [seeds, chunk, N]
                violations += np.asarray(metrics["training_violations"], np.int64).sum(axis=1)
            seconds = time.perf_counter() - chunk_start
            faulthandler.cancel_dump_traceback_later()
            steps = chunk * config.batch_size * config.seeds
            if chunk not in compiled_chunks:  # it compiled (a ragged last chunk too): not timed
                compiled_chunks.add(chunk)
                compile_seconds = (compile_seconds or 0.0) + seconds
            else:
                timed_steps, timed_seconds = timed_steps + steps, timed_seconds + seconds
            done_updates += chunk
            rate = steps / seconds
            rows = [aggregate(metrics, s) for s in range(config.seeds)]
            for seed, row in enumerate(rows):
                writer.write(seed, done_updates, done_updates * config.batch_size, row, rate)
            if bar is not None:
                bar.update(steps)
                bar.set_postfix(steps_per_s=f"{rate:,.0f}",
                                adherence=f"{np.mean([r['adherence_rate'] for r in rows]):.2f}")
            if (done_updates % config.checkpoint_every == 0 or done_updates == config.num_updates
                    or time.monotonic() - last_checkpoint >= checkpoint_seconds):
                wall = previous_wall + time.perf_counter() - start
                save_checkpoint(checkpoint_path, runners,
                                {"config": config.to_json(), "updates": done_updates,
                                 "env_steps": done_updates * config.batch_size,
                                 "wall_seconds": wall, "norms": norm_names,
                                 "observation_size": env.observation_size,
                                 "num_actions": env.num_actions, "view": config.view,
                                 "training_violations": violations.tolist()})
                last_checkpoint = time.monotonic()
    finally:
        faulthandler.cancel_dump_traceback_later()
        writer.close()
        if bar is not None:
            bar.close()

    rows = read_metrics(out / "metrics.csv")
    last = {}
    for s in range(config.seeds):
        trial = [r for r in rows if r["seed"] == s]
        if not trial:
            raise NormrlError(f"{out / 'metrics.csv'}: no row of trial {s} is left, so the "
                              "run has no summary; train afresh into another --out")
        last[s] = trial[-1]
    wall = previous_wall + time.perf_counter() - start
    summary = {
        "final_adherence": [last[s]["adherence_rate"] for s in range(config.seeds)],
        "steps_to_90": [steps_to_threshold(rows, s, config.num_envs)
                        for s in range(config.seeds)],
        # over the trailing rows pooled to >= 1,000 episodes: one row of a few hundred is too
        # noisy for 99 % (a policy at 98.5 % reads >= 99 % in a row of 300 a third of the time)
        "steps_to_99": [steps_to(pooled(rows, s, POOLED_EPISODES_99), 0.99)
                        for s in range(config.seeds)],
        "final_episode_length": [last[s]["episode_length"] for s in range(config.seeds)],
        # after compilation: the chunks of a length already compiled (None when there were none)
        "env_steps_per_second": (timed_steps / timed_seconds) if timed_seconds else None,
        "timed_env_steps": timed_steps,  # the env steps (all trials) that figure counts
        "overall_env_steps_per_second": (done_updates * config.batch_size * config.seeds
                                         / max(wall, 1e-9)),
        "compile_seconds": compile_seconds,
        "devices": mesh_size(mesh),  # the trials were split over this many (CPU) devices
        "wall_seconds": wall,
        "env_steps_per_seed": done_updates * config.batch_size,
        "norms": norm_names,
        # per trial, one count per norm (in the order of norms) of the violations committed
        # during training
        "training_violations": violations.tolist(),
        "config": config.to_json(),
    }
    write_json_atomic(out / "summary.json", summary)
    return TrainResult(summary, runners, trainer)



def committed_violations(header: dict, shape: tuple[int, int], path: Path) -> np.ndarray:
    """The violations committed before the checkpoint (int64[seeds, N]), from its header;
    zeros for a checkpoint written before the header kept them."""
    value = header.get("training_violations")
    if value is None:
        return np.zeros(shape, np.int64)
    try:
        counts = np.asarray(value)
        ok = counts.shape == shape and counts.dtype.kind in "iu" and (counts >= 0).all()
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise NormrlError(f"{path}: header field 'training_violations' must be {shape[0]} "
                          f"lists of {shape[1]} counts, one per trial and norm")
    return counts.astype(np.int64)
