"""Shared fixtures: the Go2 model and small jitted envs (compiling an MJX step costs ~15 s on a CPU)."""

import os

import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")


@pytest.fixture(scope="session")
def go2_model():
    from aerloco.robots import GO2, build_model

    return build_model(GO2)
