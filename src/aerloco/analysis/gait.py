"""Gait statistics and gait labels from foot contact sequences.

Input: ``contacts`` bool ``[T, 4]`` (one env) or ``[E, T, 4]`` (E envs) at the control period ``dt``
seconds, feet ordered FL, FR, RL, RR (see ``FEET``).

Pipeline (:func:`gait_stats`):

1. Clean: contact sensors flicker for single frames. :func:`clean_contacts` merges every interior
   stance or swing run shorter than ``MIN_PHASE_S`` into its neighbours (shortest run first), so
   isolated flipped frames vanish and a phase edge moves by at most a frame or two. The first and last
   run of each foot are kept as they are (the window truncates them).
2. Duty factor per foot: fraction of (cleaned) frames in stance, pooled over envs and time.
3. Touch-downs: swing -> stance transitions. A stride of a foot is the interval between two consecutive
   touch-downs. Intervals further than ``INTERVAL_INLIER_BAND`` (relative) from the foot's median
   interval are dropped as missed or spurious events. A foot is *stepping* when it has at least
   ``MIN_STRIDES`` such strides; a foot that never lifts (or never lands) is not stepping and is left
   out of the stride frequency instead of dragging it to 0.
4. Stride frequency: ``1 / (dt * mean inlier stride interval)`` in Hz, per foot and pooled over the
   stepping feet.
5. Phase offsets: each touch-down of foot j that falls inside a complete reference stride of FL
   ``[a, b)`` gives the sample ``(t - a) / (b - a)`` in [0, 1). The offset of foot j is the circular
   mean of its samples (FL is 0 by construction), and the mean resultant length in [0, 1] is its
   *coherence* (1 = the same phase every stride). Offsets are ``nan`` when FL is not stepping.

Classification (:func:`classify_gait`), first rule that fits wins. ``d(a, b)`` is the circular distance
on the unit stride circle, ``tol`` = ``phase_tol`` (default ``PHASE_TOL`` = 0.1 stride):

- **stand**: every foot has duty >= ``STAND_MIN_DUTY`` (0.95); or no foot is stepping and the mean
  duty is >= 0.5 (feet stay on the ground). No foot stepping with mean duty < 0.5 (airborne, lying on
  the back) is **irregular**.
- **irregular** if some but not all feet are stepping: a three-legged pattern (one foot dragged,
  held up, or its sensor dead) is none of the quadrupedal gaits, and calling it a trot would hide
  exactly the failure an energy penalty tends to produce.
- **irregular** if a stepping foot's stride frequency differs from the pooled one by more than
  ``FOOT_FREQ_REL_TOL`` (20 %), or a foot's phase coherence is below ``MIN_PHASE_COHERENCE`` (0.7):
  the feet are not locked into one periodic pattern.
- Phase templates, offsets of (FL, FR, RL, RR), every foot within ``tol`` of the template:
  **pronk** (0, 0, 0, 0) all four in phase; **trot** (0, .5, .5, 0) diagonal pairs FL&RR and FR&RL in
  phase, pairs half a stride apart; **pace** (0, .5, 0, .5) lateral pairs FL&RL and FR&RR; **bound**
  (0, 0, .5, .5) front pair and rear pair. Templates are >= 0.5 apart in some foot, so with
  ``tol < 0.25`` at most one fits.
- **walk**: four-beat. The four offsets, sorted around the circle, are separated by gaps each within
  ``tol`` of 0.25 (any footfall order, e.g. lateral sequence FL, RR, FR, RL at 0, .25, .5, .75 or
  diagonal sequence FL, RL, FR, RR), and mean duty > ``WALK_MIN_DUTY`` (0.5).
- **gallop**: front pair split ``tol < d(FL, FR) <= GALLOP_MAX_SPLIT`` (0.3), same for the rear pair
  ``d(RL, RR)``, the circular midpoints of the two pairs at least ``GALLOP_MIN_PAIR_SEPARATION`` (0.2)
  apart, and mean duty < ``GALLOP_MAX_DUTY`` (0.5). Transverse (same lead fore and hind) and rotary
  (opposite lead) both qualify.
- **irregular**: nothing above fits.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from aerloco.analysis._arrays import as_env_major

logger = logging.getLogger(__name__)

FEET = ("FL", "FR", "RL", "RR")
FL, FR, RL, RR = range(4)
GAIT_LABELS = ("stand", "walk", "trot", "pace", "bound", "pronk", "gallop", "irregular")

# Stance/swing runs shorter than this are sensor flicker: at 50 Hz this removes 1- and 2-frame runs
# while keeping the ~0.1 s stance of a fast gallop.
MIN_PHASE_S = 0.06
# A stride interval this far (relative) from the foot's median is a missed or spurious touch-down.
INTERVAL_INLIER_BAND = 0.3
MIN_STRIDES = 2
PHASE_TOL = 0.1
STAND_MIN_DUTY = 0.95
WALK_MIN_DUTY = 0.5
GALLOP_MAX_DUTY = 0.5
GALLOP_MAX_SPLIT = 0.3
GALLOP_MIN_PAIR_SEPARATION = 0.2
FOOT_FREQ_REL_TOL = 0.2
MIN_PHASE_COHERENCE = 0.7

PHASE_TEMPLATES: dict[str, tuple[float, float, float, float]] = {
    "pronk": (0.0, 0.0, 0.0, 0.0),
    "trot": (0.0, 0.5, 0.5, 0.0),
    "pace": (0.0, 0.5, 0.0, 0.5),
    "bound": (0.0, 0.0, 0.5, 0.5),
}


# eq=False: field-wise == on arrays is ambiguous.
@dataclass(frozen=True, eq=False)
class PhaseEstimate:
    """Touch-down phase of each foot relative to FL.

    Attributes:
        offsets: ``[4]`` circular-mean phase in [0, 1) of a stride, ``nan`` where no sample.
        coherence: ``[4]`` mean resultant length in [0, 1], 0 where no sample.
        n_ref_strides: number of complete FL strides used (pooled over envs).
    """

    offsets: np.ndarray
    coherence: np.ndarray
    n_ref_strides: int


@dataclass(frozen=True)
class GaitStats:
    """Gait summary of one contact sequence (one commanded speed).

    Attributes:
        label: one of ``GAIT_LABELS``.
        duty_factors: ``(4,)`` fraction of time in stance per foot (FL, FR, RL, RR).
        mean_duty: mean of ``duty_factors``.
        stride_hz: stride frequency in Hz pooled over stepping feet; 0.0 when no foot steps.
        phase_offsets: ``(4,)`` touch-down phase relative to FL in [0, 1); ``nan`` where unknown.
        phase_coherence: ``(4,)`` consistency of each phase offset in [0, 1].
        foot_stride_hz: ``(4,)`` stride frequency per foot in Hz; ``nan`` for a foot that is not stepping.
        n_ref_strides: complete FL strides behind the phase offsets.
        phase_tol: phase tolerance (fraction of a stride) the label was decided with.
        flight_fraction: share of frames with no foot in stance (flight phases); ``nan`` in results
            written before it was recorded.
    """

    label: str
    duty_factors: tuple[float, ...]
    mean_duty: float
    stride_hz: float
    phase_offsets: tuple[float, ...]
    phase_coherence: tuple[float, ...]
    foot_stride_hz: tuple[float, ...]
    n_ref_strides: int
    phase_tol: float
    flight_fraction: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (lists for the per-foot tuples; ``nan`` kept as float)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GaitStats:
        """Inverse of :meth:`to_dict`; ``None`` (JSON null) reads back as ``nan``."""
        feet = ("duty_factors", "phase_offsets", "phase_coherence", "foot_stride_hz")
        scalars = ("mean_duty", "stride_hz", "phase_tol")
        flight = _to_float(data.get("flight_fraction"))
        return cls(
            label=str(data["label"]),
            n_ref_strides=int(data["n_ref_strides"]),
            **{k: tuple(_to_float(x) for x in data[k]) for k in feet},
            **{k: _to_float(data[k]) for k in scalars},
            flight_fraction=flight,
        )


def _to_float(x: Any) -> float:
    return math.nan if x is None else float(x)


# --------------------------------------------------------------------------------------------- cleaning
def _runs(signal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Run-length encoding of a 1-D bool ``[T]`` signal -> (values ``[R]``, lengths ``[R]``)."""
    starts = np.concatenate(([0], np.flatnonzero(signal[1:] != signal[:-1]) + 1))
    lengths = np.diff(np.concatenate((starts, [signal.size])))
    return signal[starts], lengths


