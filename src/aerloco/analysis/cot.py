"""Cost of transport and per-speed locomotion summaries.

Cost of transport (CoT) is the dimensionless energy spent per unit weight and unit distance,
``CoT = E / (m g d)``. With samples at a fixed control period ``dt`` this is

    CoT = (sum_t P_t dt) / (m g sum_t v_t dt) = mean(P) / (m g mean(v)),

i.e. the *ratio of means*. We deliberately do not average the instantaneous ratio ``P_t / (m g v_t)``:
it is dominated by the frames where the body momentarily slows down (start-up, mid-stance) and diverges
as ``v_t -> 0``, whereas the ratio of means is the quantity an energy budget cares about. The distance is
``|mean(v)|`` so that backward locomotion has a positive CoT. When ``|mean(v)|`` is below
``MIN_SPEED_MPS`` the robot is not travelling and CoT is reported as ``nan`` (never ``inf``).

Multiple envs: every per-step array may be ``[T]`` (one env) or ``[E, T]``. Samples are pooled, all envs
and steps weigh the same; with equal episode lengths this is total energy over total distance of the
fleet. Envs that fell are left out of the locomotion metrics (their post-fall samples are not
locomotion) unless every env fell, in which case all are used and ``survival`` = 0 flags the speed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from aerloco.analysis._arrays import as_env_major, surviving_envs

logger = logging.getLogger(__name__)

G_MPS2 = 9.81
# Below this mean forward speed the robot is standing or shuffling: CoT would be a huge, meaningless
# number dominated by the standing power, so it is reported as nan instead.
MIN_SPEED_MPS = 0.05


def cost_of_transport(
    mech_power_w: ArrayLike,
    speed_mps: ArrayLike,
    mass_kg: float,
    g: float = G_MPS2,
    min_speed_mps: float = MIN_SPEED_MPS,
) -> float:
    """Dimensionless cost of transport ``mean(P) / (m g |mean(v)|)``.

    Args:
        mech_power_w: mechanical power in W, any shape (``[T]``, ``[E, T]`` or a scalar); averaged.
        speed_mps: forward speed in m/s, any shape; averaged.
        mass_kg: total robot mass in kg (> 0).
        g: gravitational acceleration in m/s^2.
        min_speed_mps: below this ``|mean(v)|`` the result is ``nan``.

    Returns:
        CoT (float), ``nan`` when the robot does not travel.
    """
    power_w = np.asarray(mech_power_w, dtype=float)
    speed = np.asarray(speed_mps, dtype=float)
    if power_w.size == 0 or speed.size == 0:
        raise ValueError("cost_of_transport needs at least one power and one speed sample")
    if not (mass_kg > 0 and g > 0):
        raise ValueError(f"mass_kg and g must be positive, got mass_kg={mass_kg}, g={g}")
    mean_speed_mps = abs(float(np.mean(speed)))
    # `not >=` also catches a nan speed.
    if not mean_speed_mps >= min_speed_mps:
        logger.debug("mean speed %.4f m/s below %.3f m/s: CoT is nan", mean_speed_mps, min_speed_mps)
        return math.nan
    return float(np.mean(power_w)) / (mass_kg * g * mean_speed_mps)


@dataclass(frozen=True)
class SpeedRunSummary:
    """Locomotion metrics of one commanded speed.

    Attributes:
        command_vx: commanded forward speed, m/s.
        measured_vx: mean measured forward base speed, m/s.
        tracking_error: mean ``|v_x - command_vx|``, m/s.
        mean_power_w: mean mechanical power, W.
        cot: cost of transport (dimensionless, ``nan`` when not travelling).
        survival: fraction of envs that did not fall, in [0, 1].
        n_envs: number of envs given.
        n_envs_used: number of envs the metrics were computed on (survivors, or all when none survived).
    """

    command_vx: float
    measured_vx: float
    tracking_error: float
    mean_power_w: float
    cot: float
    survival: float
    n_envs: int
    n_envs_used: int


def summarise_speed_run(
    base_lin_vel_x: ArrayLike,
    mech_power_w: ArrayLike,
    mass_kg: float,
    command_vx: float,
    fell: ArrayLike = False,
    g: float = G_MPS2,
    min_speed_mps: float = MIN_SPEED_MPS,
) -> SpeedRunSummary:
    """Summarise the rollout(s) of one commanded speed.

    Args:
        base_lin_vel_x: measured forward base speed in m/s, ``[T]`` or ``[E, T]``.
        mech_power_w: ``sum_j |tau_j qdot_j|`` in W, same shape as ``base_lin_vel_x``.
        mass_kg: total robot mass in kg.
        command_vx: commanded forward speed in m/s.
        fell: bool scalar or ``[E]``; fallen envs are excluded (see module docstring).
        g: gravitational acceleration in m/s^2.
        min_speed_mps: CoT speed guard, see :func:`cost_of_transport`.

    Returns:
        :class:`SpeedRunSummary`.
    """
    vel_mps = as_env_major(base_lin_vel_x, 0, "base_lin_vel_x", dtype=float)
    power_w = as_env_major(mech_power_w, 0, "mech_power_w", dtype=float)
    if vel_mps.shape != power_w.shape:
        raise ValueError(f"base_lin_vel_x {vel_mps.shape} and mech_power_w {power_w.shape} differ in shape")
    n_envs = vel_mps.shape[0]
    keep = surviving_envs(fell, n_envs)
    fell_arr = np.broadcast_to(np.asarray(fell, dtype=bool), (n_envs,))
    vel_mps, power_w = vel_mps[keep], power_w[keep]
    return SpeedRunSummary(
        command_vx=float(command_vx),
        measured_vx=float(np.mean(vel_mps)),
        tracking_error=float(np.mean(np.abs(vel_mps - command_vx))),
        mean_power_w=float(np.mean(power_w)),
        cot=cost_of_transport(power_w, vel_mps, mass_kg, g=g, min_speed_mps=min_speed_mps),
        survival=float(1.0 - np.mean(fell_arr)),
        n_envs=int(n_envs),
        n_envs_used=int(np.count_nonzero(keep)),
    )
