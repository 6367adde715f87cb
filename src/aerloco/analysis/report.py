"""Per-speed results, their JSON files, and a self-contained HTML report.

``results.json`` layout (one file per policy)::

    {"policy": "<name>", "meta": {...}, "speeds": [SpeedResult.to_dict(), ...]}

Non-finite floats (CoT of a standing robot, phases of a foot that never steps) are written as JSON
``null`` so that the file is strict JSON, and read back as ``nan``.
"""

from __future__ import annotations

import base64
import html
import json
import logging
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from aerloco.analysis._arrays import as_env_major, surviving_envs
from aerloco.analysis.cot import G_MPS2, summarise_speed_run
from aerloco.analysis.gait import GaitStats, gait_stats
from aerloco.analysis.plots import plot_cot_vs_speed, plot_gait_map, plot_training_curves

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SpeedResult:
    """Evaluation of one policy at one commanded speed.

    Attributes:
        command_vx: commanded forward speed, m/s.
        measured_vx: mean measured forward speed, m/s.
        tracking_error: mean ``|v_x - command_vx|``, m/s.
        survival: fraction of envs that did not fall, in [0, 1].
        mean_power_w: mean mechanical power, W.
        cot: cost of transport (dimensionless; ``nan`` when not travelling).
        gait: gait statistics of the same rollouts.
        energy_reward_mean: mean AER energy term R_en in (0, 1] with the task's scales (``nan`` when
            not recorded), to check that the scales suit the robot's power.
        reward_per_s: mean step reward over the step period, per second (``nan`` when not recorded);
            with ``eval --reward-of`` the reward of another task.
        reward_terms_per_s: mean ``w_i r_i`` of each weighted term of that reward (its per-step
            contribution over the step period): which terms make one gait score above another. In the
            AER composition the negative ones enter the exponent as ``dt / sigma_aux`` times this.
        joint_speed_p99_radps: 99th percentile of ``|qdot_j|`` per joint (policy order), sampled at the
            control rate; empty when not recorded. With ``joint_torque_p99_nm``, what the motors must
            deliver: compare with the robot's torque and speed limits before deploying.
        joint_torque_p99_nm: 99th percentile of ``|tau_j|`` per joint, applied torque, N m.
        torque_sq_sum_nm2: mean ``sum_j tau_j^2``, (N m)^2 (``nan`` when not recorded): times a motor's
            copper-loss constant ``k`` (W per (N m)^2), the heating that ``mean_power_w`` leaves out.
        swing_power_share: the share of ``sum_j |tau_j qdot_j|`` (sampled at the control rate) spent by
            the joints of legs whose foot is off the ground, in [0, 1] (``nan`` when not recorded):
            whether a gait pays for moving its legs through the air or for carrying the body.
        joint_stop_fraction: per joint, the share of steps it spends on a stop: at or past an end of
            its range, where the range constraint pushes back (empty when not recorded or the model's
            ranges are off). A stop brakes a leg with a constraint force that ``mean_power_w`` does not
            count, so a CoT earned on the stops is cheaper than the motors alone could make it.
    """

    command_vx: float
    measured_vx: float
    tracking_error: float
    survival: float
    mean_power_w: float
    cot: float
    gait: GaitStats
    energy_reward_mean: float = math.nan
    reward_per_s: float = math.nan
    reward_terms_per_s: Mapping[str, float] = field(default_factory=dict)
    joint_speed_p99_radps: tuple[float, ...] = ()
    joint_torque_p99_nm: tuple[float, ...] = ()
    torque_sq_sum_nm2: float = math.nan
    swing_power_share: float = math.nan
    joint_stop_fraction: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict, ``gait`` nested as :meth:`GaitStats.to_dict`."""
        return {
            "command_vx": self.command_vx,
            "measured_vx": self.measured_vx,
            "tracking_error": self.tracking_error,
            "survival": self.survival,
            "mean_power_w": self.mean_power_w,
            "cot": self.cot,
            "energy_reward_mean": self.energy_reward_mean,
            "reward_per_s": self.reward_per_s,
            "reward_terms_per_s": dict(self.reward_terms_per_s),
            "joint_speed_p99_radps": list(self.joint_speed_p99_radps),
            "joint_torque_p99_nm": list(self.joint_torque_p99_nm),
            "torque_sq_sum_nm2": self.torque_sq_sum_nm2,
            "swing_power_share": self.swing_power_share,
            "joint_stop_fraction": list(self.joint_stop_fraction),
            "gait": self.gait.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SpeedResult:
        """Inverse of :meth:`to_dict`; ``None`` reads back as ``nan``."""
        scalars = ("command_vx", "measured_vx", "tracking_error", "survival", "mean_power_w", "cot")
        values = {k: math.nan if data[k] is None else float(data[k]) for k in scalars}
        # absent from older results
        optional = ("energy_reward_mean", "reward_per_s", "torque_sq_sum_nm2", "swing_power_share")
        for key in optional:
            values[key] = math.nan if data.get(key) is None else float(data[key])
        stored = data.get("reward_terms_per_s", {})
        terms = {k: math.nan if v is None else float(v) for k, v in stored.items()}
        joints = {  # absent from results written before them
            k: tuple(math.nan if v is None else float(v) for v in data.get(k, ()))
            for k in ("joint_speed_p99_radps", "joint_torque_p99_nm", "joint_stop_fraction")
        }
        return cls(**values, **joints, reward_terms_per_s=terms, gait=GaitStats.from_dict(dict(data["gait"])))


@dataclass(frozen=True)
class PolicyResults:
    """Content of one results.json: policy name, free-form metadata, results per speed."""

    policy: str
    meta: dict[str, Any] = field(default_factory=dict)
    speeds: tuple[SpeedResult, ...] = ()


def speed_result_from_rollout(
    contacts: ArrayLike,
    base_lin_vel_x: ArrayLike,
    mech_power_w: ArrayLike,
    mass_kg: float,
    command_vx: float,
    fell: ArrayLike,
    dt: float,
    warmup_s: float = 0.0,
    g: float = G_MPS2,
    energy_reward: ArrayLike | None = None,
    reward: ArrayLike | None = None,
    reward_terms: Mapping[str, ArrayLike] | None = None,
    joint_vel: ArrayLike | None = None,
    joint_torque: ArrayLike | None = None,
    joint_leg: ArrayLike | None = None,
    joint_pos: ArrayLike | None = None,
    joint_stops_rad: ArrayLike | None = None,
) -> SpeedResult:
    """Evaluate the rollout(s) of one commanded speed.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (FL, FR, RL, RR).
        base_lin_vel_x: measured forward speed in m/s, ``[T]`` or ``[E, T]``.
        mech_power_w: ``sum_j |tau_j qdot_j|`` in W, ``[T]`` or ``[E, T]``.
        mass_kg: total robot mass in kg.
        command_vx: commanded forward speed in m/s.
        fell: bool scalar or ``[E]``. Fallen envs are excluded from every metric but survival, unless all
            envs fell (see :mod:`aerloco.analysis.cot`).
        dt: control period in s.
        warmup_s: leading seconds dropped from every signal: the acceleration from standstill is not
            the steady gait under study.
        g: gravitational acceleration in m/s^2.
        energy_reward: R_en per step, ``[T]`` or ``[E, T]``; averaged like the power.
        reward: step reward (dt-scaled), ``[T]`` or ``[E, T]``; averaged like the power, divided by ``dt``.
        reward_terms: term name -> its dt-scaled contribution, shaped like ``reward``; averaged alike.
        joint_vel, joint_torque: rad/s and N m, ``[T, J]`` or ``[E, T, J]``; their per-joint 99th
            percentiles of the absolute value over the kept envs and steps; the torques' mean
            ``sum_j tau_j^2`` too.
        joint_leg: ``[J]`` index into the feet of ``contacts`` of the leg each joint moves; with both
            joint signals it gives ``swing_power_share``.
        joint_pos: rad, ``[T, J]`` or ``[E, T, J]``; with ``joint_stops_rad`` (``[J, 2]``, where each
            joint's range constraint starts to act, low and high) it gives ``joint_stop_fraction``.

    Returns:
        :class:`SpeedResult`.
    """
    contacts_e = as_env_major(contacts, 1, "contacts", dtype=bool)
    vel_e = as_env_major(base_lin_vel_x, 0, "base_lin_vel_x", dtype=float)
    power_e = as_env_major(mech_power_w, 0, "mech_power_w", dtype=float)
    if contacts_e.shape[:2] != vel_e.shape:
        raise ValueError(f"contacts {contacts_e.shape} and base_lin_vel_x {vel_e.shape} disagree on [E, T]")
    skip = round(warmup_s / dt)
    if skip >= vel_e.shape[1]:
        raise ValueError(f"warmup_s={warmup_s} drops all {vel_e.shape[1]} steps")
    summary = summarise_speed_run(vel_e[:, skip:], power_e[:, skip:], mass_kg, command_vx, fell, g=g)
    keep = surviving_envs(fell, contacts_e.shape[0])

    def kept_mean(signal: ArrayLike | None, name: str) -> float:
        if signal is None:
            return math.nan
        return float(np.mean(as_env_major(signal, 0, name, dtype=float)[keep, skip:]))

    def kept_p99(signal: ArrayLike | None, name: str) -> tuple[float, ...]:
        if signal is None:
            return ()
        kept = np.abs(as_env_major(signal, 1, name, dtype=float)[keep, skip:])
        return tuple(float(v) for v in np.percentile(kept.reshape(-1, kept.shape[-1]), 99, axis=0))

    torque_sq = None if joint_torque is None else np.square(np.asarray(joint_torque, float)).sum(-1)
    return SpeedResult(
        command_vx=summary.command_vx,
        measured_vx=summary.measured_vx,
        tracking_error=summary.tracking_error,
        survival=summary.survival,
        mean_power_w=summary.mean_power_w,
        cot=summary.cot,
        gait=gait_stats(contacts_e[keep, skip:], dt),
        energy_reward_mean=kept_mean(energy_reward, "energy_reward"),
        reward_per_s=kept_mean(reward, "reward") / dt,
        reward_terms_per_s={n: kept_mean(v, n) / dt for n, v in (reward_terms or {}).items()},
        joint_speed_p99_radps=kept_p99(joint_vel, "joint_vel"),
        joint_torque_p99_nm=kept_p99(joint_torque, "joint_torque"),
        torque_sq_sum_nm2=kept_mean(torque_sq, "joint_torque"),
        swing_power_share=_swing_power_share(contacts_e, joint_vel, joint_torque, joint_leg, keep, skip),
        joint_stop_fraction=_stop_fraction(joint_pos, joint_stops_rad, keep, skip),
    )


def _stop_fraction(joint_pos, joint_stops_rad, keep, skip: int) -> tuple[float, ...]:
    """Per joint, the share of kept steps at or past either stop (see `SpeedResult`); () if not recorded."""
    if joint_pos is None or joint_stops_rad is None:
        return ()
    q = as_env_major(joint_pos, 1, "joint_pos", dtype=float)[keep, skip:]
    stops = np.asarray(joint_stops_rad, float)
    on = (q <= stops[:, 0]) | (q >= stops[:, 1])
    return tuple(float(v) for v in on.reshape(-1, on.shape[-1]).mean(axis=0))


def _swing_power_share(contacts_e, joint_vel, joint_torque, joint_leg, keep, skip: int) -> float:
    """Share of the sampled joint power in legs off the ground (see `SpeedResult`); nan if not recorded."""
    if joint_vel is None or joint_torque is None or joint_leg is None:
        return math.nan
    vel = as_env_major(joint_vel, 1, "joint_vel", dtype=float)[keep, skip:]
    torque = as_env_major(joint_torque, 1, "joint_torque", dtype=float)[keep, skip:]
    power = np.abs(vel * torque)  # [E, T, J]
    swing = ~contacts_e[keep, skip:][..., np.asarray(joint_leg)]  # [E, T, J]
    total = power.sum()
    return float((power * swing).sum() / total) if total > 0 else math.nan


# ----------------------------------------------------------------------------------------------- JSON
def _json_safe(obj: Any) -> Any:
    """Recursively convert to strict-JSON types: numpy -> Python, non-finite floats -> None."""
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def save_results(
    path: str | os.PathLike[str],
    policy_name: str,
    results: Sequence[SpeedResult],
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write one policy's results as ``{"policy", "meta", "speeds"}`` JSON (strict, no NaN).

    Args:
        path: file to write (parent folders are created).
        policy_name: policy name.
        results: one :class:`SpeedResult` per commanded speed.
        meta: JSON-serialisable metadata (checkpoint, seed, eval settings...).

    Returns:
        the written path.
    """
    doc = {"policy": policy_name, "meta": dict(meta or {}), "speeds": [r.to_dict() for r in results]}
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    # Write-then-rename so that a crash mid-write never leaves a truncated results file behind.
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(_json_safe(doc), indent=2, allow_nan=False) + "\n")
    tmp.replace(out)
    return out