def _debounce(signal: np.ndarray, min_run: int) -> np.ndarray:
    """Merge interior runs shorter than ``min_run`` frames of a bool ``[T]`` signal into their neighbours.

    The first and last runs are kept whatever their length: the observation window cuts them, so their
    length is no evidence of flicker (and dropping them would bias every duty factor).
    """
    values, lengths = _runs(signal)
    if min_run <= 1 or lengths.size <= 2 or lengths[1:-1].min() >= min_run:
        return signal.copy()
    vals, lens = values.tolist(), lengths.tolist()
    # Shortest first: the run most likely to be flicker goes first, and its merge may lengthen a
    # neighbouring short run past min_run, which then survives as a real phase.
    while len(lens) > 2:
        i = 1 + min(range(len(lens) - 2), key=lambda j: lens[j + 1])
        if lens[i] >= min_run:
            break
        lens[i - 1] += lens[i] + lens[i + 1]
        del lens[i : i + 2], vals[i : i + 2]
    return np.repeat(np.asarray(vals, dtype=bool), lens)


def clean_contacts(contacts: ArrayLike, dt: float, min_phase_s: float = MIN_PHASE_S) -> np.ndarray:
    """Remove contact flicker: stance/swing runs shorter than ``min_phase_s`` are merged away.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]``.
        dt: control period in s.
        min_phase_s: shortest real stance or swing phase in s.

    Returns:
        bool array of the input's shape.
    """
    arr = np.asarray(contacts, dtype=bool)
    env_major = as_env_major(arr, 1, "contacts")
    min_run = max(1, round(min_phase_s / dt))
    out = np.empty_like(env_major)
    for e in range(env_major.shape[0]):
        for foot in range(env_major.shape[2]):
            out[e, :, foot] = _debounce(env_major[e, :, foot], min_run)
    return out.reshape(arr.shape)


