"""Policy and critic observations.

A policy frame (48 for 12 joints), in this order, body frame, SI units, unscaled (the policy normalises):
base_lin_vel 3 (unless `ObservationConfig.base_lin_vel` is off), base_ang_vel 3, projected_gravity 3,
velocity_command 3, joint_pos_rel J, joint_vel_rel J, last_action J; each with optional uniform noise.
The policy observes `history_steps` frames, oldest first (the env stacks them). The critic sees the
current full frame without noise plus privileged terms: foot contacts F, friction 1, added base mass 1,
motor strength 1, base height 1.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from aerloco.envs.config import ObservationConfig

POLICY_LAYOUT = (
    ("base_lin_vel", 3),
    ("base_ang_vel", 3),
    ("projected_gravity", 3),
    ("velocity_command", 3),
    ("joint_pos_rel", None),  # None: one entry per joint
    ("joint_vel_rel", None),
    ("last_action", None),
)


def policy_layout(num_joints: int, cfg: ObservationConfig | None = None) -> list[tuple[str, int]]:
    """[(name, size)] of one policy frame, in order."""
    cfg = cfg or ObservationConfig()
    full = [(n, num_joints if s is None else s) for n, s in POLICY_LAYOUT]
    return [(n, s) for n, s in full if cfg.base_lin_vel or n != "base_lin_vel"]


def frame_size(num_joints: int, cfg: ObservationConfig | None = None) -> int:
    return sum(s for _, s in policy_layout(num_joints, cfg))


def policy_size(num_joints: int, cfg: ObservationConfig | None = None) -> int:
    """Frame size x history steps."""
    return frame_size(num_joints, cfg) * (cfg or ObservationConfig()).history_steps


def critic_size(num_joints: int, num_feet: int) -> int:
    return frame_size(num_joints) + num_feet + 4


def stack_history(previous, frame, fresh):
    """The next policy observation [H * D] of one env: `previous` [H * D] shifted by one frame with
    `frame` [D] appended, or `frame` repeated H times where `fresh` (a reset) is true.

    On JAX or NumPy arrays: the env and `aerloco sim2sim` share this one rule.
    """
    xp = jnp if isinstance(previous, jax.Array) or isinstance(frame, jax.Array) else np
    repeated = xp.tile(frame, previous.shape[-1] // frame.shape[-1])
    return xp.where(fresh, repeated, xp.concatenate([previous[frame.shape[-1] :], frame]))


def with_command(obs: jax.Array, command: jax.Array, num_joints: int, cfg: ObservationConfig) -> jax.Array:
    """`obs` [N, H * D] with the velocity_command of every frame replaced by `command` [N, 3]."""
    layout = policy_layout(num_joints, cfg)
    names = [n for n, _ in layout]
    start = sum(s for _, s in layout[: names.index("velocity_command")])
    d = frame_size(num_joints, cfg)
    cols = np.array([h * d + start + k for h in range(cfg.history_steps) for k in range(3)])
    return obs.at[:, cols].set(jnp.tile(command, (1, cfg.history_steps)))


class BaseState(NamedTuple):
    lin_vel_b: jax.Array  # [3] m/s
    ang_vel_b: jax.Array  # [3] rad/s
    gravity_b: jax.Array  # [3] unit


def quat_rotate_inverse(quat: jax.Array, v: jax.Array) -> jax.Array:
    """R(quat)^T v for a unit quaternion (w, x, y, z): a world vector in the body frame."""
    w, u = quat[0], quat[1:]
    return v * (2 * w**2 - 1) - 2 * w * jnp.cross(u, v) + 2 * u * jnp.dot(u, v)


def base_state(data: mjx.Data) -> BaseState:
    """From the free joint: qvel[0:3] is the world-frame linear velocity, qvel[3:6] already body frame."""
    quat = data.qpos[3:7]
    return BaseState(
        lin_vel_b=quat_rotate_inverse(quat, data.qvel[:3]),
        ang_vel_b=data.qvel[3:6],
        gravity_b=quat_rotate_inverse(quat, jnp.array([0.0, 0.0, -1.0])),
    )


def observe(env, data: mjx.Data, memory) -> tuple[jax.Array, jax.Array]:
    """(policy frame [D], critic obs [56]) of one env; non-finite entries become 0."""
    base = base_state(data)
    rb = env.robot
    clean = jnp.concatenate(
        [
            base.lin_vel_b,
            base.ang_vel_b,
            base.gravity_b,
            memory.command,
            data.qpos[env._qpos_adr] - env._default_q,
            data.qvel[env._qvel_adr],
            memory.last_action,
        ]
    )
    noisy = clean + _noise(env.cfg.noise, rb.num_joints, jax.random.fold_in(memory.key, 3))
    privileged = jnp.concatenate(
        [
            memory.foot_contact,
            jnp.stack([memory.friction, memory.added_mass_kg, memory.motor_strength, data.qpos[2]]),
        ]
    )
    critic = jnp.concatenate([clean, privileged])
    if not env.cfg.observations.base_lin_vel:
        noisy = noisy[3:]  # base_lin_vel leads the frame
    return jnp.nan_to_num(noisy, nan=0.0, posinf=0.0, neginf=0.0), jnp.nan_to_num(
        critic, nan=0.0, posinf=0.0, neginf=0.0
    )


def _noise(cfg, num_joints: int, key: jax.Array) -> jax.Array:
    if not cfg.enabled:
        return jnp.zeros(frame_size(num_joints))  # noise acts on the full frame
    scale = jnp.concatenate(
        [
            jnp.full(3, cfg.lin_vel_mps),
            jnp.full(3, cfg.ang_vel_radps),
            jnp.full(3, cfg.gravity),
            jnp.zeros(3),
            jnp.full(num_joints, cfg.joint_pos_rad),
            jnp.full(num_joints, cfg.joint_vel_radps),
            jnp.zeros(num_joints),
        ]
    )
    return scale * jax.random.uniform(key, scale.shape, minval=-1.0, maxval=1.0)
