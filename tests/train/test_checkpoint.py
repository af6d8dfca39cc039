from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from normrl.train.checkpoint import CheckpointError, load_checkpoint, read_header, save_checkpoint
from normrl.train.tensorboard import SummaryWriter, read_scalars


def _tree(seed=0):
    key = jax.random.PRNGKey(seed)
    return {"w": jax.random.normal(key, (3, 4)), "step": jnp.int32(7), "key": key,
            "typed_key": jax.random.key(seed), "nested": [jnp.arange(5), jnp.ones(2, bool)]}


def test_round_trip(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(1), {"updates": 3})
    loaded, header = load_checkpoint(path, _tree(0))
    assert header["updates"] == 3
    for a, b in zip(jax.tree.leaves(_tree(1)), jax.tree.leaves(loaded)):
        if jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key):
            a, b = jax.random.key_data(a), jax.random.key_data(b)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert not list(tmp_path.glob("*.tmp"))  # nothing half-written is left behind


def test_truncated_checkpoint_is_refused(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), {"updates": 1})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(path, _tree())


def test_garbage_and_foreign_files_are_refused(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip at all")
    with pytest.raises(CheckpointError, match="garbage.npz"):
        read_header(garbage)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(CheckpointError, match="not a normrl checkpoint"):
        load_checkpoint(foreign, _tree())
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        read_header(tmp_path / "missing.npz")


def test_mismatched_shapes_are_refused(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), {})
    other = _tree()
    other["w"] = jnp.zeros((3, 5))
    with pytest.raises(CheckpointError, match=r"expects float32\[3, 5\]"):
        load_checkpoint(path, other)
    with pytest.raises(CheckpointError, match="holds 6 arrays"):
        load_checkpoint(path, {"only": jnp.zeros(1)})


def test_tensorboard_events_round_trip(tmp_path):
    writer = SummaryWriter(tmp_path)
    writer.scalars(100, {"Environment/Cumulative Reward": 0.5, "Norms/x/fulfilled": 1.0})
    writer.scalars(200, {"Environment/Cumulative Reward": 1.25})
    writer.close()
    (path,) = tmp_path.glob("events.out.tfevents.*")
    assert read_scalars(path) == [(100, "Environment/Cumulative Reward", 0.5),
                                  (100, "Norms/x/fulfilled", 1.0),
                                  (200, "Environment/Cumulative Reward", 1.25)]


def test_crc32c_known_value():
    from normrl.train.tensorboard import crc32c

    assert crc32c(b"123456789") == 0xE3069283  # the standard check value of CRC-32C