def load_results(path: str | os.PathLike[str]) -> PolicyResults:
    """Read a file written by :func:`save_results`.

    Returns:
        :class:`PolicyResults`. Raises ``ValueError`` when the layout is not the expected one.
    """
    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not a results file, not JSON ({err})") from None
    missing = {"policy", "speeds"} - set(doc) if isinstance(doc, dict) else {"policy", "speeds"}
    if missing:
        raise ValueError(f"{path}: not a results file, missing keys {sorted(missing)}")
    return PolicyResults(
        policy=str(doc["policy"]),
        meta=dict(doc.get("meta") or {}),
        speeds=tuple(SpeedResult.from_dict(s) for s in doc["speeds"]),
    )


# ----------------------------------------------------------------------------------------------- HTML
TABLE_COLUMNS = (
    "cmd v<sub>x</sub> [m/s]",
    "measured v<sub>x</sub> [m/s]",
    "tracking error [m/s]",
    "survival",
    "mean power [W]",
    "CoT [-]",
    "gait",
    "mean duty factor",
    "stride [Hz]",
    "flight [% of time]",
    "touch-down phase FR, RL, RR [stride, FL = 0]",
    "joint speed [rad/s, p99 of the fastest joint]",
    "joint torque [N m, p99 of the most loaded joint]",
    "joint power of legs in swing [%]",
    "on a joint stop [% of time, the joint most on one]",
)
GAIT_COLUMN = TABLE_COLUMNS.index("gait")
_CSS = """
body { font-family: sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin-bottom: 2em; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.7em; text-align: right; }
th { background: #eee; }
td.gait { text-align: left; }
img { max-width: 100%; }
"""


