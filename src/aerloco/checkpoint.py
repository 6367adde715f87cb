"""Atomic checkpoints of a pytree as `.npz` plus JSON metadata.

A checkpoint is written to a temporary file in the same folder, flushed to disk and renamed over its
final name, so a crash leaves either the old file or the new one, never half of one. Leaves are stored
under their pytree paths; loading fills a template tree and names any missing or reshaped leaf.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
from pathlib import Path
from typing import Any

import jax
import numpy as np

_CKPT = re.compile(r"^ckpt_(\d{6})\.npz$")


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt or does not fit the run; the message is one line."""


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(payload)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _flatten(tree: Any) -> dict[str, np.ndarray]:
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {jax.tree_util.keystr(p): np.asarray(jax.device_get(v)) for p, v in leaves}


def save(path: Path, tree: Any, meta: dict) -> None:
    """Writes `tree` (any pytree of arrays) and `meta` (JSON-able) to `path` atomically."""
    buf = io.BytesIO()
    arrays = _flatten(tree)
    np.savez(buf, __meta__=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load(path: Path, template: Any) -> tuple[Any, dict]:
    """(tree shaped like `template` with the stored values, meta)."""
    try:
        with np.load(path) as z:
            stored = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as err:
        raise CheckpointError(f"checkpoint {path} is unreadable or corrupt ({err})") from None
    meta = json.loads(stored.pop("__meta__").tobytes().decode()) if "__meta__" in stored else {}
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    values = []
    for p, ref in leaves:
        key = jax.tree_util.keystr(p)
        if key not in stored:
            raise CheckpointError(f"checkpoint {path} lacks {key}: it was written by another task or version")
        value = stored[key]
        if value.shape != np.shape(ref):
            raise CheckpointError(
                f"checkpoint {path}: {key} has shape {value.shape}, this run needs {np.shape(ref)} "
                "(another task, network size or env count?)"
            )
        values.append(value.astype(np.asarray(ref).dtype))
    return jax.tree_util.tree_unflatten(treedef, values), meta


def list_checkpoints(folder: Path) -> list[Path]:
    """Checkpoints in `folder`, oldest first."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if _CKPT.match(p.name))


def checkpoint_path(folder: Path, iteration: int) -> Path:
    return folder / f"ckpt_{iteration:06d}.npz"


def prune(folder: Path, keep_last: int) -> None:
    """Deletes all but the newest `keep_last` numbered checkpoints (`best.npz` is never touched)."""
    for old in list_checkpoints(folder)[:-keep_last]:
        old.unlink(missing_ok=True)
