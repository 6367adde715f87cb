"""Gait statistics and labels on synthetic contact sequences with known phase patterns.

Synthetic foot j is in stance at frame k when ``(k - offset_j) mod period < stance`` (all in frames,
dt = 0.02 s). With T a multiple of the period every foot has exactly ``T / period * stance`` stance
frames, so duty = stance / period exactly; stride frequency = 1 / (period * dt); phase offset of foot j
relative to FL = offset_j / period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aerloco.analysis.gait import (
    FL,
    GAIT_LABELS,
    PHASE_TOL,
    RR,
    GaitStats,
    clean_contacts,
    gait_stats,
    touchdown_frames,
)

DT_S = 0.02
T_FRAMES = 400  # 8 s


def pattern(
    offsets: tuple[int, int, int, int], stance: int, period: int, n_frames: int = T_FRAMES
) -> np.ndarray:
    """bool [n_frames, 4] periodic contacts, all quantities in frames."""
    k = np.arange(n_frames)[:, None]
    return (k - np.asarray(offsets)[None, :]) % period < stance


def pattern_hz(phases: tuple[float, ...], duty: float, stride_hz: float, duration_s: float) -> np.ndarray:
    """bool [T, 4] periodic contacts at a stride frequency that need not divide the frame rate."""
    t_s = np.arange(round(duration_s / DT_S))[:, None] * DT_S
    return (t_s * stride_hz - np.asarray(phases)[None, :]) % 1.0 < duty


def flicker(contacts: np.ndarray, rate: float, seed: int) -> np.ndarray:
    """Flip a fraction ``rate`` of the frames at random."""
    return contacts ^ (np.random.default_rng(seed).random(contacts.shape) < rate)


def circ_dist(a: float, b: float) -> float:
    d = (a - b) % 1.0
    return min(d, 1.0 - d)


# label -> (offsets [frames], stance [frames], period [frames], golden duty, golden stride Hz, golden offsets)
PATTERNS = {
    # period 20 frames = 0.4 s -> 2.5 Hz; stance 12/20 = 0.6; FR, RL 10/20 = 0.5 behind FL.
    "trot": ((0, 10, 10, 0), 12, 20, 0.6, 2.5, (0.0, 0.5, 0.5, 0.0)),
    # 2.5 Hz, duty 10/20 = 0.5, lateral pairs: FR and RR half a stride after FL and RL.
    "pace": ((0, 10, 0, 10), 10, 20, 0.5, 2.5, (0.0, 0.5, 0.0, 0.5)),
    # period 16 frames = 0.32 s -> 3.125 Hz; duty 6/16 = 0.375; rear pair 8/16 = 0.5 behind the front.
    "bound": ((0, 0, 8, 8), 6, 16, 0.375, 3.125, (0.0, 0.0, 0.5, 0.5)),
    # period 25 frames = 0.5 s -> 2 Hz; duty 10/25 = 0.4; all in phase.
    "pronk": ((0, 0, 0, 0), 10, 25, 0.4, 2.0, (0.0, 0.0, 0.0, 0.0)),
    # Lateral-sequence walk FL, RR, FR, RL: period 40 frames = 0.8 s -> 1.25 Hz; duty 30/40 = 0.75;
    # RR 10/40 = 0.25, FR 20/40 = 0.5, RL 30/40 = 0.75.
    "walk": ((0, 20, 30, 10), 30, 40, 0.75, 1.25, (0.0, 0.5, 0.75, 0.25)),
    # Transverse gallop: 2.5 Hz, duty 6/20 = 0.3; front split 4/20 = 0.2, rear pair at 11/20 = 0.55 and
    # 15/20 = 0.75 (split 0.2), pair midpoints 0.1 and 0.65 -> 0.55 apart.
    "gallop": ((0, 4, 11, 15), 6, 20, 0.3, 2.5, (0.0, 0.2, 0.55, 0.75)),
}


@pytest.mark.parametrize("label", sorted(PATTERNS))
def test_clean_pattern_golden_numbers(label: str) -> None:
    offsets, stance, period, duty, stride_hz, phases = PATTERNS[label]
    stats = gait_stats(pattern(offsets, stance, period), DT_S)
    assert stats.label == label
    assert stats.duty_factors == pytest.approx((duty,) * 4, abs=1e-12)
    assert stats.mean_duty == pytest.approx(duty, abs=1e-12)
    assert stats.stride_hz == pytest.approx(stride_hz, rel=1e-12)
    assert stats.foot_stride_hz == pytest.approx((stride_hz,) * 4, rel=1e-12)
    assert stats.phase_offsets == pytest.approx(phases, abs=1e-9)
    assert stats.phase_coherence == pytest.approx((1.0,) * 4, abs=1e-9)
    assert stats.phase_tol == PHASE_TOL


@pytest.mark.parametrize("label", sorted(PATTERNS))
def test_pattern_with_flicker_keeps_label(label: str) -> None:
    offsets, stance, period, duty, stride_hz, phases = PATTERNS[label]
    clean = pattern(offsets, stance, period)
    noisy = flicker(clean, rate=0.03, seed=1)
    assert 0.02 < np.mean(noisy != clean) < 0.04
    stats = gait_stats(noisy, DT_S)
    assert stats.label == label
    # A flip next to a phase edge moves that edge by a frame; over 8 s that is well under 0.02 of duty.
    assert stats.duty_factors == pytest.approx((duty,) * 4, abs=0.02)
    assert stats.stride_hz == pytest.approx(stride_hz, rel=0.01)
    for measured, golden in zip(stats.phase_offsets, phases, strict=True):
        assert circ_dist(measured, golden) < 0.03


# label -> share of frames with no foot down, from the PATTERNS above. trot: each diagonal pair swings
# 8 of 20 frames, the two in turn (frames 12-19 and 2-9): never both. pace: the lateral pairs stand
# 10 frames each, back to back. bound: front down 0-5, rear 8-13 of 16: flight 6-7 and 14-15, 4/16.
# pronk: all down 10 of 25. walk: 3 feet down at any frame. gallop: FL 0-5, FR 4-9, RL 11-16, RR 15-0
# of 20: only frame 10 flies, 1/20.
FLIGHT = {"trot": 0.0, "pace": 0.0, "bound": 4 / 16, "pronk": 15 / 25, "walk": 0.0, "gallop": 1 / 20}


@pytest.mark.parametrize("label", sorted(PATTERNS))
def test_flight_fraction_golden_numbers(label: str) -> None:
    offsets, stance, period = PATTERNS[label][:3]
    assert gait_stats(pattern(offsets, stance, period), DT_S).flight_fraction == pytest.approx(FLIGHT[label])


def test_flight_fraction_pools_envs_and_reads_older_results_as_unknown() -> None:
    # A pronk env (0.6 in flight) beside a standing one (0): 0.3 over both.
    both = np.stack([pattern((0, 0, 0, 0), 10, 25), np.ones((T_FRAMES, 4), dtype=bool)])
    stats = gait_stats(both, DT_S)
    assert stats.flight_fraction == pytest.approx(0.3)
    assert GaitStats.from_dict(stats.to_dict()) == stats
    older = {k: v for k, v in stats.to_dict().items() if k != "flight_fraction"}
    assert math.isnan(GaitStats.from_dict(older).flight_fraction)


def test_diagonal_sequence_walk() -> None:
    # Diagonal sequence FL, RL, FR, RR at 0, .25, .5, .75 is also a four-beat walk.
    stats = gait_stats(pattern((0, 20, 10, 30), 30, 40), DT_S)
    assert stats.label == "walk"
    assert stats.phase_offsets == pytest.approx((0.0, 0.5, 0.25, 0.75), abs=1e-9)


def test_rotary_gallop() -> None:
    # Rotary: rear lead reversed (RR 0.55 before RL 0.75); same splits as the transverse pattern.
    stats = gait_stats(pattern((0, 4, 15, 11), 6, 20), DT_S)
    assert stats.label == "gallop"
    assert stats.duty_factors == pytest.approx((0.3,) * 4, abs=1e-12)


def test_four_beat_with_flight_is_not_walk() -> None:
    # Walk phases but duty 16/40 = 0.4 < 0.5 (a running four-beat): neither walk nor gallop (front split
    # is 0.5, not small) -> irregular.
    assert gait_stats(pattern((0, 20, 30, 10), 16, 40), DT_S).label == "irregular"


def test_stand_all_stance_with_flicker() -> None:
    stance = np.ones((T_FRAMES, 4), dtype=bool)
    stats = gait_stats(flicker(stance, rate=0.03, seed=2), DT_S)
    assert stats.label == "stand"
    # Interior flips vanish; only a flip on the first or last frame can survive: >= 399/400.
    assert min(stats.duty_factors) >= 399 / 400
    assert stats.stride_hz == 0.0
    assert all(math.isnan(p) for p in stats.phase_offsets)


def test_stand_with_too_few_strides() -> None:
    # Each foot shuffles twice, 15 frames each time: duty (400 - 30) / 400 = 0.925 < 0.95. Touch-downs
    # at 55 + 20 f and 155 + 20 f give one 100-frame stride per foot, fewer than MIN_STRIDES = 2: no
    # foot is stepping -> stand (counted as strides, the 0.2-spaced phases would be irregular).
    contacts = np.ones((T_FRAMES, 4), dtype=bool)
    for foot in range(4):
        for lift in (40, 140):
            contacts[lift + 20 * foot : lift + 20 * foot + 15, foot] = False
    stats = gait_stats(contacts, DT_S)
    assert stats.label == "stand"
    assert stats.duty_factors == pytest.approx((0.925,) * 4, abs=1e-12)
    assert stats.stride_hz == 0.0
    assert all(math.isnan(f) for f in stats.foot_stride_hz)


def test_synchronous_weight_shift_taps_are_stand() -> None:
    # All feet lift together for 3 frames every 80: regular strides (0.625 Hz) in phase, which the
    # phase rules alone would call a pronk, but duty 77/80 = 0.9625 >= 0.95 -> stand.
    stats = gait_stats(pattern((0, 0, 0, 0), 77, 80), DT_S)
    assert stats.label == "stand"
    assert stats.duty_factors == pytest.approx((0.9625,) * 4, abs=1e-12)
    assert stats.stride_hz == pytest.approx(0.625, rel=1e-12)


def test_missed_touchdown_is_an_outlier_stride() -> None:
    # Trot with FL staying down through its swing at frames 192-199: its touch-down at 200 is lost and
    # one FL stride is 40 frames long. That stride is dropped (outside +-30 % of the 20-frame median), so
    # frequency and phases stay exact; FL duty (240 + 8) / 400 = 0.62.
    contacts = pattern(*PATTERNS["trot"][:3])
    contacts[192:200, FL] = True
    stats = gait_stats(contacts, DT_S)
    assert stats.label == "trot"
    assert stats.duty_factors[FL] == pytest.approx(0.62, abs=1e-12)
    assert stats.foot_stride_hz[FL] == pytest.approx(2.5, rel=1e-12)
    assert stats.phase_offsets == pytest.approx((0.0, 0.5, 0.5, 0.0), abs=1e-9)
    # Touch-downs inside the dropped stride (FR at 190, 210; RR at 200) are not phase samples either:
    # read against a 40-frame stride RR at 200 would sample 0.5 and break the coherence of 1.
    assert stats.phase_coherence == pytest.approx((1.0,) * 4, abs=1e-12)
    # FL touch-downs 20, 40, ..., 380 without 200: 18 touch-downs, 17 intervals, 16 of them 20 frames.
    assert stats.n_ref_strides == 16


def test_airborne_is_irregular_not_stand() -> None:
    stats = gait_stats(np.zeros((T_FRAMES, 4), dtype=bool), DT_S)
    assert stats.label == "irregular"
    assert stats.duty_factors == (0.0, 0.0, 0.0, 0.0)


def test_half_bound_is_irregular() -> None:
    # Front split 0.2, rear pair in phase at 0.5: no template, not four-beat, rear split 0 -> irregular.
    assert gait_stats(pattern((0, 4, 10, 10), 8, 20), DT_S).label == "irregular"


def test_split_pairs_landing_together_are_not_gallop() -> None:
    # Front split 0.2 and rear split 0.2 as in a gallop, but the rear pair (0.05, 0.25) lands with the
    # front pair (0, 0.2): pair midpoints 0.1 and 0.15 are 0.05 < 0.2 apart -> irregular.
    stats = gait_stats(pattern((0, 4, 1, 5), 6, 20), DT_S)
    assert stats.phase_offsets == pytest.approx((0.0, 0.2, 0.05, 0.25), abs=1e-9)
    assert stats.label == "irregular"


def test_feet_at_different_frequencies_are_irregular() -> None:
    # Front feet trot at 2.5 Hz, rear feet at 2 Hz: not one periodic pattern.
    front = pattern((0, 10, 0, 0), 12, 20)
    rear = pattern((0, 0, 12, 0), 12, 25)
    contacts = np.concatenate([front[:, :2], rear[:, 2:]], axis=1)
    stats = gait_stats(contacts, DT_S)
    assert stats.label == "irregular"
    assert stats.foot_stride_hz == pytest.approx((2.5, 2.5, 2.0, 2.0), rel=1e-12)


def test_foot_skipping_every_other_stride_is_irregular() -> None:
    # RR lands only every second stride (40 frames, 1.25 Hz), always in phase with FL: its coherence is 1
    # and its phase fits the trot template, but a 50 % frequency mismatch is no trot.
    contacts = pattern(*PATTERNS["trot"][:3])
    contacts[:, RR] = pattern((0, 0, 0, 0), 32, 40)[:, RR]
    stats = gait_stats(contacts, DT_S)
    assert stats.foot_stride_hz[RR] == pytest.approx(1.25, rel=1e-12)
    assert stats.phase_coherence[RR] == pytest.approx(1.0, abs=1e-12)
    assert stats.label == "irregular"


@pytest.mark.parametrize("always", [True, False], ids=["always_stance", "never_contact"])
def test_missing_rear_foot(always: bool) -> None:
    contacts = pattern(*PATTERNS["trot"][:3])
    contacts[:, RR] = always
    stats = gait_stats(flicker(contacts, rate=0.02, seed=3), DT_S)
    # A three-legged pattern is no quadrupedal gait; stride frequency still comes from the other feet.
    assert stats.label == "irregular"
    assert stats.stride_hz == pytest.approx(2.5, rel=0.01)
    assert math.isnan(stats.foot_stride_hz[RR])
    assert stats.duty_factors[RR] == pytest.approx(1.0 if always else 0.0, abs=1 / T_FRAMES)
    assert stats.duty_factors[:3] == pytest.approx((0.6,) * 3, abs=0.02)
    # Phases of the stepping feet are still measured.
    assert stats.phase_offsets[:3] == pytest.approx((0.0, 0.5, 0.5), abs=0.03)


def test_missing_reference_foot() -> None:
    contacts = pattern(*PATTERNS["trot"][:3])
    contacts[:, FL] = True
    stats = gait_stats(contacts, DT_S)
    assert stats.label == "irregular"
    assert stats.stride_hz == pytest.approx(2.5, rel=1e-12)
    assert all(math.isnan(p) for p in stats.phase_offsets)
    assert stats.n_ref_strides == 0


@pytest.mark.parametrize("stride_hz", [1.6, 2.2, 3.4])
def test_trot_at_other_stride_frequencies(stride_hz: float) -> None:
    # Periods of 31.25, 22.7 and 14.7 frames: touch-downs jitter by a frame, the mean interval does not.
    stats = gait_stats(pattern_hz((0.0, 0.5, 0.5, 0.0), 0.55, stride_hz, 8.0), DT_S)
    assert stats.label == "trot"
    assert stats.stride_hz == pytest.approx(stride_hz, rel=0.01)
    assert stats.mean_duty == pytest.approx(0.55, abs=0.02)


def test_circular_mean_across_the_wrap() -> None:
    # Pronk at 25-frame strides where RR lands one frame late on odd strides and one frame early on even
    # ones: samples 1/25 = 0.04 and 24/25 = 0.96, seven of each inside FL strides [25, 375). The circular
    # mean is 0 with coherence cos(2 pi 0.04); an arithmetic mean would say 0.5 (a pace/trot offset).
    contacts = np.zeros((T_FRAMES, 4), dtype=bool)
    for k in range(1, 16):
        for foot in range(3):
            contacts[25 * k : 25 * k + 10, foot] = True
        start = 25 * k + (1 if k % 2 else -1)
        contacts[start : start + 10, RR] = True
    stats = gait_stats(contacts, DT_S)
    assert stats.label == "pronk"
    assert circ_dist(stats.phase_offsets[RR], 0.0) < 1e-9
    assert stats.phase_coherence[RR] == pytest.approx(math.cos(2 * math.pi * 0.04), abs=1e-12)


def test_multi_env_pools_envs() -> None:
    # Two envs trotting with different start phases: same gait, pooled duty still exactly 0.6.
    env_a = pattern((0, 10, 10, 0), 12, 20)
    env_b = pattern((7, 17, 17, 7), 12, 20)
    stats = gait_stats(np.stack([env_a, env_b]), DT_S)
    assert stats.label == "trot"
    assert stats.duty_factors == pytest.approx((0.6,) * 4, abs=1e-12)
    assert stats.phase_offsets == pytest.approx((0.0, 0.5, 0.5, 0.0), abs=1e-9)
    # FL touch-downs: env a at 20..380 (19), env b at 7..387 (20): 18 + 19 complete strides.
    assert stats.n_ref_strides == 37


def test_phase_tolerance_is_used() -> None:
    # Gallop with splits 3/20 = 0.15: > 0.1 default tolerance -> gallop; with tolerance 0.22 the
    # pairs count as in phase (max deviation 0.15 from (0, 0, .5, .5)) -> bound.
    contacts = pattern((0, 3, 10, 13), 6, 20)
    assert gait_stats(contacts, DT_S).label == "gallop"
    loose = gait_stats(contacts, DT_S, phase_tol=0.22)
    assert loose.label == "bound"
    assert loose.phase_tol == 0.22
    with pytest.raises(ValueError, match="phase_tol"):
        gait_stats(contacts, DT_S, phase_tol=0.3)


def test_touchdown_frames() -> None:
    c = np.array([0, 1, 1, 0, 0, 1, 0], dtype=bool)
    assert touchdown_frames(c).tolist() == [1, 5]
    # Frame 0 in stance is not a touch-down: when the foot landed is unknown.
    assert touchdown_frames(np.array([1, 1, 0, 1], dtype=bool)).tolist() == [3]


def test_clean_contacts_removes_short_interior_runs() -> None:
    # dt 0.02 s, 0.06 s -> runs under 3 frames are flicker: the lone swing frame at 4 and the lone
    # stance frame at 12 go; the truncated first run (1 frame) is kept.
    foot = np.array([0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0], dtype=bool)
    expected = np.array([0, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0], dtype=bool)
    contacts = np.repeat(foot[:, None], 4, axis=1)
    assert np.array_equal(clean_contacts(contacts, DT_S)[:, 0], expected)


def test_clean_contacts_undoes_flicker_away_from_edges() -> None:
    clean = pattern(*PATTERNS["trot"][:3])
    noisy = flicker(clean, rate=0.03, seed=4)
    residual = clean_contacts(noisy, DT_S) != clean
    # A flip within 2 frames of a true phase edge is indistinguishable from a shifted edge, and the
    # first and last frames are kept by design; every other flip must be undone.
    frames = np.arange(T_FRAMES)
    for foot in range(4):
        edges = np.flatnonzero(np.diff(clean[:, foot].astype(int))) + 0.5
        near_edge = np.min(np.abs(frames[:, None] - edges[None, :]), axis=1) <= 2.5
        excusable = near_edge | (frames == 0) | (frames == T_FRAMES - 1)
        assert not np.any(residual[:, foot] & ~excusable)
    assert np.mean(residual) < 0.5 * np.mean(noisy != clean)


def test_labels_are_known() -> None:
    assert set(PATTERNS) | {"stand", "irregular"} == set(GAIT_LABELS)


def test_rejects_wrong_feet_count() -> None:
    with pytest.raises(ValueError, match="4 feet"):
        gait_stats(np.ones((10, 3), dtype=bool), DT_S)
