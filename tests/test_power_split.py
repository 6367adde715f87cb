"""benchmarks/power_split.py: joint power by joint kind and by its foot's phase."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from aerloco.analysis.rollout import SpeedRollout  # noqa: E402
from power_split import split  # noqa: E402


def test_split_reads_each_joint_against_its_own_foot():
    # 2 envs x 20 frames at 0.1 s, the first 0.5 s (5 frames) left out; env 1 fell and is left out too.
    # Feet FL, RR stand in frames 0-11 of every 20, FR, RL in frames 8-19 (each foot up 8 of 20 frames).
    frames = np.arange(20)
    fl = frames < 12
    fr = frames >= 8
    contacts = np.stack([np.stack([fl, fr, fr, fl], -1)] * 2)  # [2, 20, 4]
    # Go1's joint order (FR first): hip 1 W, thigh 2 W, calf 3 W at every frame, ten times that in FR.
    joint_leg = np.repeat([1, 0, 3, 2], 3)
    power = np.tile([1.0, 2.0, 3.0], 4) * np.where(joint_leg == 1, 10.0, 1.0)
    run = SpeedRollout(
        command_vx=0.5,
        contacts=contacts,
        base_vx=np.zeros((2, 20)),
        mech_power_w=np.zeros((2, 20)),
        fell=np.array([False, True]),
        dt_s=0.1,
        joint_vel=np.ones((2, 20, 12)),
        joint_torque=np.broadcast_to(-power, (2, 20, 12)),
        joint_leg=joint_leg,
    )
    parts = split(run, warmup_s=0.5)
    # Kept frames 5-19: FL, RR stand in 5-11 (7 of 15), FR, RL in 8-19 (12 of 15). A joint kind of power P
    # spends P (7 + 10 * 12 + 12 + 7) / 15 = 146 P / 15 in stance and P (8 + 10 * 3 + 3 + 8) / 15 = 49 P / 15
    # in swing. Reading the first three joints as FL's would give 101 P / 15 in stance.
    assert parts["hip stance"] == pytest.approx(146 / 15) and parts["hip swing"] == pytest.approx(49 / 15)
    assert parts["calf stance"] == pytest.approx(3 * 146 / 15) and parts["thigh swing"] == pytest.approx(
        98 / 15
    )
    assert parts["feet down"] == pytest.approx(38 / 15)
