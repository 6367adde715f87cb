"""Plot functions write PNGs headlessly and draw what they are given."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from aerloco.analysis.gait import GaitStats
from aerloco.analysis.plots import (
    TRAINING_KEYS,
    _diagram_window_frames,
    _gait_diagram_figure,
    _stance_bars,
    _training_figure,
    plot_cot_vs_speed,
    plot_gait_diagram,
    plot_gait_map,
    plot_training_curves,
)
from aerloco.analysis.report import SpeedResult

DT_S = 0.02
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def trot(n_frames: int = 400) -> np.ndarray:
    # 20-frame strides (2.5 Hz), stance 12 frames, diagonal pairs half a stride apart.
    k = np.arange(n_frames)[:, None]
    return (k - np.array([0, 10, 10, 0])[None, :]) % 20 < 12


def result(command_vx: float, cot: float, label: str, duty: float) -> SpeedResult:
    gait = GaitStats(
        label=label,
        duty_factors=(duty,) * 4,
        mean_duty=duty,
        stride_hz=2.0,
        phase_offsets=(0.0, 0.5, 0.5, 0.0),
        phase_coherence=(1.0,) * 4,
        foot_stride_hz=(2.0,) * 4,
        n_ref_strides=10,
        phase_tol=0.1,
    )
    return SpeedResult(command_vx, command_vx, 0.0, 1.0, 100.0, cot, gait)


RESULTS = {
    "aer": [
        result(0.0, math.nan, "stand", 1.0),
        result(0.5, 0.6, "walk", 0.7),
        result(1.5, 0.5, "trot", 0.45),
    ],
    "baseline": [result(1.5, 0.9, "gallop", 0.3), result(0.5, 1.1, "irregular", 0.55)],
}


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert path.stat().st_size > 1000


def test_plot_cot_vs_speed(tmp_path: Path) -> None:
    assert_png(plot_cot_vs_speed(RESULTS, tmp_path / "a" / "cot.png"))


def test_plot_gait_map(tmp_path: Path) -> None:
    assert_png(plot_gait_map(RESULTS, tmp_path / "map.png"))


def test_plot_gait_diagram(tmp_path: Path) -> None:
    assert_png(plot_gait_diagram(trot(), DT_S, tmp_path / "diag.png", "trot 1.0 m/s"))
    # [E, T, 4] input draws env 0.
    assert_png(plot_gait_diagram(np.stack([trot(), trot()]), DT_S, tmp_path / "diag2.png", "two envs"))


def test_gait_diagram_window() -> None:
    # Default: 4 strides at 2.5 Hz = 1.6 s = 80 frames; standing (no strides) -> 2 s = 100 frames;
    # never more than the data.
    assert _diagram_window_frames(trot(), DT_S, None) == 80
    assert _diagram_window_frames(np.ones((400, 4), dtype=bool), DT_S, None) == 100
    assert _diagram_window_frames(trot(50), DT_S, 3.0) == 50


def test_gait_diagram_draws_the_last_strides() -> None:
    # 400 frames (8 s) at 2.5 Hz: the default 4-stride window is frames 320..399 = 6.4..8.0 s. FL stance
    # runs there: 320-331, 340-351, 360-371, 380-391 -> bars at 6.4, 6.8, 7.2, 7.6 s, 12 frames = 0.24 s.
    fig = _gait_diagram_figure(trot(), DT_S, "trot", None)
    assert fig.axes[0].get_xlim() == pytest.approx((6.4, 8.0))
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["RR", "RL", "FR", "FL"]
    bars = _stance_bars(trot()[320:, 0], 320, DT_S)
    assert np.allclose(bars, [(6.4, 0.24), (6.8, 0.24), (7.2, 0.24), (7.6, 0.24)])


def test_training_figure_panels_follow_present_keys() -> None:
    rows = [
        {"env_steps": 0, "mean_reward": 0.0, "mean_power_w": 300.0},
        {"env_steps": 100, "mean_reward": 1.0, "mean_power_w": float("nan"), "iteration": 1},
        {"env_steps": 200, "mean_reward": 2.0, "command_vx_max": 1.2},
    ]
    fig = _training_figure(rows, title="run")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["mean_reward", "mean_power_w", "command_vx_max"]
    # The nan row is skipped for mean_power_w only.
    power_ax = fig.axes[1]
    assert power_ax.lines[0].get_xdata().tolist() == [0]
    assert fig.axes[0].lines[0].get_ydata().tolist() == [0.0, 1.0, 2.0]


def test_training_figure_all_keys() -> None:
    rows = [{"env_steps": i, **{k: float(i) for k in TRAINING_KEYS}} for i in range(3)]
    assert len(_training_figure(rows, title=None).axes) == len(TRAINING_KEYS)


def test_plot_training_curves(tmp_path: Path) -> None:
    rows = [{"env_steps": 1000 * i, "action_std": 1.0 - 0.1 * i} for i in range(5)]
    assert_png(plot_training_curves(rows, tmp_path / "train.png"))
    with pytest.raises(ValueError, match="no rows"):
        plot_training_curves([{"env_steps": 1, "loss": 2.0}], tmp_path / "none.png")
