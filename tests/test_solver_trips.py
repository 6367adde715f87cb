"""benchmarks/solver_trips.py: an env's Newton iterations read from replays under lower caps."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from aerloco.config import apply_overrides  # noqa: E402
from aerloco.tasks import make_task  # noqa: E402
from solver_trips import needs  # noqa: E402


def test_a_converged_step_matches_under_a_higher_cap_and_an_unconverged_one_does_not():
    # Zero actions from training's resets (joints offset, bodies moving up to 0.2 m/s): at 1,024 envs
    # 94 % of such steps converge in one Newton step and 6 % need two (NOTES #47). An env reads 1 only if
    # its step under cap 1 is bit-identical to the one under cap 2, and 2 only if a lower cap is told apart.
    cfg = apply_overrides(make_task("go2-aer", "seed"), ["env.num_envs=8", "env.physics.solver_iterations=2"])
    need = needs(cfg, None, "zero", 0.0, 2, 0)
    assert need.shape == (1, 8)
    assert set(need.ravel()) == {1, 2}


def test_the_line_search_need_is_read_the_same_way():
    # N(0, 1) actions (an untrained policy's) from training's resets: with the line search capped at 2,
    # some envs' steps are bit-identical at 1 and some are not (the replay tells them apart).
    cfg = apply_overrides(
        make_task("go2-aer", "seed"), ["env.num_envs=8", "env.physics.line_search_iterations=2"]
    )
    need = needs(cfg, None, "zero", 1.0, 2, 0, field="line_search_iterations")
    assert need.shape == (1, 8)
    assert set(need.ravel()) == {1, 2}
