"""Reward terms against hand computations, the energy clipping, and the AER composition."""

import jax.numpy as jnp
import numpy as np
import pytest

from aerloco.rewards import TERMS, RewardInputs, aer_combine, combine, energy_reward, split_terms
from aerloco.rewards.compose import RewardConfig, reward_and_terms
from aerloco.rewards.presets import aer_paper, aer_seed, velocity


def inputs(**overrides) -> RewardInputs:
    j = 2  # two joints keep the hand arithmetic short; the last two feet swing still and add nothing
    base = dict(
        base_lin_vel_b=np.array([1.0, 0.2, 0.1]),
        base_ang_vel_b=np.array([0.3, -0.4, 0.5]),
        projected_gravity=np.array([0.1, -0.2, -0.97]),
        command=np.array([1.5, 0.0, 0.0]),
        joint_pos=np.array([0.5, -2.0]),
        joint_vel=np.array([2.0, -3.0]),
        joint_vel_prev=np.array([1.0, -1.0]),
        joint_torque=np.array([4.0, 5.0]),
        joint_pos_limits=np.array([[-1.0, 0.4], [-1.9, 0.0]]),
        action=np.array([0.2, -0.4]),
        last_action=np.array([0.1, 0.0]),
        last_last_action=np.array([0.0, 0.1]),
        foot_contact=np.array([1.0, 0.0, 0.0, 0.0]),
        foot_first_contact=np.array([1.0, 0.0, 0.0, 0.0]),
        foot_air_time_s=np.array([0.7, 0.3, 0.0, 0.0]),
        foot_vel_xy=np.array([[0.3, 0.4], [2.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
        undesired_contacts=np.array(2.0),
        step_count=np.array(5),
        energy_power_prev_w=np.array(0.0),
        dt_s=0.02,
        action_scale_rad=0.25,
    )
    assert len(base["joint_pos"]) == j
    return RewardInputs(**(base | overrides))


# Each expected value is worked out by hand from `inputs()` above.
CASES = {
    "track_lin_vel_xy_exp": np.exp(-((1.5 - 1.0) ** 2 + 0.2**2) / 0.25),  # err^2 = 0.29
    "track_ang_vel_z_exp": np.exp(-(0.5**2) / 0.25),
    # power = |4*2| + |5*-3| = 23 W; scale = 1000 * max(1.0, .2) + 500 * max(0.5, .2) = 1250
    "energy_adaptive": np.exp(-23.0 / 1250.0),
    # alpha = 0.3295 / max(1.5, 0.1) + 0.6791 = 0.89877 at the 1.5 m/s command; the same 23 W over 300 W
    "energy_command_weighted": (0.3295 / 1.5 + 0.6791) * np.exp(-23.0 / 300.0),
    "mech_power_l1": 23.0,
    "lin_vel_z_l2": 0.01,
    "ang_vel_xy_l2": 0.09 + 0.16,
    "flat_orientation_l2": 0.01 + 0.04,
    "joint_torques_l2": 16.0 + 25.0,
    "joint_vel_l2": 4.0 + 9.0,
    "joint_acc_l2": (1.0 / 0.02) ** 2 + (2.0 / 0.02) ** 2,  # 2500 + 10000
    "action_rate_l2": 0.01 + 0.16,
    "action_smoothness_1_l2": 0.25**2 * (0.01 + 0.16),
    # a - 2 a' + a'' = (0.2 - 0.2 + 0, -0.4 - 0 + 0.1) = (0, -0.3)
    "action_smoothness_2_l2": 0.25**2 * 0.09,
    "feet_slip_l2": 1.0 * (0.09 + 0.16),  # only the first foot is in stance
    # joint 0 is 0.1 above 0.4; joint 1 is 0.1 below -1.9
    "dof_pos_limits_l1": 0.2,
    "undesired_contacts_count": 2.0,
    "feet_air_time_sum": 0.7 - 0.5,  # only foot 0 touched down; |v_cmd| = 1.5 > 0.1
    "stance_feet_ge3_indicator": 0.0,  # one foot of four in stance
    # Only FL in stance: each pairing has one pair that differs (FL-RR, FL-RL, FL-FR) and one that
    # agrees, so all three means are (1 + 0) / 2.
    "four_beat_asynchrony": 0.5,
}


def test_every_term_has_a_hand_case():
    assert sorted(CASES) == sorted(TERMS)


@pytest.mark.parametrize("name", sorted(CASES))
def test_term_matches_hand_value(name):
    assert float(TERMS[name](inputs())) == pytest.approx(CASES[name], rel=1e-6)


@pytest.mark.parametrize("name", sorted(CASES))
def test_term_is_the_same_on_jax_arrays_and_in_batches(name):
    x = inputs()
    batched = RewardInputs(*[v if isinstance(v, float) else jnp.stack([jnp.asarray(v)] * 3) for v in x])
    out = np.asarray(TERMS[name](batched))
    assert out.shape == (3,)
    np.testing.assert_allclose(out, CASES[name], rtol=1e-5)


@pytest.mark.parametrize(
    "contact, expected",
    [([1, 1, 1, 0], 1.0), ([1, 1, 1, 1], 1.0), ([1, 0, 0, 1], 0.0), ([0, 0, 0, 0], 0.0)],
)
def test_three_foot_support_counts_stance_feet(contact, expected):
    assert TERMS["stance_feet_ge3_indicator"](inputs(foot_contact=np.array(contact, float))) == expected


# Contacts of FL, FR, RL, RR. Mismatch of the diagonal (FL-RR, FR-RL), lateral (FL-RL, FR-RR) and
# front/rear (FL-FR, RL-RR) pairs, each the mean of its two pairs; the term is the smallest of the three.
@pytest.mark.parametrize(
    "contact, expected",
    [
        ([1, 0, 0, 1], 0.0),  # trot: diagonals in phase (0), lateral 1, front/rear 1
        ([1, 0, 1, 0], 0.0),  # pace: lateral pairs in phase
        ([1, 1, 0, 0], 0.0),  # bound: front pair and rear pair in phase
        ([1, 1, 1, 1], 0.0),  # stand
        ([0, 1, 1, 1], 0.5),  # walk, FL swinging: one pair of each pairing differs
        ([1, 0, 1, 1], 0.5),
        ([0, 1, 1, 0], 0.0),  # FL and RR up: the diagonal pairing agrees (a trot's support)
        ([0, 1, 0, 1], 0.0),  # FL and RL up: the lateral pairing agrees (a pace's support)
    ],
)
def test_four_beat_asynchrony_is_zero_for_two_beat_supports_and_half_for_one_foot_up(contact, expected):
    assert TERMS["four_beat_asynchrony"](inputs(foot_contact=np.array(contact, float))) == expected


def test_smoothness_terms_weigh_each_joint_by_its_action_scale():
    # A half-scale first joint: (0.125 x 0.1)^2 + (0.25 x 0.4)^2 and (0.125 x 0.0)^2 + (0.25 x 0.3)^2.
    x = inputs(action_scale_rad=np.array([0.125, 0.25]))
    assert TERMS["action_smoothness_1_l2"](x) == pytest.approx(0.125**2 * 0.01 + 0.25**2 * 0.16)
    assert TERMS["action_smoothness_2_l2"](x) == pytest.approx(0.25**2 * 0.09)


def test_smoothness_terms_are_off_right_after_reset():
    assert TERMS["action_smoothness_1_l2"](inputs(step_count=np.array(0))) == 0.0
    assert TERMS["action_smoothness_2_l2"](inputs(step_count=np.array(1))) == 0.0


def test_energy_reward_clips_slow_speeds():
    vel, tau = np.array([[1.0, 1.0]]), np.array([[100.0, 100.0]])  # 200 W
    # |v_x| = 0.05 and |w_z| = 0 are raised to 0.2: scale = 1000*0.2 + 500*0.2 = 300
    slow = energy_reward(vel, tau, np.array([0.05]), np.array([0.0]))
    np.testing.assert_allclose(slow, np.exp(-200.0 / 300.0))
    # a negative v_x counts by its magnitude: scale = 1000*2 + 500*0.2 = 2100
    fast = energy_reward(vel, tau, np.array([-2.0]), np.array([0.1]))
    np.testing.assert_allclose(fast, np.exp(-200.0 / 2100.0))
    assert isinstance(slow, np.ndarray)
    custom = energy_reward(
        vel, tau, np.array([0.0]), np.array([0.0]), sigma_lin=1.0, sigma_ang=1.0, clip_lin=1.0, clip_ang=1.0
    )
    np.testing.assert_allclose(custom, np.exp(-200.0 / 2.0))


def test_joule_loss_charges_a_joint_that_holds_torque_without_moving():
    vel, tau = np.array([[0.0, 2.0]]), np.array([[10.0, -5.0]])  # |tau qdot| = 0 + 10 W
    # k = 0.5 W per (N m)^2: copper loss 0.5 * (100 + 25) = 62.5 W, so P = 72.5 W; at v_x 1, w_z 0 the
    # scale is 1000*1 + 500*0.2 = 1100 W.
    held = energy_reward(vel, tau, np.array([1.0]), np.array([0.0]), joule_w_per_nm2=0.5)
    np.testing.assert_allclose(held, np.exp(-72.5 / 1100.0))
    mechanical_only = energy_reward(vel, tau, np.array([1.0]), np.array([0.0]))
    np.testing.assert_allclose(mechanical_only, np.exp(-10.0 / 1100.0))
    # The config field reaches the term: inputs() has 23 W over the 1250 W scale and torques [4, 5] N m,
    # sum tau^2 = 41, so k = 0.1 adds 4.1 W.
    cfg = RewardConfig(weights={"energy_adaptive": 1.0}, energy_joule_w_per_nm2=0.1)
    _, terms = reward_and_terms(cfg.params(), inputs(), 0.02)
    assert float(terms["energy_adaptive"]) == pytest.approx(0.02 * np.exp(-27.1 / 1250.0), rel=1e-6)


def test_energy_power_filter_blends_the_last_charged_power():
    from aerloco.rewards.terms import energy_power

    half = 0.02 / np.log(2)  # keep = exp(-0.02 / half) = 0.5
    # inputs(): this step's power is 23 W (k = 0); the last step charged 100 W.
    x = inputs(energy_power_prev_w=np.array(100.0))
    assert float(energy_power(x, power_filter_s=half)) == pytest.approx(61.5)
    assert float(energy_power(x)) == pytest.approx(23.0)  # no filter: this step's own
    # Before an episode's first charge the memory is negative: that step charges its own, whatever the
    # step count (a batch started at random episode progress).
    fresh = x._replace(energy_power_prev_w=np.array(-1.0))
    assert float(energy_power(fresh, power_filter_s=half)) == pytest.approx(23.0)
    # Without a filter a non-finite memory cannot leak in.
    assert float(energy_power(inputs(energy_power_prev_w=np.array(np.inf)))) == pytest.approx(23.0)


def test_rollout_low_pass_is_the_env_filter_over_an_episode():
    from aerloco.analysis.rollout import _low_pass

    x = np.array([[4.0, 8.0], [0.0, 0.0], [0.0, 2.0]])  # [T=3, N=2]
    np.testing.assert_allclose(_low_pass(x, 0.02, 0.02 / np.log(2)), [[4.0, 8.0], [2.0, 4.0], [1.0, 3.0]])
    assert _low_pass(x, 0.02, 0.0) is x


def test_negative_energy_constants_are_refused():
    with pytest.raises(ValueError, match="energy_power_filter_s must be >= 0, got -1"):
        RewardConfig(energy_power_filter_s=-1.0)


def test_energy_reward_of_power_is_the_same_term():
    from aerloco.rewards.terms import energy_reward_of_power

    # 200 W at v_x 1 m/s, w_z 0.5 rad/s: scale = 1000*1 + 500*0.5 = 1250.
    np.testing.assert_allclose(energy_reward_of_power(200.0, 1.0, -0.5), np.exp(-200.0 / 1250.0))
    vel, tau = np.array([[1.0, 1.0]]), np.array([[100.0, 100.0]])
    same = energy_reward(vel, tau, np.array([1.0]), np.array([-0.5]))
    np.testing.assert_allclose(energy_reward_of_power(np.array([200.0]), 1.0, -0.5), same)


def test_command_weighted_energy_clips_the_command_and_reads_its_config():
    standing = inputs(command=np.array([0.0, 0.3, 0.0]))
    # alpha = 0.3295 / 0.1 + 0.6791 = 3.9741 for a zero forward command, whatever v_y asks
    assert float(TERMS["energy_command_weighted"](standing)) == pytest.approx(3.9741 * np.exp(-23.0 / 300.0))
    cfg = RewardConfig(
        weights={"energy_command_weighted": 1.0},
        energy_fixed_sigma_w=23.0,
        energy_alpha_slope_mps=1.0,
        energy_alpha_offset=0.5,
        energy_alpha_clip_mps=2.0,
    )
    _, terms = reward_and_terms(cfg.params(), inputs(), 0.02)
    # alpha = 1 / max(1.5, 2) + 0.5 = 1.0; exp(-23 / 23); times dt 0.02
    assert float(terms["energy_command_weighted"]) == pytest.approx(0.02 * np.exp(-1.0), rel=1e-6)


def test_aer_combine():
    np.testing.assert_allclose(aer_combine(np.array([2.0]), np.array([-0.1]), 0.2), 2.0 * np.exp(-0.5))
    assert float(aer_combine(jnp.array(3.0), jnp.array(0.0), 0.2)) == 3.0


def test_seed_split_puts_tracking_and_energy_positive_and_all_else_in_the_exponent():
    positive, negative = split_terms(aer_seed().weights)
    assert sorted(positive) == ["energy_adaptive", "track_ang_vel_z_exp", "track_lin_vel_xy_exp"]
    assert len(negative) == 10 and not set(positive) & set(negative)


def test_aer_step_reward_formula():
    cfg = aer_seed()
    x = inputs()
    reward, contributions = reward_and_terms(cfg.params(), x, dt_s=0.02)
    pos = (
        3.0 * CASES["track_lin_vel_xy_exp"]
        + 1.5 * CASES["track_ang_vel_z_exp"]
        + 0.5 * CASES["energy_adaptive"]
    )
    neg = sum(w * CASES[n] for n, w in cfg.weights.items() if w < 0)
    # The exponent takes the dt-scaled penalty sum (Isaac Lab's reward manager scales every term by dt):
    # exp(0.02 * neg / 0.2) = exp(neg / 10), not exp(neg / 0.2).
    assert float(reward) == pytest.approx(0.02 * pos * np.exp(0.02 * neg / 0.2), rel=1e-5)
    assert float(contributions["track_lin_vel_xy_exp"]) == pytest.approx(
        0.02 * 3.0 * CASES["track_lin_vel_xy_exp"]
    )


def test_tracking_never_lands_in_the_exponent():
    # With perfect tracking and huge penalties the reward is ~0; if tracking sat in the exponent it
    # would be ~0 too, so check the other direction: zero penalties give dt * (sum of positive weights)
    # exactly when tracking is perfect and the robot spends no power.
    cfg = RewardConfig(
        weights={
            "track_lin_vel_xy_exp": 3.0,
            "track_ang_vel_z_exp": 1.5,
            "energy_adaptive": 0.5,
            "lin_vel_z_l2": -1.0,
        },
        sigma_aux=0.2,
    )
    x = inputs(
        base_lin_vel_b=np.array([1.5, 0.0, 0.0]),
        base_ang_vel_b=np.array([0.0, 0.0, 0.0]),
        joint_torque=np.zeros(2),
    )
    terms = {n: TERMS[n](x) for n in cfg.weights}
    assert float(combine(cfg.params(), terms, 0.02)) == pytest.approx(0.02 * 5.0)


def test_paper_preset_exponent_is_the_plain_weighted_penalty_sum():
    # Official code: scales *= dt, then exp(sum / sigma_rew_neg) with sigma_rew_neg = 0.02 = dt, so a
    # penalty sum sum_i w_i p_i = -0.5 gives the factor exp(-0.5) at 50 Hz.
    cfg = aer_paper()
    terms = {n: jnp.zeros(()) for n in cfg.weights}
    terms["track_lin_vel_xy_exp"] = jnp.array(1.0)
    terms["lin_vel_z_l2"] = jnp.array(25.0)  # -0.02 * 25 = -0.5
    assert float(combine(cfg.params(), terms, 0.02)) == pytest.approx(0.02 * 1.0 * np.exp(-0.5), rel=1e-6)


def test_additive_baseline_sums():
    cfg = velocity(energy_weight_per_w=-1e-3)
    terms = {n: TERMS[n](inputs()) for n in cfg.weights}
    expected = 0.02 * sum(cfg.weights[n] * CASES[n] for n in cfg.weights)
    assert float(combine(cfg.params(), terms, 0.02)) == pytest.approx(expected, rel=1e-6)


def test_clipped_additive_reward_never_pays_for_ending_an_episode():
    # tracking 1.0 x 1.0 and lin_vel_z -2.0 x 1.0 (v_z = 1 m/s): sum -1.0, dt 0.02 -> -0.02, floored at 0.
    terms = {"track_lin_vel_xy_exp": jnp.array([1.0, 1.0]), "lin_vel_z_l2": jnp.array([1.0, 0.25])}
    weights = {"track_lin_vel_xy_exp": 1.0, "lin_vel_z_l2": -2.0}
    plain = RewardConfig(weights=weights, composition="additive")
    clipped = RewardConfig(weights=weights, composition="additive", clip_negative_total=True)
    np.testing.assert_allclose(combine(plain.params(), terms, 0.02), [-0.02, 0.01], rtol=1e-6)
    np.testing.assert_allclose(combine(clipped.params(), terms, 0.02), [0.0, 0.01], rtol=1e-6)


def test_unknown_term_is_an_error_listing_known_terms():
    with pytest.raises(ValueError, match="unknown reward term.*track_lin_vel_xy_exp"):
        RewardConfig(weights={"track_lin_vel": 1.0})


def test_params_carry_every_config_scalar_with_its_value_and_kind():
    cfg = RewardConfig(
        weights={"energy_adaptive": 0.8},
        composition="additive",
        sigma_aux=0.02,
        energy_sigma_lin=150.0,
        soft_joint_limit_factor=0.9,
        clip_negative_total=True,
    )
    p = cfg.params()
    assert set(p.weights) == set(TERMS) and float(p.weights["energy_adaptive"]) == pytest.approx(0.8)
    assert float(p.weights["lin_vel_z_l2"]) == 0.0
    assert bool(p.additive) and bool(p.clip_negative_total) and p.clip_negative_total.dtype == jnp.bool_
    assert float(p.sigma_aux) == pytest.approx(0.02) and p.sigma_aux.dtype == jnp.float32
    assert float(p.energy_sigma_lin) == 150.0 and float(p.energy_sigma_ang) == 500.0
    assert float(p.soft_joint_limit_factor) == pytest.approx(0.9)
