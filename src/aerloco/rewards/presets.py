"""Reward presets as factory functions: AER `seed` (the Isaac Lab tutorial), AER `paper` (the official
code), AER `variant` (seed with a stronger energy term) and the additive velocity-tracking baseline with
an optional fixed energy penalty."""

from __future__ import annotations

from dataclasses import replace

from aerloco.rewards.compose import RewardConfig


def aer_seed() -> RewardConfig:
    """The tutorial's weights: dt * (tracking + energy) * exp(dt * aux / 0.2)."""
    return RewardConfig(
        weights={
            "track_lin_vel_xy_exp": 3.0,
            "track_ang_vel_z_exp": 1.5,
            "energy_adaptive": 0.5,
            "lin_vel_z_l2": -0.05,
            "ang_vel_xy_l2": -0.001,
            "flat_orientation_l2": -5.0,
            "joint_torques_l2": -1e-4,
            "joint_vel_l2": -1e-4,
            "joint_acc_l2": -2.5e-7,
            "action_rate_l2": -6.25e-3,
            "feet_slip_l2": -0.04,
            "dof_pos_limits_l1": -10.0,
            "undesired_contacts_count": -5.0,
        },
        composition="aer",
        sigma_aux=0.2,
    )


def aer_paper() -> RewardConfig:
    """The official code's weights: dt * (tracking + energy) * exp(dt * aux / 0.02) = ... * exp(aux)."""
    return RewardConfig(
        weights={
            "track_lin_vel_xy_exp": 1.0,
            "track_ang_vel_z_exp": 0.5,
            "energy_adaptive": 0.8,
            "lin_vel_z_l2": -0.02,
            "ang_vel_xy_l2": -0.001,
            "feet_slip_l2": -0.04,
            "undesired_contacts_count": -5.0,
            "dof_pos_limits_l1": -10.0,
            "joint_torques_l2": -1e-4,
            "joint_vel_l2": -1e-4,
            "joint_acc_l2": -2.5e-7,
            "action_smoothness_1_l2": -0.1,
            "action_smoothness_2_l2": -0.1,
            "action_rate_l2": -0.01,
            "flat_orientation_l2": -5.0,
        },
        composition="aer",
        sigma_aux=0.02,  # walk-these-ways' sigma_rew_neg, applied to dt-scaled penalties
        soft_joint_limit_factor=0.9,  # legged_gym's soft_dof_pos_limit
    )


def aer_variant() -> RewardConfig:
    """Seed's weights with the energy term at weight 2.5 and 150 W per m/s of |v_x| (seed: 0.5 and
    1,000). At seed's scale R_en ~ exp(-0.15 CoT) on the Go2, which hardly tells gaits apart; at the
    Go2's m g (149 N) it is ~ exp(-CoT) (NOTES #12, #18), so scale 150 with a heavier robot's mass.
    `tasks.PRESET_COMMANDS` adds its slow commands (NOTES #70)."""
    seed = aer_seed()
    return replace(seed, weights={**seed.weights, "energy_adaptive": 2.5}, energy_sigma_lin=150.0)


def velocity(energy_weight_per_w: float = 0.0) -> RewardConfig:
    """Isaac Lab's flat Go2 velocity reward, additive; `energy_weight_per_w` < 0 adds -w * sum|tau qdot|."""
    return _additive(GO2_VELOCITY_WEIGHTS, energy_weight_per_w)


def velocity_anymal_c(energy_weight_per_w: float = 0.0) -> RewardConfig:
    """Isaac Lab's flat ANYmal C velocity reward: its base velocity weights with the flat overrides.

    The Go2's torque weight (-2e-4 per N^2 m^2) is 8x Isaac Lab's ANYmal value; on ANYmal's ~80 N m
    joints it outweighs the tracking terms, and the policy learns to end its episodes at once. With
    these weights it still did (mean episode 0.21 s after 18 M steps, `benchmarks/NOTES.md` #17): the
    first steps after a reset cost more than tracking pays. So the step reward is floored at 0 as in
    legged_gym (`only_positive_rewards`), whose PD setting this robot's spec follows.
    """
    return _additive(ANYMAL_C_VELOCITY_WEIGHTS, energy_weight_per_w, clip_negative_total=True)


def _additive(
    weights: dict[str, float], energy_weight_per_w: float, clip_negative_total: bool = False
) -> RewardConfig:
    weights = dict(weights)
    if energy_weight_per_w:
        weights["mech_power_l1"] = energy_weight_per_w
    return RewardConfig(weights=weights, composition="additive", clip_negative_total=clip_negative_total)


GO2_VELOCITY_WEIGHTS = {
    "track_lin_vel_xy_exp": 1.5,
    "track_ang_vel_z_exp": 0.75,
    "lin_vel_z_l2": -2.0,
    "ang_vel_xy_l2": -0.05,
    "joint_torques_l2": -2e-4,
    "joint_acc_l2": -2.5e-7,
    "action_rate_l2": -0.01,
    "feet_air_time_sum": 0.25,
    "flat_orientation_l2": -2.5,
    "undesired_contacts_count": -1.0,
}

# Isaac Lab's LocomotionVelocityRoughEnvCfg rewards with AnymalCFlatEnvCfg's overrides (orientation -5,
# torques -2.5e-5, feet air time 0.5). Isaac Lab counts thigh contacts only; the env counts every
# undesired body of the robot spec.
ANYMAL_C_VELOCITY_WEIGHTS = {
    "track_lin_vel_xy_exp": 1.0,
    "track_ang_vel_z_exp": 0.5,
    "lin_vel_z_l2": -2.0,
    "ang_vel_xy_l2": -0.05,
    "joint_torques_l2": -2.5e-5,
    "joint_acc_l2": -2.5e-7,
    "action_rate_l2": -0.01,
    "feet_air_time_sum": 0.5,
    "flat_orientation_l2": -5.0,
    "undesired_contacts_count": -1.0,
}


PRESETS = {"seed": aer_seed, "paper": aer_paper, "variant": aer_variant}
