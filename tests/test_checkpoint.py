"""Atomic checkpoints: a writer killed at any moment leaves the old file or the new one, never a mix."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from aerloco import checkpoint


def test_round_trip_and_mismatch_errors(tmp_path):
    tree = {"a": np.arange(3.0), "b": [np.ones((2, 2), np.float32)]}
    path = tmp_path / "ckpt_000001.npz"
    checkpoint.save(path, tree, {"task": "t", "iteration": 1})
    loaded, meta = checkpoint.load(path, tree)
    np.testing.assert_array_equal(loaded["b"][0], tree["b"][0])
    assert meta == {"task": "t", "iteration": 1}
    with pytest.raises(checkpoint.CheckpointError, match=r"has shape \(3,\), this run needs \(4,\)"):
        checkpoint.load(path, {"a": np.zeros(4), "b": [np.ones((2, 2))]})
    with pytest.raises(checkpoint.CheckpointError, match="lacks \\['c'\\]"):
        checkpoint.load(path, tree | {"c": np.zeros(1)})
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 torn")
    with pytest.raises(checkpoint.CheckpointError, match="unreadable or corrupt"):
        checkpoint.load(tmp_path / "bad.npz", tree)


def test_prune_keeps_the_newest(tmp_path):
    for it in (5, 10, 15, 20):
        checkpoint.save(checkpoint.checkpoint_path(tmp_path, it), {"x": np.zeros(1)}, {})
    checkpoint.prune(tmp_path, keep_last=2)
    assert [p.name for p in checkpoint.list_checkpoints(tmp_path)] == ["ckpt_000015.npz", "ckpt_000020.npz"]


def test_sigkill_during_writes_never_leaves_a_torn_file(tmp_path):
    # A child rewrites one 8 MB checkpoint in a loop, each version filled with its own counter; we kill
    # it at an arbitrary moment and the file must hold one complete version.
    code = textwrap.dedent(
        f"""
        import numpy as np, pathlib
        from aerloco import checkpoint
        path = pathlib.Path({str(tmp_path)!r}) / "ckpt_000001.npz"
        i = 0
        while True:
            checkpoint.save(path, {{"x": np.full(2_000_000, i, np.float32)}}, {{"version": i}})
            i += 1
        """
    )
    child = subprocess.Popen([sys.executable, "-c", code])
    path = tmp_path / "ckpt_000001.npz"
    deadline = time.time() + 60
    while not path.exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.7)
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    tree, meta = checkpoint.load(path, {"x": np.zeros(2_000_000, np.float32)})
    assert meta["version"] >= 1
    assert (tree["x"] == meta["version"]).all()
    assert [p.name for p in checkpoint.list_checkpoints(tmp_path)] == ["ckpt_000001.npz"]
