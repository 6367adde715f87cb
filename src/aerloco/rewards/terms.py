"""Reward terms: one pure function per term, named `<quantity>_<kernel>`.

Each term maps a `RewardInputs` (one env, or a batch with a leading axis) to the unweighted kernel value;
the sign and size live in the weight (`aerloco.rewards.presets`). To add a term, write its function here
and add it to `TERMS`: its name then works in every reward config and is logged as `reward/<name>`.

Shapes below are for one env: J joints, F feet. Every function also accepts a leading batch axis.
The functions use array methods and `xp`-dispatch only, so they accept NumPy or JAX arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Array = Any


def _xp(*arrays: Array):
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


class RewardInputs(NamedTuple):
    """What one control step measured; body-frame velocities, SI units."""

    base_lin_vel_b: Array  # [3] m/s
    base_ang_vel_b: Array  # [3] rad/s
    projected_gravity: Array  # [3] unit gravity direction in the body frame
    command: Array  # [3] v_x, v_y (m/s), w_z (rad/s)
    joint_pos: Array  # [J] rad
    joint_vel: Array  # [J] rad/s
    joint_vel_prev: Array  # [J] rad/s, one control step earlier
    joint_torque: Array  # [J] N m, applied by the actuators
    joint_pos_limits: Array  # [J, 2] rad, soft limits for dof_pos_limits
    action: Array  # [J]
    last_action: Array  # [J]
    last_last_action: Array  # [J]
    foot_contact: Array  # [F] 1.0 in stance
    foot_first_contact: Array  # [F] 1.0 on the step a foot touches down
    foot_air_time_s: Array  # [F] duration of the swing that just ended (valid where first contact)
    foot_vel_xy: Array  # [F, 2] m/s, world frame
    undesired_contacts: Array  # [] number of non-foot bodies touching the floor
    step_count: Array  # [] control steps since reset (0 on the first step)
    energy_power_prev_w: Array  # [] W, `energy_power` of the step before; < 0 before an episode's first
    dt_s: float  # control period
    action_scale_rad: Array  # [J] rad of joint target per unit action


def track_lin_vel_xy_exp(x: RewardInputs, std: float = 0.5) -> Array:
    """exp(-|v_cmd,xy - v_xy|^2 / std^2), body frame; std 0.5 gives the 0.25 denominator."""
    xp = _xp(x.command)
    err = ((x.command[..., :2] - x.base_lin_vel_b[..., :2]) ** 2).sum(axis=-1)
    return xp.exp(-err / std**2)


def track_ang_vel_z_exp(x: RewardInputs, std: float = 0.5) -> Array:
    """exp(-(w_cmd - w_z)^2 / std^2)."""
    xp = _xp(x.command)
    return xp.exp(-((x.command[..., 2] - x.base_ang_vel_b[..., 2]) ** 2) / std**2)


def energy_reward(
    joint_vel: Array,
    joint_torque: Array,
    lin_vel_x: Array,
    ang_vel_z: Array,
    sigma_lin: float = 1000.0,
    sigma_ang: float = 500.0,
    clip_lin: float = 0.2,
    clip_ang: float = 0.2,
    joule_w_per_nm2: float = 0.0,
) -> Array:
    """The AER energy term on NumPy or JAX arrays.

    R_en = exp(-P / (sigma_lin * max(|v_x|, clip_lin) + sigma_ang * max(|w_z|, clip_ang))),
    P = sum_j |tau_j qdot_j| + joule_w_per_nm2 * sum_j tau_j^2

    The paper's P is the mechanical power alone (joule_w_per_nm2 = 0). The second part is the motors'
    copper loss I^2 R = (R / (K_t G)^2) tau^2, which a joint holding a load pays without moving: the cost
    that mechanical power leaves out and a high-duty walk saves (benchmarks/NOTES.md #33).

    Args: joint_vel, joint_torque [N, J] (rad/s, N m); lin_vel_x, ang_vel_z [N] (body frame, m/s, rad/s).
    Returns: [N] in (0, 1].
    """
    power = _charged_power(joint_vel, joint_torque, joule_w_per_nm2)
    return energy_reward_of_power(power, lin_vel_x, ang_vel_z, sigma_lin, sigma_ang, clip_lin, clip_ang)


def energy_reward_of_power(
    power_w: Array,
    lin_vel_x: Array,
    ang_vel_z: Array,
    sigma_lin: float = 1000.0,
    sigma_ang: float = 500.0,
    clip_lin: float = 0.2,
    clip_ang: float = 0.2,
) -> Array:
    """R_en from the power it charges (W, `energy_power`), any shape, broadcast with the speeds."""
    xp = _xp(power_w, lin_vel_x, ang_vel_z)
    scale = sigma_lin * xp.maximum(xp.abs(lin_vel_x), clip_lin) + sigma_ang * xp.maximum(
        xp.abs(ang_vel_z), clip_ang
    )
    return xp.exp(-power_w / scale)


def energy_adaptive(
    x: RewardInputs, joule_w_per_nm2: float = 0.0, power_filter_s: float = 0.0, **sigmas: float
) -> Array:
    """`energy_reward` on the measured v_x, w_z and the applied torques, charging `energy_power`."""
    power = energy_power(x, joule_w_per_nm2, power_filter_s)
    return energy_reward_of_power(power, x.base_lin_vel_b[..., 0], x.base_ang_vel_b[..., 2], **sigmas)


def energy_power(x: RewardInputs, joule_w_per_nm2: float = 0.0, power_filter_s: float = 0.0) -> Array:
    """The power R_en charges, W: sum_j |tau_j qdot_j| + k sum_j tau_j^2, low-pass filtered.

    R_en = exp(-P / scale) is convex in P, so where P / scale is of order 1 a policy gains by making P
    bursty (mean exp(-P) > exp(-mean P)): with a copper-loss cost k = 2 a fine-tune learnt to spend
    1.8x the power in bursts for a 2.8x higher R_en (benchmarks/NOTES.md #33). A first-order filter with
    time constant `power_filter_s` (about a stride) charges the power averaged over the recent past
    instead; 0 charges each step's own, as the paper does. The env carries the result to the next step
    as `energy_power_prev_w`, negative until an episode's first step has charged its own power (a
    marker rather than the step count, which a batch started at random episode progress does not
    begin at 0). Returns [] (or [N]).
    """
    xp = _xp(x.joint_vel, x.joint_torque)
    power = _charged_power(x.joint_vel, x.joint_torque, joule_w_per_nm2)
    fresh = x.energy_power_prev_w < 0
    keep = xp.where(fresh | (power_filter_s <= 0), 0.0, xp.exp(-x.dt_s / xp.maximum(power_filter_s, 1e-9)))
    # Without a filter the memory is never read, so a non-finite one cannot leak in.
    prev = xp.where(keep > 0, x.energy_power_prev_w, 0.0)
    return keep * prev + (1.0 - keep) * power


def energy_command_weighted(
    x: RewardInputs,
    sigma_w: float = 300.0,
    alpha_slope_mps: float = 0.3295,
    alpha_offset: float = 0.6791,
    alpha_clip_mps: float = 0.1,
) -> Array:
    """The official code's earlier adaptive energy term (`energy_dep`): a fixed-scale energy reward
    weighted by the commanded forward speed.

    alpha(v_cmd,x) * exp(-sum_j |tau_j qdot_j| / sigma_w), alpha = slope / max(|v_cmd,x|, clip) + offset:
    the default fit gives 1.34 at 0.5 m/s, 1.01 at 1 and 0.81 at 2.5, so slow commands pay most for
    saving energy. Returns [N].
    """
    xp = _xp(x.command, x.joint_vel)
    alpha = alpha_slope_mps / xp.maximum(xp.abs(x.command[..., 0]), alpha_clip_mps) + alpha_offset
    return alpha * xp.exp(-mech_power_l1(x) / sigma_w)


def mech_power_l1(x: RewardInputs) -> Array:
    """sum_j |tau_j qdot_j| (W): the fixed energy penalty of the baselines."""
    return _power_l1(x.joint_vel, x.joint_torque)


def _charged_power(joint_vel: Array, joint_torque: Array, joule_w_per_nm2: float) -> Array:
    """sum_j |tau_j qdot_j| + k sum_j tau_j^2 over the last axis, W."""
    return _power_l1(joint_vel, joint_torque) + joule_w_per_nm2 * (joint_torque**2).sum(axis=-1)


def _power_l1(joint_vel: Array, joint_torque: Array) -> Array:
    """sum_j |tau_j qdot_j| over the last axis, W."""
    return _xp(joint_vel, joint_torque).abs(joint_torque * joint_vel).sum(axis=-1)


def lin_vel_z_l2(x: RewardInputs) -> Array:
    """v_z^2."""
    return x.base_lin_vel_b[..., 2] ** 2


def ang_vel_xy_l2(x: RewardInputs) -> Array:
    """w_x^2 + w_y^2."""
    return (x.base_ang_vel_b[..., :2] ** 2).sum(axis=-1)


def flat_orientation_l2(x: RewardInputs) -> Array:
    """g_x^2 + g_y^2 of the projected gravity: zero when the base is level."""
    return (x.projected_gravity[..., :2] ** 2).sum(axis=-1)


def joint_torques_l2(x: RewardInputs) -> Array:
    """sum_j tau_j^2."""
    return (x.joint_torque**2).sum(axis=-1)


def joint_vel_l2(x: RewardInputs) -> Array:
    """sum_j qdot_j^2."""
    return (x.joint_vel**2).sum(axis=-1)


def joint_acc_l2(x: RewardInputs) -> Array:
    """sum_j ((qdot_j - qdot_j,prev) / dt)^2, finite difference at the control rate."""
    return (((x.joint_vel - x.joint_vel_prev) / x.dt_s) ** 2).sum(axis=-1)


def action_rate_l2(x: RewardInputs) -> Array:
    """sum_j (a_j - a_j,prev)^2."""
    return ((x.action - x.last_action) ** 2).sum(axis=-1)


def action_smoothness_1_l2(x: RewardInputs) -> Array:
    """sum_j (q*_j - q*_j,prev)^2 of the joint targets; zero on the first step after reset."""
    diff = (x.action_scale_rad * (x.action - x.last_action)) ** 2
    return diff.sum(axis=-1) * (x.step_count >= 1)


def action_smoothness_2_l2(x: RewardInputs) -> Array:
    """sum_j (q*_j - 2 q*_j,prev + q*_j,prev2)^2; zero for the first two steps after reset."""
    diff = (x.action_scale_rad * (x.action - 2 * x.last_action + x.last_last_action)) ** 2
    return diff.sum(axis=-1) * (x.step_count >= 2)


def feet_slip_l2(x: RewardInputs) -> Array:
    """sum_f contact_f * |v_f,xy|^2: feet sliding while in stance."""
    return (x.foot_contact * (x.foot_vel_xy**2).sum(axis=-1)).sum(axis=-1)


def dof_pos_limits_l1(x: RewardInputs) -> Array:
    """sum_j of how far q_j lies outside its soft limits (rad)."""
    xp = _xp(x.joint_pos)
    below = xp.maximum(x.joint_pos_limits[..., 0] - x.joint_pos, 0.0)
    above = xp.maximum(x.joint_pos - x.joint_pos_limits[..., 1], 0.0)
    return (below + above).sum(axis=-1)


def undesired_contacts_count(x: RewardInputs) -> Array:
    """Number of hip, thigh, calf and head bodies touching the floor."""
    return x.undesired_contacts * 1.0


def feet_air_time_sum(x: RewardInputs, threshold_s: float = 0.5, min_command_mps: float = 0.1) -> Array:
    """sum_f (t_air,f - threshold) at touch-down, only while |v_cmd,xy| > min_command (Isaac Lab's term)."""
    xp = _xp(x.command)
    gain = ((x.foot_air_time_s - threshold_s) * x.foot_first_contact).sum(axis=-1)
    moving = xp.sqrt((x.command[..., :2] ** 2).sum(axis=-1)) > min_command_mps
    return gain * moving


def stance_feet_ge3_indicator(x: RewardInputs) -> Array:
    """1 while at least three feet are in stance, else 0: with one foot swinging at a time, the only way
    to move is a four-beat gait. A gait-shaping probe (which gait would the energy term keep if training
    found it?), in no preset."""
    return (x.foot_contact.sum(axis=-1) >= 3) * 1.0


# Foot indices in every robot's `foot_geoms` order (FL, FR, RL, RR): diagonal, lateral, front/rear pairs.
_FOOT_PAIRINGS = (((0, 3), (1, 2)), ((0, 2), (1, 3)), ((0, 1), (2, 3)))


def four_beat_asynchrony(x: RewardInputs) -> Array:
    """min over the diagonal, lateral and front/rear pairings of the mean contact mismatch within the
    pairs (feet FL, FR, RL, RR). Every two-beat gait (trot, pace, bound, pronk) and standing score 0; an
    even four-beat gait scores 2 * min(0.25, 1 - duty), i.e. 0.5 for any duty up to 0.75, so unlike
    `stance_feet_ge3_indicator` it asks for four beats without forcing a high duty. A probe, in no preset."""
    xp, c = _xp(x.foot_contact), x.foot_contact
    mismatch = [sum(xp.abs(c[..., a] - c[..., b]) for a, b in pairs) / 2.0 for pairs in _FOOT_PAIRINGS]
    return xp.minimum(xp.minimum(mismatch[0], mismatch[1]), mismatch[2])


TERMS: dict[str, Callable[..., Array]] = {
    f.__name__: f
    for f in (
        track_lin_vel_xy_exp,
        track_ang_vel_z_exp,
        energy_adaptive,
        energy_command_weighted,
        mech_power_l1,
        lin_vel_z_l2,
        ang_vel_xy_l2,
        flat_orientation_l2,
        joint_torques_l2,
        joint_vel_l2,
        joint_acc_l2,
        action_rate_l2,
        action_smoothness_1_l2,
        action_smoothness_2_l2,
        feet_slip_l2,
        dof_pos_limits_l1,
        undesired_contacts_count,
        feet_air_time_sum,
        stance_feet_ge3_indicator,
        four_beat_asynchrony,
    )
}
