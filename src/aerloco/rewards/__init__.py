"""Reward terms (`terms`), compositions (`compose`) and presets (`presets`).

Public API usable from other frameworks, on NumPy or JAX arrays:
`energy_reward(joint_vel, joint_torque, lin_vel_x, ang_vel_z, ...)` and
`aer_combine(positive, negative, sigma_aux)`.
"""

from aerloco.rewards.compose import RewardConfig, aer_combine, combine, reward_and_terms, split_terms
from aerloco.rewards.terms import TERMS, RewardInputs, energy_reward

__all__ = [
    "TERMS",
    "RewardConfig",
    "RewardInputs",
    "aer_combine",
    "combine",
    "energy_reward",
    "reward_and_terms",
    "split_terms",
]