def _fmt(value: float, digits: int) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def phase_text(r: SpeedResult) -> str:
    """The touch-down phases of FR, RL, RR relative to FL (what the gait label was decided from)."""
    phases = r.gait.phase_offsets[1:]
    if not all(p is not None and math.isfinite(p) for p in phases):
        return "n/a"
    return " ".join(f"{p:.2f}" for p in phases)


def peak(per_joint: Sequence[float]) -> float:
    """The largest of per-joint values; nan when none were recorded."""
    return max(per_joint) if len(per_joint) else math.nan


def _row_cells(r: SpeedResult) -> list[str]:
    return [
        _fmt(r.command_vx, 2),
        _fmt(r.measured_vx, 3),
        _fmt(r.tracking_error, 3),
        "n/a" if not math.isfinite(r.survival) else f"{100 * r.survival:.0f}%",
        _fmt(r.mean_power_w, 1),
        _fmt(r.cot, 3),
        html.escape(r.gait.label),
        _fmt(r.gait.mean_duty, 2),
        _fmt(r.gait.stride_hz, 2),
        _fmt(100 * r.gait.flight_fraction, 0),
        phase_text(r),
        _fmt(peak(r.joint_speed_p99_radps), 1),
        _fmt(peak(r.joint_torque_p99_nm), 1),
        _fmt(100 * r.swing_power_share, 0),
        _fmt(100 * peak(r.joint_stop_fraction), 0),
    ]


