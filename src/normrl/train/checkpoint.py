"""Checkpoints without pickle: one ``.npz`` of named arrays plus a JSON header, written
atomically (a temporary file renamed into place), so a killed run never leaves half a file.

Loading checks the header and every array's shape and dtype against what the current
configuration expects, and refuses anything else with one clear error.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import jax
import numpy as np

from normrl.errors import NormrlError

FORMAT = "normrl-checkpoint-1"


class CheckpointError(NormrlError):
    """A checkpoint is missing, corrupt, truncated or does not fit the configuration."""


def _is_key(leaf) -> bool:
    return hasattr(leaf, "dtype") and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def _to_numpy(leaf) -> np.ndarray:
    return np.asarray(jax.random.key_data(leaf) if _is_key(leaf) else leaf)


def _expected(like) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype a saved array must have for a template leaf (an array or a
    ``jax.ShapeDtypeStruct``)."""
    if _is_key(like):
        like = jax.eval_shape(jax.random.key_data, like)
    return tuple(like.shape), np.dtype(like.dtype)


def save_checkpoint(path: str | Path, tree: Any, header: dict[str, Any]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    leaves = jax.tree.leaves(tree)
    arrays = {f"leaf_{i:05d}": _to_numpy(leaf) for i, leaf in enumerate(leaves)}
    meta = dict(header, format=FORMAT, leaves=len(leaves))
    arrays["header"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def read_header(path: str | Path) -> dict[str, Any]:
    with _open(path) as data:
        return _header(path, data)


def load_checkpoint(path: str | Path, template: Any) -> tuple[Any, dict[str, Any]]:
    """The tree saved at ``path``, shaped like ``template``; and the header."""
    template_leaves, treedef = jax.tree.flatten(template)
    with _open(path) as data:
        header = _header(path, data)
        if header["leaves"] != len(template_leaves):
            raise CheckpointError(f"it holds {header['leaves']} arrays where this configuration "
                                  f"has {len(template_leaves)}; was it written by another "
                                  "configuration (network, environment, seeds)?", str(path))
        leaves = []
        for i, like in enumerate(template_leaves):
            try:
                array = data[f"leaf_{i:05d}"]
            except (KeyError, ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
                raise CheckpointError(f"array {i} is missing or unreadable ({exc}); the file is "
                                      "truncated or corrupt", str(path)) from None
            shape, dtype = _expected(like)
            if array.shape != shape or array.dtype != dtype:
                raise CheckpointError(f"array {i} is {array.dtype}{list(array.shape)}, this "
                                      f"configuration expects {dtype}{list(shape)}", str(path))
            leaves.append(jax.random.wrap_key_data(array) if _is_key(like) else array)
    return jax.tree.unflatten(treedef, leaves), header


def _open(path: str | Path):
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise CheckpointError("no such checkpoint", str(path)) from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise CheckpointError(f"not a normrl checkpoint, or truncated or corrupt ({exc})",
                              str(path)) from None


def _header(path, data) -> dict[str, Any]:
    try:
        header = json.loads(bytes(data["header"]).decode())
    except (KeyError, ValueError, OSError, zipfile.BadZipFile, EOFError, UnicodeDecodeError):
        raise CheckpointError("not a normrl checkpoint: its header is missing or corrupt",
                              str(path)) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CheckpointError(f"not a normrl checkpoint (expected format {FORMAT})", str(path))
    return header
