"""Figures of the gait / energy study (PNG files, no display needed).

Figures are built on ``matplotlib.figure.Figure`` with an explicit Agg canvas instead of ``pyplot``:
no global backend switch, no figure registry to leak memory in long evaluation loops.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import ArrayLike

from aerloco.analysis._arrays import as_env_major
from aerloco.analysis.gait import FEET, GAIT_LABELS, clean_contacts, stride_frequency_hz

if TYPE_CHECKING:
    from aerloco.analysis.report import SpeedResult

ResultsByPolicy = Mapping[str, Sequence["SpeedResult"]]

DPI = 120
GAIT_COLOURS = {
    "stand": "#7f7f7f",
    "walk": "#2ca02c",
    "trot": "#1f77b4",
    "pace": "#9467bd",
    "bound": "#ff7f0e",
    "pronk": "#8c564b",
    "gallop": "#d62728",
    "irregular": "#e377c2",
}
POLICY_COLOURS = ("#000000", "#17becf", "#bcbd22", "#8c564b", "#1f77b4", "#d62728", "#2ca02c", "#9467bd")
POLICY_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
DIAGRAM_STRIDES = 4
DIAGRAM_DEFAULT_S = 2.0
TRAINING_KEYS = (
    "mean_reward",
    "track_lin_vel_error",
    "mean_power_w",
    "episode_length_s",
    "command_vx_max",
    "action_std",
)


def _new_figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    return out


def _sorted(results: Sequence[SpeedResult]) -> list[SpeedResult]:
    return sorted(results, key=lambda r: r.command_vx)


def _policy_style(index: int) -> tuple[str, str]:
    return POLICY_COLOURS[index % len(POLICY_COLOURS)], POLICY_MARKERS[index % len(POLICY_MARKERS)]


def _gait_colour(label: str) -> str:
    return GAIT_COLOURS.get(label, GAIT_COLOURS["irregular"])


def _gait_handles(labels: set[str]) -> list[Line2D]:
    return [
        Line2D([], [], ls="", marker="o", color=GAIT_COLOURS[g], label=g) for g in GAIT_LABELS if g in labels
    ]


def plot_cot_vs_speed(results_by_policy: ResultsByPolicy, path: str | os.PathLike[str]) -> Path:
    """Cost of transport against commanded speed: one line per policy, markers coloured by gait label.

    Args:
        results_by_policy: policy name -> its :class:`~aerloco.analysis.report.SpeedResult` per speed.
        path: PNG to write.

    Returns:
        the written path. Speeds with ``nan`` CoT (not travelling) leave a gap in the line.
    """
    fig = _new_figure(8.0, 4.5)
    ax = fig.add_subplot()
    seen: set[str] = set()
    policy_handles = []
    for i, (name, results) in enumerate(results_by_policy.items()):
        colour, marker = _policy_style(i)
        rows = _sorted(results)
        x = [r.command_vx for r in rows]
        y = [r.cot for r in rows]
        gaits = [r.gait.label for r in rows]
        seen.update(gaits)
        ax.plot(x, y, color=colour, lw=1.5, zorder=1)
        ax.scatter(x, y, c=[_gait_colour(g) for g in gaits], marker=marker, s=60, edgecolors=colour, zorder=2)
        policy_handles.append(Line2D([], [], color=colour, marker=marker, mfc="white", label=name))
    ax.set_xlabel("commanded $v_x$ [m/s]")
    ax.set_ylabel("cost of transport [-]")
    ax.grid(alpha=0.3)
    # Legends outside the axes: inside they would hide the low-speed points, which matter most.
    fig.legend(handles=policy_handles, title="policy", loc="outside right upper", fontsize="small")
    fig.legend(handles=_gait_handles(seen), title="gait", loc="outside right lower", fontsize="small")
    return _save(fig, path)


def _diagram_window_frames(contacts: np.ndarray, dt: float, window_s: float | None) -> int:
    """Frames to draw: ``window_s``, else ``DIAGRAM_STRIDES`` strides, else ``DIAGRAM_DEFAULT_S``."""
    if window_s is None:
        stride_hz = stride_frequency_hz(clean_contacts(contacts, dt), dt)
        window_s = DIAGRAM_STRIDES / stride_hz if stride_hz > 0 else DIAGRAM_DEFAULT_S
    return int(min(contacts.shape[0], max(2, math.ceil(window_s / dt))))


def _stance_bars(contact: np.ndarray, first_frame: int, dt: float) -> list[tuple[float, float]]:
    """(start s, duration s) of each stance run of a bool ``[N]`` window starting at ``first_frame``."""
    padded = np.concatenate(([False], contact, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [((first_frame + a) * dt, (b - a) * dt) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _gait_diagram_figure(contacts: ArrayLike, dt: float, title: str, window_s: float | None) -> Figure:
    env0 = as_env_major(contacts, 1, "contacts", dtype=bool)[0]
    n_total = env0.shape[0]
    start = n_total - _diagram_window_frames(env0, dt, window_s)
    fig = _new_figure(8.0, 2.6)
    ax = fig.add_subplot()
    for row in range(len(FEET)):
        y = len(FEET) - 1 - row
        ax.broken_barh(_stance_bars(env0[start:, row], start, dt), (y - 0.35, 0.7), facecolors="black")
    ax.set_yticks(range(len(FEET)), labels=FEET[::-1])
    ax.set_ylim(-0.6, len(FEET) - 0.4)
    ax.set_xlim(start * dt, n_total * dt)
    ax.set_xlabel("time [s]")
    ax.set_title(title)
    return fig


def plot_gait_diagram(
    contacts: ArrayLike,
    dt: float,
    path: str | os.PathLike[str],
    title: str,
    window_s: float | None = None,
) -> Path:
    """Hildebrand footfall diagram: one row per foot (FL top, RR bottom), black bars in stance.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (only env 0 is drawn), raw as measured.
        dt: control period in s.
        path: PNG to write.
        title: figure title.
        window_s: seconds to draw; default a few (``DIAGRAM_STRIDES``) strides. The window is the *end*
            of the rollout, where the gait has settled after the start-up transient.

    Returns:
        the written path.
    """
    return _save(_gait_diagram_figure(contacts, dt, title, window_s), path)


def _gait_row(label: str) -> int:
    return GAIT_LABELS.index(label if label in GAIT_LABELS else "irregular")


def plot_gait_map(results_by_policy: ResultsByPolicy, path: str | os.PathLike[str]) -> Path:
    """Gait label (top) and mean duty factor (bottom) against commanded speed, one series per policy.

    Args:
        results_by_policy: policy name -> its speed results.
        path: PNG to write.

    Returns:
        the written path.
    """
    fig = _new_figure(7.0, 6.0)
    ax_gait, ax_duty = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    n = max(1, len(results_by_policy))
    for i, (name, results) in enumerate(results_by_policy.items()):
        colour, marker = _policy_style(i)
        rows = _sorted(results)
        x = [r.command_vx for r in rows]
        # Nudge policies apart vertically so that identical labels at one speed stay visible.
        nudge = 0.12 * (i - (n - 1) / 2)
        y = [_gait_row(r.gait.label) + nudge for r in rows]
        ax_gait.plot(x, y, color=colour, marker=marker, lw=0.8, label=name)
        ax_duty.plot(x, [r.gait.mean_duty for r in rows], color=colour, marker=marker, label=name)
    ax_gait.set_yticks(range(len(GAIT_LABELS)), labels=GAIT_LABELS)
    ax_gait.set_ylabel("gait")
    ax_gait.grid(alpha=0.3)
    ax_gait.legend(fontsize="small")
    # Duty 0.5 separates walking (always a foot down) from running gaits with flight phases.
    ax_duty.axhline(0.5, color="grey", ls="--", lw=0.8)
    ax_duty.set_ylim(0.0, 1.0)
    ax_duty.set_ylabel("mean duty factor [-]")
    ax_duty.set_xlabel("commanded $v_x$ [m/s]")
    ax_duty.grid(alpha=0.3)
    return _save(fig, path)


def _finite(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _training_series(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[list[float], list[float]]:
    pairs = [(r["env_steps"], r[key]) for r in rows if _finite(r.get("env_steps")) and _finite(r.get(key))]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def _training_figure(rows: Sequence[Mapping[str, Any]], title: str | None) -> Figure:
    """Figure with one panel per metric of ``TRAINING_KEYS`` that has at least one finite value."""
    series = {k: _training_series(rows, k) for k in TRAINING_KEYS}
    present = [k for k in TRAINING_KEYS if series[k][0]]
    if not present:
        raise ValueError(f"no rows with env_steps and any of {TRAINING_KEYS}")
    n_cols = min(3, len(present))
    n_rows = math.ceil(len(present) / n_cols)
    fig = _new_figure(4.0 * n_cols, 2.8 * n_rows)
    axes = np.atleast_1d(fig.subplots(n_rows, n_cols, squeeze=False)).ravel()
    for ax, key in zip(axes, present, strict=False):
        ax.plot(*series[key], lw=1.2)
        ax.set_title(key, fontsize="medium")
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    for ax in axes[len(present) :]:
        fig.delaxes(ax)
    if title:
        fig.suptitle(title)
    return fig


def plot_training_curves(
    metrics_rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], title: str | None = None
) -> Path:
    """Training curves from metrics.jsonl rows: x = ``env_steps``, one panel per metric present.

    Args:
        metrics_rows: dicts as read from metrics.jsonl; rows lacking a key (or holding a non-finite value)
            are skipped for that panel only.
        path: PNG to write.
        title: optional figure title.

    Returns:
        the written path. Raises ``ValueError`` when no panel has data.
    """
    return _save(_training_figure(metrics_rows, title), path)