def _policy_table(name: str, results: Sequence[SpeedResult]) -> str:
    header = "".join(f"<th>{c}</th>" for c in TABLE_COLUMNS)
    rows = []
    for r in sorted(results, key=lambda r: r.command_vx):
        cells = _row_cells(r)
        tds = "".join(
            f'<td class="gait">{c}</td>' if i == GAIT_COLUMN else f"<td>{c}</td>" for i, c in enumerate(cells)
        )
        rows.append(f"<tr>{tds}</tr>")
    return f"<h2>{html.escape(name)}</h2>\n<table>\n<tr>{header}</tr>\n" + "\n".join(rows) + "\n</table>"


def _img_tag(png: Path, alt: str) -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    caption = html.escape(alt)
    img = f'<img alt="{caption}" src="data:image/png;base64,{data}">'
    return f"<figure>{img}<figcaption>{caption}</figcaption></figure>"


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "policy"


def _render_plots(
    out_dir: Path,
    results_by_policy: Mapping[str, Sequence[SpeedResult]],
    training_metrics: Mapping[str, Sequence[Mapping[str, Any]]] | None,
) -> list[tuple[Path, str]]:
    """Write the PNGs into ``out_dir`` -> [(path, caption)]."""
    plots = [
        (plot_cot_vs_speed(results_by_policy, out_dir / "cot_vs_speed.png"), "Cost of transport vs speed"),
        (plot_gait_map(results_by_policy, out_dir / "gait_map.png"), "Gait and duty factor vs speed"),
    ]
    for name, rows in (training_metrics or {}).items():
        png = out_dir / f"training_{_safe_name(name)}.png"
        try:
            plots.append((plot_training_curves(rows, png, title=name), f"Training curves: {name}"))
        except ValueError as err:
            logger.warning("no training curves for %s: %s", name, err)
    return plots