# ------------------------------------------------------------------------------------- basic statistics
def duty_factors(contacts: ArrayLike) -> np.ndarray:
    """Fraction of frames in stance per foot, pooled over envs and time.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (clean it first with :func:`clean_contacts`).

    Returns:
        float ``[4]`` in [0, 1].
    """
    arr = as_env_major(contacts, 1, "contacts", dtype=bool)
    return arr.mean(axis=(0, 1))


def flight_fraction(contacts: ArrayLike) -> float:
    """Share of frames in which no foot is in stance, pooled over envs: bool ``[T, 4]`` or ``[E, T, 4]``.

    Duty factors do not say whether the feet's swings overlap: a trot at duty 0.45 may or may not fly,
    depending on how far apart its diagonal pairs land. This does.
    """
    stance = as_env_major(contacts, 1, "contacts", dtype=bool)
    return float(np.mean(~stance.any(axis=-1))) if stance.size else math.nan


def touchdown_frames(contact: ArrayLike) -> np.ndarray:
    """Frame indices of swing -> stance transitions of one foot.

    Args:
        contact: bool ``[T]``.

    Returns:
        int ``[K]``; frame 0 is never a touch-down (the foot's landing time is unknown).
    """
    c = np.asarray(contact, dtype=bool)
    return np.flatnonzero(c[1:] & ~c[:-1]) + 1


def _touchdowns(contacts: np.ndarray) -> list[list[np.ndarray]]:
    """Touch-down frames ``[E][4] -> int [K]`` of env-major bool ``[E, T, 4]`` contacts."""
    return [[touchdown_frames(env[:, f]) for f in range(env.shape[1])] for env in contacts]


def _inliers(intervals: np.ndarray) -> np.ndarray:
    """bool mask of stride intervals within ``INTERVAL_INLIER_BAND`` of their median."""
    if intervals.size == 0:
        return np.zeros(0, dtype=bool)
    median = np.median(intervals)
    return np.abs(intervals - median) <= INTERVAL_INLIER_BAND * median


def _foot_intervals(touchdowns: list[list[np.ndarray]], foot: int) -> np.ndarray:
    """Inlier stride intervals (frames) of one foot, pooled over envs -> ``[N]``."""
    pooled = [np.diff(env[foot]) for env in touchdowns]
    intervals = np.concatenate(pooled) if pooled else np.zeros(0, dtype=int)
    return intervals[_inliers(intervals)]


def _stride_intervals(contacts: np.ndarray) -> list[np.ndarray]:
    """Per-foot inlier intervals ``[4] -> [N_f]``; an empty array for a foot that is not stepping."""
    tds = _touchdowns(contacts)
    per_foot = [_foot_intervals(tds, f) for f in range(contacts.shape[2])]
    return [iv if iv.size >= MIN_STRIDES else iv[:0] for iv in per_foot]


