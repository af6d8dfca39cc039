from __future__ import annotations

import io
import json
import zipfile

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


# ---------------------------------------------------------------------------------------------
# checked before trusted: damaged zip headers and hand-edited run headers are one error

def _zip_field(data: bytes, signature: bytes, offset: int) -> int:
    """The position of a field ``offset`` bytes into the first header with ``signature``
    that belongs to a leaf (the local and central headers of ``leaf_00000.npy``)."""
    at = data.find(signature)
    while at >= 0:
        name_at = at + (30 if signature == b"PK\x03\x04" else 46)
        if data[name_at:name_at + 14] == b"leaf_00000.npy":
            return at + offset
        at = data.find(signature, at + 1)
    raise AssertionError("no such header")


# (header, field offset in it, field size, new value): a byte or a value off in a header field
ZIP_DAMAGE = {
    "local-method": (b"PK\x03\x04", 8, 2, 99), "central-method": (b"PK\x01\x02", 10, 2, 99),
    "central-method-deflate": (b"PK\x01\x02", 10, 2, 8),
    "central-version": (b"PK\x01\x02", 6, 2, 0xFF), "local-version": (b"PK\x03\x04", 4, 2, 0xFF),
    "central-encrypted": (b"PK\x01\x02", 8, 2, 1), "central-patched": (b"PK\x01\x02", 8, 2, 0x20),
    "central-strong-encryption": (b"PK\x01\x02", 8, 2, 0x40),
    "central-crc": (b"PK\x01\x02", 16, 4, 0), "local-name-length": (b"PK\x03\x04", 26, 2, 15),
    "local-extra-length": (b"PK\x03\x04", 28, 2, 3),
    "central-offset": (b"PK\x01\x02", 42, 4, 1),
}


@pytest.mark.parametrize("case", ZIP_DAMAGE)
def test_damaged_zip_header_is_one_checkpoint_error(tmp_path, case):
    signature, offset, size, value = ZIP_DAMAGE[case]
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), {"updates": 1})
    data = bytearray(path.read_bytes())
    at = _zip_field(bytes(data), signature, offset)
    data[at:at + size] = value.to_bytes(size, "little")
    path.write_bytes(bytes(data))
    try:
        loaded, _ = load_checkpoint(path, _tree())
    except CheckpointError as error:
        assert "\n" not in str(error) and str(path) in str(error)
    else:  # zipfile reads only the central directory's copy of some fields: then no harm
        assert signature == b"PK\x03\x04" and offset in (4, 8), case
        for a, b in zip(jax.tree.leaves(_tree()), jax.tree.leaves(loaded)):
            if jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key):
                a, b = jax.random.key_data(a), jax.random.key_data(b)
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _rewrite(path, member: str, data: bytes) -> None:
    """Replace one member, keeping the zip valid (its CRC recomputed): a hand edit."""
    with zipfile.ZipFile(path) as source:
        members = {name: source.read(name) for name in source.namelist()}
    members[member] = data
    with zipfile.ZipFile(path, "w") as target:
        for name, content in members.items():
            target.writestr(name, content)


def test_npy_header_that_numpy_cannot_parse_is_one_checkpoint_error(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), {"updates": 1})
    head = b"{'descr': '<f4', 'fortran_order': False, 'shape': (3, "  # cut off: TokenError
    _rewrite(path, "leaf_00000.npy", b"\x93NUMPY\x01\x00" + len(head).to_bytes(2, "little")
             + head)
    with pytest.raises(CheckpointError, match="array 0 is unreadable"):
        load_checkpoint(path, _tree())


def test_npy_header_claiming_a_huge_array_is_refused_before_reading(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), {"updates": 1})
    head = b"{'descr': '<f4', 'fortran_order': False, 'shape': (100000, 100000), }"
    _rewrite(path, "leaf_00000.npy", b"\x93NUMPY\x01\x00" + len(head).to_bytes(2, "little")
             + head + b"\x00" * 48)
    with pytest.raises(CheckpointError, match=r"expects"):
        load_checkpoint(path, _tree())


def _run_header():
    from normrl.train.config import TrainConfig

    config = TrainConfig(hidden=(8,), num_envs=8, num_steps=16, minibatch_size=64,
                         total_steps=512)
    return {"config": config.to_json(), "updates": 2, "env_steps": 2 * config.batch_size,
            "wall_seconds": 3.0, "norms": ["mustUse(Buyer, GetGoods, Goods)"],
            "observation_size": 40, "num_actions": 7, "view": config.view}


def _edit(header: dict, what: str) -> None:
    if what == "no-config":
        del header["config"]
    elif what == "no-leaves":
        del header["leaves"]
    elif what == "hidden-abc":
        header["config"]["hidden"] = "abc"
    elif what == "hidden-negative":
        header["config"]["hidden"] = [-5]
    elif what == "updates-many":
        header["updates"] = "many"
    elif what == "steps-disagree":
        header["env_steps"] += 1
    elif what == "unknown-field":
        header["config"]["hiden"] = [8]


HEADER_EDITS = {"no-config": "has no 'config'", "no-leaves": "'leaves' must be a count",
                "hidden-abc": "'hidden' must be a list of integers, got 'abc'",
                "hidden-negative": "every 'hidden' layer size must be at least 1",
                "updates-many": "'updates' must be a positive count of updates, got 'many'",
                "steps-disagree": "env steps, but 2 updates of 128 steps are 256",
                "unknown-field": "unknown field 'hiden' (did you mean 'hidden'?)"}


@pytest.mark.parametrize("what", HEADER_EDITS)
def test_hand_edited_header_is_one_checkpoint_error(tmp_path, what):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), _run_header())
    header = read_header(path)
    _edit(header, what)
    _rewrite(path, "header.npy", _npy(np.frombuffer(json.dumps(header).encode(), np.uint8)))
    for read in (lambda: read_header(path), lambda: load_checkpoint(path, _tree(), schema=True)):
        with pytest.raises(CheckpointError) as info:
            read()
        assert HEADER_EDITS[what] in info.value.message and "\n" not in str(info.value)


def _npy(array) -> bytes:
    stream = io.BytesIO()
    np.save(stream, array)
    return stream.getvalue()


def test_a_sound_run_header_passes_the_schema(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, _tree(), _run_header())
    assert read_header(path)["updates"] == 2
    load_checkpoint(path, _tree(), schema=True)
