"""Reward compositions: the AER product and the plain weighted sum.

The positive part is every term with a positive weight (tracking, energy), the auxiliary part every
term with a negative weight. The split follows the weights' signs, so no list of names can drift out of
step with the terms (the tutorial's bug: its positive-name set did not match its term names, and the
tracking rewards landed in the exponent).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aerloco.rewards.terms import TERMS, Array, RewardInputs

COMPOSITIONS = ("aer", "additive")


@dataclass(kw_only=True, frozen=True)
class RewardConfig:
    """Which terms, their weights and how they combine; see `aerloco.rewards.presets`."""

    weights: dict[str, float] = field(default_factory=dict)  # term name -> weight (sign = role)
    composition: str = "aer"  # "aer": (dt pos) * exp((dt aux) / sigma_aux); "additive": dt * sum
    sigma_aux: float = 0.2  # temperature on the per-step penalty sum dt * sum w_i p_i (dimensionless)
    tracking_std_mps: float = 0.5  # exp(-err^2 / std^2) in both tracking terms
    energy_sigma_lin: float = 1000.0  # W per (m/s) of |v_x|
    energy_sigma_ang: float = 500.0  # W per (rad/s) of |w_z|
    energy_clip_lin_mps: float = 0.2  # |v_x| floor in the energy scale
    energy_clip_ang_radps: float = 0.2  # |w_z| floor in the energy scale
    energy_joule_w_per_nm2: float = 0.0  # W per (N m)^2: copper loss k sum tau^2 added to the power in R_en
    energy_power_filter_s: float = 0.0  # time constant of the low-pass filter on that power (0: none)
    # energy_command_weighted: alpha(v_cmd) exp(-P / sigma), alpha = slope / max(|v_cmd,x|, clip) + offset
    energy_fixed_sigma_w: float = 300.0  # W
    energy_alpha_slope_mps: float = 0.3295  # m/s
    energy_alpha_offset: float = 0.6791  # dimensionless
    energy_alpha_clip_mps: float = 0.1  # |v_cmd,x| floor
    soft_joint_limit_factor: float = 1.0  # dof_pos_limits acts outside this fraction of the range
    clip_negative_total: bool = False  # legged_gym's only_positive_rewards: a step's reward is >= 0

    def __post_init__(self) -> None:
        unknown = sorted(set(self.weights) - set(TERMS))
        if unknown:
            raise ValueError(f"unknown reward term(s) {unknown}; known terms: {sorted(TERMS)}")
        if self.composition not in COMPOSITIONS:
            raise ValueError(f"reward composition {self.composition!r} is not one of {COMPOSITIONS}")
        for name in (
            "energy_joule_w_per_nm2",
            "energy_power_filter_s",
            "energy_sigma_lin",
            "energy_sigma_ang",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        # Each is a divisor: of the penalty sum, of err^2 in the tracking terms, or of P in the energy terms.
        for name in (
            "sigma_aux",
            "tracking_std_mps",
            "energy_clip_lin_mps",
            "energy_clip_ang_radps",
            "energy_fixed_sigma_w",
            "energy_alpha_clip_mps",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.energy_sigma_lin + self.energy_sigma_ang > 0:
            raise ValueError("energy_sigma_lin and energy_sigma_ang are both 0: the energy scale would be 0")

    def params(self) -> RewardParams:
        """This config as arrays, the form the env carries in its state. Every scalar field maps to the
        `RewardParams` field of its name, so a field added to one and not the other fails here."""
        values = {
            f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("weights", "composition")
        }
        scalars = {
            n: jnp.asarray(v, jnp.bool_ if isinstance(v, bool) else jnp.float32) for n, v in values.items()
        }
        return RewardParams(
            weights={n: jnp.asarray(self.weights.get(n, 0.0), jnp.float32) for n in TERMS},
            additive=jnp.asarray(self.composition == "additive"),
            **scalars,
        )


class RewardParams(NamedTuple):
    """A `RewardConfig` as scalar arrays (fields as there). The env carries it in its state, so every
    weight set of one robot and env config runs the same compiled step: scoring a rollout with another
    task's reward, or a weight sweep, compiles nothing new. Every term is evaluated (a term costs a few
    flops per env beside the physics); a weight of 0 switches one off."""

    weights: dict[str, Array]  # term name -> [] weight, every name of TERMS
    additive: Array  # [] bool: the additive composition instead of the AER product
    clip_negative_total: Array  # [] bool
    sigma_aux: Array
    tracking_std_mps: Array
    energy_sigma_lin: Array
    energy_sigma_ang: Array
    energy_clip_lin_mps: Array
    energy_clip_ang_radps: Array
    energy_joule_w_per_nm2: Array
    energy_power_filter_s: Array
    energy_fixed_sigma_w: Array
    energy_alpha_slope_mps: Array
    energy_alpha_offset: Array
    energy_alpha_clip_mps: Array
    soft_joint_limit_factor: Array


def aer_combine(positive: Array, negative: Array, sigma_aux: float) -> Array:
    """positive * exp(negative / sigma_aux), on NumPy or JAX arrays of any matching shape.

    Both parts are per-step contributions (each term already multiplied by its weight and the control
    dt), as the tutorial's Isaac Lab reward manager and the official code (reward scales *= dt) have them.
    """
    xp = jnp if isinstance(positive, jax.Array) or isinstance(negative, jax.Array) else np
    return positive * xp.exp(negative / sigma_aux)


def split_terms(weights: dict[str, float]) -> tuple[list[str], list[str]]:
    """(positive-part names, auxiliary names), by the sign of each non-zero weight."""
    positive = [n for n, w in weights.items() if w > 0]
    negative = [n for n, w in weights.items() if w < 0]
    return positive, negative


def evaluate_terms(p: RewardParams, x: RewardInputs) -> dict[str, Array]:
    """Unweighted value of every term of TERMS."""
    kwargs = {
        "track_lin_vel_xy_exp": {"std": p.tracking_std_mps},
        "track_ang_vel_z_exp": {"std": p.tracking_std_mps},
        "energy_adaptive": {
            "sigma_lin": p.energy_sigma_lin,
            "sigma_ang": p.energy_sigma_ang,
            "clip_lin": p.energy_clip_lin_mps,
            "clip_ang": p.energy_clip_ang_radps,
            "joule_w_per_nm2": p.energy_joule_w_per_nm2,
            "power_filter_s": p.energy_power_filter_s,
        },
        "energy_command_weighted": {
            "sigma_w": p.energy_fixed_sigma_w,
            "alpha_slope_mps": p.energy_alpha_slope_mps,
            "alpha_offset": p.energy_alpha_offset,
            "alpha_clip_mps": p.energy_alpha_clip_mps,
        },
    }
    return {n: term(x, **kwargs.get(n, {})) for n, term in TERMS.items()}


def combine(p: RewardParams, terms: dict[str, Array], dt_s: float) -> Array:
    """The step reward from unweighted term values (any subset of TERMS; a missing term counts 0).

    aer:      dt * (sum_pos w_i r_i) * exp(dt * (sum_aux w_i r_i) / sigma_aux)
    additive: dt * sum_i w_i r_i, floored at 0 with `clip_negative_total` (where every step costs more
              than it earns, ending the episode at once would otherwise be the best policy)

    The exponent sees dt-scaled penalties, as in both reference codes, so sigma_aux keeps their
    meaning: the official code's sigma_rew_neg = 0.02 = dt gives exp(sum w_i p_i); the tutorial's 0.2 is
    ten times milder. Dividing the unscaled sum by 0.2 instead would weigh penalties 50x the tutorial's.
    Both compositions are computed and one is selected, since the choice is an input of the program.
    """
    zero = jnp.zeros(())
    weighted = _weighted(p, terms)
    total = dt_s * sum(weighted.values(), start=zero)
    additive = jnp.where(p.clip_negative_total, jnp.maximum(total, 0.0), total)
    positive = sum((jnp.where(p.weights[n] > 0, v, 0.0) for n, v in weighted.items()), start=zero)
    negative = sum((jnp.where(p.weights[n] < 0, v, 0.0) for n, v in weighted.items()), start=zero)
    return jnp.where(p.additive, additive, aer_combine(dt_s * positive, dt_s * negative, p.sigma_aux))


def reward_and_terms(p: RewardParams, x: RewardInputs, dt_s: float) -> tuple[Array, dict[str, Array]]:
    """(step reward, per-term contribution dt * w_i * r_i of every term of TERMS, for logging)."""
    terms = evaluate_terms(p, x)
    contributions = {n: dt_s * v for n, v in _weighted(p, terms).items()}
    return combine(p, terms, dt_s), contributions


def _weighted(p: RewardParams, terms: dict[str, Array]) -> dict[str, Array]:
    """w_i * r_i; a term that is off adds an exact 0, even where its value is not finite."""
    return {n: jnp.where(p.weights[n] != 0, p.weights[n] * v, 0.0) for n, v in terms.items()}