def foot_stride_frequency_hz(contacts: ArrayLike, dt: float) -> np.ndarray:
    """Stride frequency of each foot in Hz.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (cleaned).
        dt: control period in s.

    Returns:
        float ``[4]``, ``nan`` for a foot with fewer than ``MIN_STRIDES`` strides.
    """
    arr = as_env_major(contacts, 1, "contacts", dtype=bool)
    return np.array([1.0 / (dt * iv.mean()) if iv.size else math.nan for iv in _stride_intervals(arr)])


def stride_frequency_hz(contacts: ArrayLike, dt: float) -> float:
    """Stride frequency in Hz pooled over the stepping feet (0.0 when no foot steps).

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (cleaned).
        dt: control period in s.
    """
    arr = as_env_major(contacts, 1, "contacts", dtype=bool)
    intervals = np.concatenate(_stride_intervals(arr))
    return float(1.0 / (dt * intervals.mean())) if intervals.size else 0.0


def _foot_phase_samples(touchdowns: list[list[np.ndarray]], foot: int) -> tuple[np.ndarray, int]:
    """Phase samples ``[N]`` of ``foot`` within complete, inlier FL strides, and the count of those."""
    fl_intervals = np.concatenate([np.diff(env[FL]) for env in touchdowns])
    median = np.median(fl_intervals) if fl_intervals.size else 0.0
    samples, n_ref = [], 0
    for env in touchdowns:
        ref = env[FL]
        if ref.size < 2:
            continue
        interval = np.diff(ref)
        good = np.abs(interval - median) <= INTERVAL_INLIER_BAND * median
        n_ref += int(good.sum())
        k = np.searchsorted(ref, env[foot], side="right") - 1
        valid = (k >= 0) & (k < ref.size - 1)
        k, t = k[valid], env[foot][valid]
        keep = good[k]
        samples.append((t[keep] - ref[k[keep]]) / interval[k[keep]])
    return (np.concatenate(samples) if samples else np.zeros(0)), n_ref


def _circular_mean(samples: np.ndarray) -> tuple[float, float]:
    """Circular mean in [0, 1) and mean resultant length of phase samples ``[N]`` in stride units."""
    if samples.size == 0:
        return math.nan, 0.0
    z = np.mean(np.exp(2j * np.pi * samples))
    mean = float(np.angle(z) / (2 * np.pi)) % 1.0
    # -1e-17 % 1.0 == 1.0 in floating point; fold it back into [0, 1).
    return (0.0 if mean >= 1.0 else mean), float(np.abs(z))


def phase_offsets(contacts: ArrayLike) -> PhaseEstimate:
    """Touch-down phase of each foot relative to FL (circular mean over strides and envs).

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]`` (cleaned).

    Returns:
        :class:`PhaseEstimate`; all offsets ``nan`` when FL has no complete stride.
    """
    arr = as_env_major(contacts, 1, "contacts", dtype=bool)
    tds = _touchdowns(arr)
    offsets, coherence, n_ref = np.full(4, math.nan), np.zeros(4), 0
    for foot in range(4):
        samples, n_ref = _foot_phase_samples(tds, foot)
        offsets[foot], coherence[foot] = _circular_mean(samples)
    return PhaseEstimate(offsets=offsets, coherence=coherence, n_ref_strides=n_ref)


# -------------------------------------------------------------------------------------- classification
def _circ_dist(a: float, b: float) -> float:
    """Distance of two phases on the unit circle, in [0, 0.5]."""
    d = (a - b) % 1.0
    return min(d, 1.0 - d)


def _circ_midpoint(a: float, b: float) -> float:
    """Midpoint of the short arc between two phases, in [0, 1)."""
    signed = (b - a + 0.5) % 1.0 - 0.5
    return (a + signed / 2.0) % 1.0


def _match_template(phases: np.ndarray, tol: float) -> str | None:
    for label, template in PHASE_TEMPLATES.items():
        if max(_circ_dist(p, q) for p, q in zip(phases, template, strict=True)) <= tol:
            return label
    return None


def _is_four_beat(phases: np.ndarray, tol: float) -> bool:
    ordered = np.sort(phases)
    gaps = np.diff(np.append(ordered, ordered[0] + 1.0))
    return bool(np.all(np.abs(gaps - 0.25) <= tol))


def _is_gallop(phases: np.ndarray, mean_duty: float, tol: float) -> bool:
    split_front = _circ_dist(phases[FL], phases[FR])
    split_rear = _circ_dist(phases[RL], phases[RR])
    separation = _circ_dist(_circ_midpoint(phases[FL], phases[FR]), _circ_midpoint(phases[RL], phases[RR]))
    return (
        tol < split_front <= GALLOP_MAX_SPLIT
        and tol < split_rear <= GALLOP_MAX_SPLIT
        and separation >= GALLOP_MIN_PAIR_SEPARATION
        and mean_duty < GALLOP_MAX_DUTY
    )


