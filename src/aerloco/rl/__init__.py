"""PPO (rsl_rl 5.5.1 semantics) on JAX: networks, observation normaliser, trainer, data-parallel sharding."""

from aerloco.rl.env_protocol import EnvState, VecEnv
from aerloco.rl.networks import Params, actor_mean, critic_value, init_params
from aerloco.rl.normalizer import NormalizerState, normalize, normalizer_init, normalizer_update
from aerloco.rl.ppo import (
    PPOConfig,
    TrainState,
    deterministic_action,
    init_train_state,
    make_train_iteration,
    shard_train_state,
)

__all__ = [
    "EnvState",
    "NormalizerState",
    "PPOConfig",
    "Params",
    "TrainState",
    "VecEnv",
    "actor_mean",
    "critic_value",
    "deterministic_action",
    "init_params",
    "init_train_state",
    "make_train_iteration",
    "normalize",
    "normalizer_init",
    "normalizer_update",
    "shard_train_state",
]
