"""results.json round trip and the HTML report for a tiny synthetic two-policy study."""

from __future__ import annotations

import base64
import json
import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from aerloco.analysis.report import (
    SpeedResult,
    load_results,
    save_results,
    speed_result_from_rollout,
    write_report,
)

DT_S = 0.02
MASS_KG = 15.0
T_FRAMES = 200  # 4 s
TROT = ((0, 10, 10, 0), 12, 20)  # 2.5 Hz, duty 0.6
WALK = ((0, 20, 30, 10), 30, 40)  # 1.25 Hz, duty 0.75


def pattern(offsets: tuple[int, ...], stance: int, period: int) -> np.ndarray:
    k = np.arange(T_FRAMES)[:, None]
    return (k - np.asarray(offsets)[None, :]) % period < stance


def rollout(
    gait: tuple | None, vx_mps: float, power_w: float, command_vx: float, joints: bool = False
) -> SpeedResult:
    contacts = np.ones((T_FRAMES, 4), dtype=bool) if gait is None else pattern(*gait)
    # Three joints at constant |qdot| 1, -2, 0.5 rad/s and |tau| 5, 1, -3 N m: p99 = the constants.
    qd, tau = np.array([1.0, -2.0, 0.5]), np.array([5.0, 1.0, -3.0])
    return speed_result_from_rollout(
        contacts,
        np.full(T_FRAMES, vx_mps),
        np.full(T_FRAMES, power_w),
        MASS_KG,
        command_vx,
        fell=False,
        dt=DT_S,
        joint_vel=np.tile(qd, (T_FRAMES, 1)) if joints else None,
        joint_torque=np.tile(tau, (T_FRAMES, 1)) if joints else None,
        joint_leg=np.array([0, 1, 2]) if joints else None,  # one joint on each of FL, FR, RL
        # The second joint on its high stop for the first quarter of the frames: 25 % of the time.
        joint_pos=np.where(np.arange(T_FRAMES)[:, None] < T_FRAMES // 4, [0.0, 1.0, 0.0], 0.0)
        if joints
        else None,
        joint_stops_rad=np.array([[-1.0, 1.0]] * 3) if joints else None,
    )


@pytest.fixture(scope="module")
def study() -> dict[str, list[SpeedResult]]:
    return {
        # CoT at 0.5 m/s, 73.575 W: 73.575 / (15 * 9.81 * 0.5) = 1.000; at 1.0 m/s, 294.3 W: 2.000.
        "aer": [
            rollout(None, 0.0, 40.0, 0.0),
            rollout(WALK, 0.5, 73.575, 0.5),
            rollout(TROT, 1.0, 294.3, 1.0, joints=True),
        ],
        "baseline": [rollout(TROT, 0.45, 147.15, 0.5), rollout(TROT, 0.9, 264.87, 1.0)],
    }


def test_speed_result_from_rollout_values(study: dict[str, list[SpeedResult]]) -> None:
    stand, walk, trot = study["aer"]
    assert math.isnan(stand.cot) and stand.gait.label == "stand"
    assert walk.gait.label == "walk" and walk.cot == pytest.approx(1.0, rel=1e-12)
    assert trot.gait.label == "trot" and trot.cot == pytest.approx(2.0, rel=1e-12)
    assert trot.gait.stride_hz == pytest.approx(2.5, rel=1e-12)
    # baseline at 0.5: |0.45 - 0.5| = 0.05 m/s; 147.15 / (15 * 9.81 * 0.45) = 2.2222
    base = study["baseline"][0]
    assert base.tracking_error == pytest.approx(0.05, rel=1e-9)
    assert base.cot == pytest.approx(147.15 / (MASS_KG * 9.81 * 0.45), rel=1e-12)


def test_speed_result_drops_fallen_envs_and_warmup() -> None:
    # Env 0 stands still for a 0.8 s (40-frame) warm-up, then trots; env 1 fell (lying, all feet down).
    contacts = np.stack([pattern(*TROT), np.ones((T_FRAMES, 4), dtype=bool)])
    contacts[0, :40] = True
    vel = np.full((2, T_FRAMES), 1.0)
    vel[:, :40] = 0.0
    power = np.full((2, T_FRAMES), 294.3)
    r = speed_result_from_rollout(
        contacts, vel, power, MASS_KG, 1.0, fell=[False, True], dt=DT_S, warmup_s=0.8
    )
    assert r.survival == 0.5
    assert r.measured_vx == pytest.approx(1.0, rel=1e-12)
    assert r.cot == pytest.approx(2.0, rel=1e-12)
    assert r.gait.label == "trot"
    # Frames 40..199 of env 0 alone are 8 whole strides: duty exactly 0.6. Keeping the warm-up would
    # give (0.6 * 160 + 40) / 200 = 0.68; pooling the fallen all-stance env would give 0.8.
    assert r.gait.mean_duty == pytest.approx(0.6, abs=1e-12)
    assert math.isnan(r.energy_reward_mean)  # not given
    # R_en per step: 0.1 in the warm-up, 0.5 after it in env 0, 0.9 in the fallen env 1: only 0.5 counts.
    r_en = np.full((2, T_FRAMES), 0.9)
    r_en[0] = 0.5
    r_en[0, :40] = 0.1
    with_r_en = speed_result_from_rollout(
        contacts, vel, power, MASS_KG, 1.0, fell=[False, True], dt=DT_S, warmup_s=0.8, energy_reward=r_en
    )
    assert with_r_en.energy_reward_mean == pytest.approx(0.5, abs=1e-12)
    # The step reward the same way, then per second: 0.03 per step at DT_S after the warm-up.
    step = r_en * 0.06
    scored = speed_result_from_rollout(
        contacts, vel, power, MASS_KG, 1.0, fell=[False, True], dt=DT_S, warmup_s=0.8, reward=step
    )
    assert scored.reward_per_s == pytest.approx(0.03 / DT_S, rel=1e-12)
    assert scored.reward_terms_per_s == {}  # not given
    # Each term's share the same way: 0.03 and -0.01 per step after the warm-up in env 0.
    terms = {"track_lin_vel_xy_exp": step, "joint_torques_l2": -step / 3}
    split = speed_result_from_rollout(
        contacts, vel, power, MASS_KG, 1.0, fell=[False, True], dt=DT_S, warmup_s=0.8, reward_terms=terms
    )
    assert split.reward_terms_per_s == pytest.approx(
        {"track_lin_vel_xy_exp": 0.03 / DT_S, "joint_torques_l2": -0.01 / DT_S}, rel=1e-12
    )
    with pytest.raises(ValueError, match="warmup_s"):
        speed_result_from_rollout(contacts, vel, power, MASS_KG, 1.0, fell=False, dt=DT_S, warmup_s=4.0)
    assert r.joint_speed_p99_radps == r.joint_torque_p99_nm == ()  # not given


def test_joint_percentiles_keep_the_steady_gait_of_standing_envs() -> None:
    # As above: 40 warm-up frames, env 1 fell. Joint 0 alternates +-3 rad/s; joint 1 is 0 except 100 in
    # the warm-up and in the fallen env; joint 2 is 1 with one spike of 1000 in the 160 kept frames.
    contacts = np.stack([pattern(*TROT)] * 2)
    vel = np.full((2, T_FRAMES), 1.0)
    qd = np.zeros((2, T_FRAMES, 3))
    qd[0, :, 0] = np.where(np.arange(T_FRAMES) % 2 == 0, 3.0, -3.0)
    qd[0, :40, 1] = qd[1, :, 1] = 100.0
    qd[0, :, 2] = 1.0
    qd[0, 120, 2] = 1000.0
    r = speed_result_from_rollout(
        contacts,
        vel,
        vel,
        MASS_KG,
        1.0,
        fell=[False, True],
        dt=DT_S,
        warmup_s=0.8,
        joint_vel=qd,
        joint_torque=-2.0 * qd,
    )
    # p99 of 160 sorted values interpolates between ranks 157 and 158 (0.99 * 159 = 157.41): both are
    # 1.0 for joint 2, below its single spike at rank 159.
    assert r.joint_speed_p99_radps == pytest.approx((3.0, 0.0, 1.0), abs=1e-12)
    assert r.joint_torque_p99_nm == pytest.approx((6.0, 0.0, 2.0), abs=1e-12)
    # tau = -2 qdot: per kept frame 36 + 0 + 4, and 4e6 instead of 4 in the spike frame, over 160 frames
    assert r.torque_sq_sum_nm2 == pytest.approx(40.0 + (4e6 - 4.0) / 160)


def test_swing_power_share_follows_each_joints_own_foot() -> None:
    # Go1's order: its joints start with FR, its feet with FL. Every joint spends 1 W while its own foot
    # is up and 3 W while it stands; TROT keeps each foot up 8 of 20 frames (10 whole periods here), so
    # the swing share is 0.4 * 1 / (0.4 * 1 + 0.6 * 3) = 2 / 11. Reading the feet in joint order (FL's
    # joints against FR's contacts, half a period apart) would give another share.
    contacts = pattern(*TROT)
    joint_leg = np.array([1, 1, 1, 0, 0, 0, 3, 3, 3, 2, 2, 2])
    power = np.where(contacts[:, joint_leg], 3.0, 1.0)  # [T, 12]
    qd = np.where(np.arange(12) % 2 == 0, 1.0, -1.0) * np.ones_like(power)
    kwargs = dict(fell=False, dt=DT_S, joint_vel=qd, joint_torque=power * np.sign(qd))
    vel = np.full(T_FRAMES, 1.0)
    r = speed_result_from_rollout(contacts, vel, vel, MASS_KG, 1.0, **kwargs, joint_leg=joint_leg)
    assert r.swing_power_share == pytest.approx(2.0 / 11.0, abs=1e-12)
    in_joint_order = speed_result_from_rollout(
        contacts, vel, vel, MASS_KG, 1.0, **kwargs, joint_leg=np.arange(12) // 3
    )
    assert in_joint_order.swing_power_share != pytest.approx(2.0 / 11.0)
    assert math.isnan(speed_result_from_rollout(contacts, vel, vel, MASS_KG, 1.0, **kwargs).swing_power_share)


def test_joint_stop_fraction_counts_steps_at_or_past_either_stop() -> None:
    # Two joints, stops at [-1, 1] and [-2.5, -0.8] rad, 200 frames of which the 1 s warm-up drops 50.
    # Joint 0 sits at 0 but for frames 100-129 at exactly the high stop (1.0) and 130-144 past the
    # low one (-1.001): 45 of the 150 kept frames, 0.3. Joint 1 stays 1e-3 rad inside its high stop
    # (-0.801) except frames 0-79, which press past it (-0.79): only frames 50-79 are kept, 30 / 150 = 0.2.
    q = np.zeros((T_FRAMES, 2))
    q[:, 1] = -0.801
    q[100:130, 0], q[130:145, 0], q[:80, 1] = 1.0, -1.001, -0.79
    stops = np.array([[-1.0, 1.0], [-2.5, -0.8]])
    contacts, vel = np.ones((T_FRAMES, 4), dtype=bool), np.full(T_FRAMES, 1.0)
    kwargs = dict(fell=False, dt=DT_S, warmup_s=1.0, joint_pos=q)
    r = speed_result_from_rollout(contacts, vel, vel, MASS_KG, 1.0, **kwargs, joint_stops_rad=stops)
    assert r.joint_stop_fraction == pytest.approx((0.3, 0.2), abs=1e-12)
    # Without the stops (ranges off, or not recorded) there is nothing to report.
    assert speed_result_from_rollout(contacts, vel, vel, MASS_KG, 1.0, **kwargs).joint_stop_fraction == ()


def test_results_json_round_trip(tmp_path: Path, study: dict[str, list[SpeedResult]]) -> None:
    meta = {"checkpoint": "runs/aer/ckpt_100", "seed": np.int64(3), "lambda": np.float32(0.5)}
    path = save_results(tmp_path / "sub" / "results.json", "aer", study["aer"], meta)
    text = path.read_text()
    # Strict JSON: nan (stand CoT, stand phases) is null, never the non-standard NaN token.
    doc = json.loads(text, parse_constant=lambda token: pytest.fail(f"non-strict JSON token {token}"))
    assert set(doc) == {"policy", "meta", "speeds"}
    assert doc["policy"] == "aer" and doc["meta"]["seed"] == 3 and len(doc["speeds"]) == 3
    assert doc["speeds"][0]["cot"] is None
    assert doc["speeds"][2]["gait"]["label"] == "trot"
    loaded = load_results(path)
    assert loaded.policy == "aer"
    assert loaded.meta == {"checkpoint": "runs/aer/ckpt_100", "seed": 3, "lambda": 0.5}
    assert len(loaded.speeds) == 3
    for got, want in zip(loaded.speeds, study["aer"], strict=True):
        assert isinstance(got, SpeedResult)
        np.testing.assert_equal(got.to_dict(), want.to_dict())  # nan == nan here
    assert math.isnan(loaded.speeds[0].cot)
    assert loaded.speeds[2].joint_speed_p99_radps == (1.0, 2.0, 0.5)
    # Results written before the joint statistics read back with none.
    old = {k: v for k, v in doc["speeds"][2].items() if not k.startswith("joint_")}
    assert SpeedResult.from_dict(old).joint_torque_p99_nm == ()
    del old["torque_sq_sum_nm2"], old["swing_power_share"]
    assert math.isnan(SpeedResult.from_dict(old).torque_sq_sum_nm2)
    assert math.isnan(SpeedResult.from_dict(old).swing_power_share)


def test_load_results_rejects_other_json(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text('{"rows": []}')
    with pytest.raises(ValueError, match="not a results file"):
        load_results(path)


class _Tables(HTMLParser):
    """Collects table cell text per table, and img src attributes."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.images: list[str] = []
        self.headings: list[str] = []
        self._in_cell = self._in_h2 = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.tables[-1][-1].append("")
            self._in_cell = True
        elif tag == "img":
            self.images.append(dict(attrs)["src"] or "")
        elif tag == "h2":
            self.headings.append("")
            self._in_h2 = True

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th"):
            self._in_cell = False
        elif tag == "h2":
            self._in_h2 = False

    def handle_data(self, data: str) -> None:
        if self._in_cell:
            self.tables[-1][-1][-1] += data
        elif self._in_h2:
            self.headings[-1] += data


def test_write_report(tmp_path: Path, study: dict[str, list[SpeedResult]]) -> None:
    metrics = [
        {"env_steps": 1000 * i, "mean_reward": float(i), "action_std": 1.0 / (i + 1)} for i in range(5)
    ]
    report = write_report(tmp_path / "out", study, "AER <study>", training_metrics={"aer": metrics})
    assert report == tmp_path / "out" / "report.html"
    text = report.read_text()
    assert "<title>AER &lt;study&gt;</title>" in text
    parsed = _Tables()
    parsed.feed(text)
    # cot_vs_speed, gait_map, training curves of "aer": embedded PNGs, no external file references.
    assert len(parsed.images) == 3
    for src in parsed.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]).startswith(b"\x89PNG\r\n\x1a\n")
    assert parsed.headings == ["aer", "baseline"]
    aer, baseline = parsed.tables
    assert len(aer) == 1 + 3 and len(baseline) == 1 + 2
    assert aer[0][0].startswith("cmd v") and aer[0][-1].startswith("on a joint stop")
    # cmd, measured, tracking error, survival, power, CoT, gait, mean duty, stride Hz, flight %, phases,
    # the largest joint speed and torque and the swing power share (not recorded but in the trot row: 2
    # rad/s, 5 N m, and 40 %: each of the three joints' feet is up 8 of 20 frames at constant power), and
    # the time on a stop of the joint most on one (25 %, the trot row's second joint).
    # No row flies: the walk keeps 3 feet down, the trot's pairs swing in turn (8 of 20 frames each).
    stand = ["0.00", "0.000", "0.000", "100%", "40.0", "n/a", "stand", "1.00", "0.00", "0", "n/a", "n/a"]
    assert aer[1] == [*stand, "n/a", "n/a", "n/a"]
    walk = ["0.50", "0.500", "0.000", "100%", "73.6", "1.000", "walk", "0.75", "1.25", "0", "0.50 0.75 0.25"]
    assert aer[2] == [*walk, "n/a", "n/a", "n/a", "n/a"]
    trot = ["1.00", "1.000", "0.000", "100%", "294.3", "2.000", "trot", "0.60", "2.50", "0", "0.50 0.50 0.00"]
    assert aer[3] == [*trot, "2.0", "5.0", "40", "25"]
    # 264.87 / (15 * 9.81 * 0.9) = 2.000; |0.9 - 1.0| = 0.1
    assert baseline[2] == [
        "1.00",
        "0.900",
        "0.100",
        "100%",
        "264.9",
        "2.000",
        *trot[6:],
        "n/a",
        "n/a",
        "n/a",
        "n/a",
    ]
    for png in ("cot_vs_speed.png", "gait_map.png", "training_aer.png"):
        assert (tmp_path / "out" / png).stat().st_size > 1000


def test_phase_text(study: dict[str, list[SpeedResult]]) -> None:
    from aerloco.analysis.report import phase_text

    stand, walk, trot = study["aer"]
    assert phase_text(stand) == "n/a"
    # TROT touches down FR and RL 10 of 20 frames after FL, RR with it: 0.5 0.5 0.
    assert phase_text(trot) == "0.50 0.50 0.00"
    # WALK (period 40): FR at 20, RL at 30, RR at 10 frames: 0.5 0.75 0.25.
    assert phase_text(walk) == "0.50 0.75 0.25"
