"""benchmarks/solver_trips.py: Newton or line-search iterations per env, read from replays at lower caps."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from aerloco.config import apply_overrides  # noqa: E402
from aerloco.tasks import make_task  # noqa: E402
from solver_trips import needs, replayed_need  # noqa: E402


def _capped():
    """8 Go2 envs at 2 Newton iterations of 2 line-search steps: each test below lowers one of the two
    caps to 1, and both replay against this top cap's step, compiled once for both."""
    caps = ["env.num_envs=8", "env.physics.solver_iterations=2", "env.physics.line_search_iterations=2"]
    return apply_overrides(make_task("go2-aer", "seed"), caps)


def test_a_converged_step_matches_under_a_higher_cap_and_an_unconverged_one_does_not():
    # Zero actions from training's resets (joints offset, bodies moving up to 0.2 m/s): at 1,024 envs
    # 94 % of such steps converge in one Newton step and 6 % need two (NOTES #47). An env reads 1 only if
    # its step under cap 1 is bit-identical to the one under cap 2, and 2 only if a lower cap is told apart.
    need = needs(_capped(), None, "zero", 0.0, 2, 0)
    assert need.shape == (1, 8)
    assert set(need.ravel()) == {1, 2}


def test_the_line_search_need_is_read_the_same_way():
    # N(0, 1) actions (an untrained policy's) from training's resets: with the line search capped at 2,
    # some envs' steps are bit-identical at 1 and some are not (the replay tells them apart).
    need = needs(_capped(), None, "zero", 1.0, 2, 0, field="line_search_iterations")
    assert need.shape == (1, 8)
    assert set(need.ravel()) == {1, 2}


def test_an_odd_call_of_the_top_cap_does_not_read_as_needing_it():
    def result(qvel):
        return SimpleNamespace(data=SimpleNamespace(qpos=np.zeros((3, 1)), qvel=np.array(qvel)[:, None]))

    # Three caps; env 0 converges at 1, env 1 at 2, env 2 needs all 3 (cap 1 and 2 stop short of it).
    calls = {"top": 0}

    def top(state, action):
        calls["top"] += 1
        return result([0.0, 0.0, 0.0])

    step = [lambda s, a: result([0.0, 1.0, 1.0]), lambda s, a: result([0.0, 0.0, 2.0]), top]
    assert replayed_need(step, None, None, result([0.0, 0.0, 0.0])).tolist() == [1, 2, 3]
    # The same batch whose reference call came back off in its last bits for envs 0 and 1: the second
    # call of the top cap gives back their needs; env 2's cap is real and stays.
    odd = result([1e-12, 1e-12, 0.0])
    assert replayed_need(step, None, None, odd).tolist() == [1, 2, 3] and calls["top"] == 2