def write_report(
    out_dir: str | os.PathLike[str],
    results_by_policy: Mapping[str, Sequence[SpeedResult]],
    title: str,
    training_metrics: Mapping[str, Sequence[Mapping[str, Any]]] | None = None,
    extra_figures: Sequence[tuple[Path, str]] = (),
) -> Path:
    """Write ``out_dir/report.html``: plots embedded as base64 PNG, one results table per policy.

    The PNGs are also left in ``out_dir`` (cot_vs_speed.png, gait_map.png, training_<policy>.png) for
    use outside the report; the HTML does not reference them.

    Args:
        out_dir: output folder (created).
        results_by_policy: policy name -> its speed results.
        title: report title.
        training_metrics: optional policy name -> metrics.jsonl rows, for training-curve figures.
        extra_figures: more (PNG path, caption) pairs to embed after the plots, e.g. footfall diagrams.

    Returns:
        path of report.html.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plots = [*_render_plots(out, results_by_policy, training_metrics), *extra_figures]
    figures = [_img_tag(png, caption) for png, caption in plots]
    tables = [_policy_table(name, results) for name, results in results_by_policy.items()]
    doc = "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en"><head><meta charset="utf-8">',
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
            f"<h1>{html.escape(title)}</h1>",
            *figures,
            *tables,
            "</body></html>",
        ]
    )
    report = out / "report.html"
    report.write_text(doc + "\n", encoding="utf-8")
    logger.info("wrote %s", report)
    return report