def _locked_pattern(foot_hz: np.ndarray, stride_hz: float, coherence: np.ndarray) -> bool:
    """Whether all feet step at one frequency with consistent phases."""
    same_freq = np.all(np.abs(foot_hz - stride_hz) <= FOOT_FREQ_REL_TOL * stride_hz)
    return bool(same_freq and np.all(coherence >= MIN_PHASE_COHERENCE))


def classify_gait(
    duty: ArrayLike,
    offsets: ArrayLike,
    coherence: ArrayLike,
    foot_hz: ArrayLike,
    stride_hz: float,
    phase_tol: float = PHASE_TOL,
) -> str:
    """Gait label from per-foot statistics, by the rules of the module docstring.

    Args:
        duty: ``[4]`` duty factors.
        offsets: ``[4]`` phase offsets relative to FL in [0, 1) (``nan`` = unknown).
        coherence: ``[4]`` phase coherence in [0, 1].
        foot_hz: ``[4]`` per-foot stride frequency in Hz, ``nan`` for a foot that is not stepping.
        stride_hz: pooled stride frequency in Hz.
        phase_tol: phase tolerance in strides, in (0, 0.25).

    Returns:
        one of ``GAIT_LABELS``.
    """
    if not 0.0 < phase_tol < 0.25:
        raise ValueError(f"phase_tol must be in (0, 0.25) so that templates stay distinct, got {phase_tol}")
    duty, phases = np.asarray(duty, dtype=float), np.asarray(offsets, dtype=float)
    foot_hz = np.asarray(foot_hz, dtype=float)
    mean_duty = float(duty.mean())
    stepping = np.isfinite(foot_hz)
    if np.all(duty >= STAND_MIN_DUTY):
        return "stand"
    if not stepping.any():
        return "stand" if mean_duty >= 0.5 else "irregular"
    if not stepping.all() or not np.all(np.isfinite(phases)):
        return "irregular"
    if not _locked_pattern(foot_hz, stride_hz, np.asarray(coherence, dtype=float)):
        return "irregular"
    template = _match_template(phases, phase_tol)
    if template is not None:
        return template
    if _is_four_beat(phases, phase_tol) and mean_duty > WALK_MIN_DUTY:
        return "walk"
    if _is_gallop(phases, mean_duty, phase_tol):
        return "gallop"
    return "irregular"


def gait_stats(
    contacts: ArrayLike,
    dt: float,
    phase_tol: float = PHASE_TOL,
    min_phase_s: float = MIN_PHASE_S,
) -> GaitStats:
    """Clean the contacts, measure duty / stride frequency / phases, and label the gait.

    Args:
        contacts: bool ``[T, 4]`` or ``[E, T, 4]``, feet FL, FR, RL, RR, at period ``dt``. With several
            envs every statistic is pooled over envs (strides never span two envs).
        dt: control period in s.
        phase_tol: phase tolerance in strides for the label.
        min_phase_s: flicker threshold of :func:`clean_contacts`.

    Returns:
        :class:`GaitStats`.
    """
    if dt <= 0:
        raise ValueError(f"dt must be positive, got {dt}")
    raw = as_env_major(contacts, 1, "contacts", dtype=bool)
    if raw.shape[2] != 4:
        raise ValueError(f"contacts must have 4 feet (FL, FR, RL, RR) on the last axis, got {raw.shape}")
    clean = clean_contacts(raw, dt, min_phase_s)
    duty = duty_factors(clean)
    foot_hz = foot_stride_frequency_hz(clean, dt)
    stride_hz = stride_frequency_hz(clean, dt)
    phases = phase_offsets(clean)
    label = classify_gait(duty, phases.offsets, phases.coherence, foot_hz, stride_hz, phase_tol)
    logger.debug("gait %s: duty %s, %.2f Hz, offsets %s", label, duty, stride_hz, phases.offsets)
    return GaitStats(
        label=label,
        duty_factors=tuple(float(x) for x in duty),
        mean_duty=float(duty.mean()),
        stride_hz=stride_hz,
        phase_offsets=tuple(float(x) for x in phases.offsets),
        phase_coherence=tuple(float(x) for x in phases.coherence),
        foot_stride_hz=tuple(float(x) for x in foot_hz),
        n_ref_strides=phases.n_ref_strides,
        phase_tol=float(phase_tol),
        flight_fraction=flight_fraction(clean),
    )
