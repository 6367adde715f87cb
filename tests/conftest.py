"""Shared fixtures: the Go2 model and small jitted envs (compiling an MJX step costs ~15 s on a CPU)."""

import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "osmesa")  # offscreen rendering on a CPU-only machine (libosmesa6)
# A persistent compilation cache shared by the test process and the CLI subprocesses it starts:
# a tiny training run compiles in ~50 s on 2 cores, and in ~10 s once cached.
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR", str(Path(tempfile.gettempdir()) / "aerloco-test-jax-cache")
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

TINY_TRAIN = [
    "--num-envs", "8",
    "--set", "ppo.num_steps_per_env=4",
    "--set", "ppo.num_mini_batches=2",
    "--set", "ppo.actor_hidden=[32]",
    "--set", "ppo.critic_hidden=[32]",
    "--set", "run.log_interval=1000",
    "--no-progress",
]  # fmt: skip


# The shipped-policy test's rollout: one speed, 2 envs x 4 s. Tests that roll a policy of a task's
# default config this way share its compiled program (served by the persistent cache).
SHIPPED_ROLLOUT = {"speeds": [1.0], "envs_per_speed": 2, "duration_s": 4.0}


# Under pytest-xdist (`-n 2 --dist loadgroup`, the README's test command) one worker runs each group:
# a file, or files whose tests share compiled programs, which then compile once, not once per worker.
SHARED_PROGRAMS = {
    "test_train_cli": "tiny-training",  # TINY_TRAIN's iteration
    "test_benchmark_smoke": "tiny-training",
    "test_tasks": "shipped-rollout",  # SHIPPED_ROLLOUT per robot
    "test_shipped_policy": "shipped-rollout",
}


def cli_option(command: str, flag: str):
    """The argparse action of `aerloco COMMAND FLAG`: what a help text or a choices list must say."""
    from aerloco.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices[command]
    (action,) = [a for a in sub._actions if flag in a.option_strings]
    return action


def pytest_collection_modifyitems(items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(SHARED_PROGRAMS.get(item.path.stem, item.path.stem)))


@pytest.fixture(scope="session")
def go2_model():
    from aerloco.robots import GO2, build_model

    return build_model(GO2)
