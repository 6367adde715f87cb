"""Policies' cost of transport against a reference's, speed by speed, from their results files.

Two readings per commanded speed:
- at the same command: the two CoTs as evaluated;
- at the same measured speed: the reference's CoT interpolated at the policy's measured v_x. CoT
  changes with speed, and a policy that runs slower than commanded would otherwise be held against the
  reference at a speed it did not reach.
A speed counts only where both track (no fall, tracking error under a bound), as in the requirement
"CoT below the baseline at every speed where both track". Several policies (the seeds of one command)
are summed up per speed by :func:`spread`, since one seed's pass or miss says little on its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from aerloco.analysis.report import SpeedResult

DEFAULT_MAX_ERROR_MPS = 0.15  # the project's tracking requirement


@dataclass(frozen=True)
class CotComparison:
    """The two policies at one commanded speed.

    Attributes:
        command_vx: commanded forward speed, m/s.
        measured_vx: the policy's mean measured forward speed, m/s.
        cot: the policy's CoT (``nan`` where it does not travel).
        reference_cot: the reference's CoT at the same command (``nan`` where it has no such speed).
        reference_cot_at_measured: the reference's CoT at ``measured_vx``, linear between the measured
            speeds at which the reference tracks; ``nan`` outside their span.
        both_track: both policies survive every env and track within the bound at this command.
    """

    command_vx: float
    measured_vx: float
    cot: float
    reference_cot: float
    reference_cot_at_measured: float
    both_track: bool

    @property
    def change(self) -> float:
        """``cot / reference_cot - 1``: below zero where the policy is the cheaper."""
        return self.cot / self.reference_cot - 1.0

    @property
    def change_at_measured(self) -> float:
        """``cot / reference_cot_at_measured - 1``."""
        return self.cot / self.reference_cot_at_measured - 1.0


def tracks(r: SpeedResult, max_error_mps: float) -> bool:
    """No fall, error under ``max_error_mps`` and a finite CoT (a robot that stands has none)."""
    return r.survival == 1.0 and r.tracking_error < max_error_mps and math.isfinite(r.cot)


def compare_cot(
    policy: Sequence[SpeedResult],
    reference: Sequence[SpeedResult],
    max_error_mps: float = DEFAULT_MAX_ERROR_MPS,
) -> list[CotComparison]:
    """One :class:`CotComparison` per speed of ``policy``, in increasing command order."""
    by_command = {round(r.command_vx, 6): r for r in reference}
    curve = sorted((r.measured_vx, r.cot) for r in reference if tracks(r, max_error_mps))
    xs = np.array([x for x, _ in curve])
    ys = np.array([y for _, y in curve])
    out = []
    for r in sorted(policy, key=lambda r: r.command_vx):
        ref = by_command.get(round(r.command_vx, 6))
        inside = len(xs) > 0 and xs[0] <= r.measured_vx <= xs[-1]
        out.append(
            CotComparison(
                command_vx=r.command_vx,
                measured_vx=r.measured_vx,
                cot=r.cot,
                reference_cot=ref.cot if ref is not None else math.nan,
                reference_cot_at_measured=float(np.interp(r.measured_vx, xs, ys)) if inside else math.nan,
                both_track=ref is not None and tracks(r, max_error_mps) and tracks(ref, max_error_mps),
            )
        )
    return out


POOLS = ("mean", "cheapest")


def pooled_reference(seeds: Sequence[Sequence[SpeedResult]], pool: str = "mean") -> list[SpeedResult]:
    """One reference from several seeds of a baseline, at each command every seed was evaluated at.

    A baseline's seeds can differ by a quarter in CoT at one speed (NOTES #150), so one seed is a weak
    reference. ``pool="mean"``: the seeds' mean CoT and measured speed; ``"cheapest"``: the seed with
    the lowest CoT at that command, the strictest reference the seeds give. Either way the pooled
    reference tracks at a command only where every seed does: its survival is the lowest and its
    tracking error the highest of theirs. Other fields are the first seed's.

    Args:
        seeds: each seed's results, in any order of speeds.
    Returns:
        The pooled speeds in increasing command order.
    """
    if pool not in POOLS:
        raise ValueError(f"pool {pool!r} is not one of {', '.join(POOLS)}")
    by_seed = [{round(r.command_vx, 6): r for r in seed} for seed in seeds]
    out = []
    for command in sorted(set.intersection(*(set(s) for s in by_seed))):
        at = [s[command] for s in by_seed]
        if pool == "mean":
            cot = float(np.mean([r.cot for r in at]))
            measured = float(np.mean([r.measured_vx for r in at]))
        else:
            cheapest = min(at, key=lambda r: r.cot if math.isfinite(r.cot) else math.inf)
            cot, measured = cheapest.cot, cheapest.measured_vx
        out.append(
            replace(
                at[0],
                measured_vx=measured,
                cot=cot,
                survival=min(r.survival for r in at),
                tracking_error=max(r.tracking_error for r in at),
            )
        )
    return out


def counted(comparisons: Sequence[CotComparison], low_mps: float, high_mps: float) -> list[CotComparison]:
    """The speeds from ``low_mps`` to ``high_mps`` (inclusive) where both track."""
    return [c for c in comparisons if c.both_track and _in_range(c.command_vx, low_mps, high_mps)]


def _in_range(command_vx: float, low_mps: float, high_mps: float) -> bool:
    return low_mps - 1e-9 <= command_vx <= high_mps + 1e-9


def misses(comparisons: Sequence[CotComparison], at_measured: bool = False) -> list[CotComparison]:
    """Those of ``comparisons`` where the policy is not the cheaper (a ``nan`` reading is not a miss)."""
    return [c for c in comparisons if (c.change_at_measured if at_measured else c.change) >= 0.0]


@dataclass(frozen=True)
class SpeedSpread:
    """Several policies against one reference at one commanded speed.

    Attributes:
        command_vx: commanded forward speed, m/s.
        reference_cot: the reference's CoT at this command.
        changes: ``cot / reference_cot - 1`` of each policy that tracks here with the reference, in the
            order the policies were given.
        policies: how many policies were given.
    """

    command_vx: float
    reference_cot: float
    changes: tuple[float, ...]
    policies: int

    @property
    def cheaper(self) -> int:
        """How many of the counted policies are below the reference here."""
        return sum(c < 0.0 for c in self.changes)

    @property
    def mean(self) -> float:
        """Mean change over the counted policies (``nan`` where none counts)."""
        return float(np.mean(self.changes)) if self.changes else math.nan

    @property
    def lowest(self) -> float:
        return min(self.changes, default=math.nan)

    @property
    def highest(self) -> float:
        return max(self.changes, default=math.nan)


def spread(
    per_policy: Sequence[Sequence[CotComparison]], low_mps: float, high_mps: float
) -> list[SpeedSpread]:
    """One :class:`SpeedSpread` per commanded speed from ``low_mps`` to ``high_mps`` that any policy has.

    Args:
        per_policy: each policy's :func:`compare_cot` against the same reference.
    """
    by_speed: dict[float, list[CotComparison]] = {}
    for comparisons in per_policy:
        for c in comparisons:
            if _in_range(c.command_vx, low_mps, high_mps):
                by_speed.setdefault(round(c.command_vx, 6), []).append(c)
    return [
        SpeedSpread(
            command_vx=v,
            reference_cot=cs[0].reference_cot,
            changes=tuple(c.change for c in cs if c.both_track),
            policies=len(per_policy),
        )
        for v, cs in sorted(by_speed.items())
    ]
