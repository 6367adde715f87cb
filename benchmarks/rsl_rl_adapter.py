"""Our JAX `LocomotionEnv` as an rsl_rl `VecEnv`, so rsl-rl-lib's `OnPolicyRunner` can train on it.

The env stays a jitted JAX function; only arrays cross between the frameworks, by DLPack and without
copies when both sit on the same device: actions torch -> JAX (`jax.dlpack.from_dlpack`), observations,
rewards and flags JAX -> torch (`torch.from_dlpack`). DLPack passes the consumer's stream, so on a GPU
each side waits for the other's work without a host sync.

Observation groups: "policy" (the actor's [N, 48]) and "critic" (the privileged [N, 56]); the train
config built by `rsl_rl_train_cfg` maps rsl_rl's observation sets "actor" / "critic" to them, as our PPO
does. The env auto-resets finished envs inside `step` and reports time-outs in `extras["time_outs"]`, which
rsl_rl bootstraps like our trainer does.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from aerloco.config import to_dict
from aerloco.rl.ppo import PPOConfig

# rsl_rl 5.5.1 hard-codes its adaptive-LR rule: lr / 1.5 or * 1.5, kept within [1e-5, 1e-2].
RSL_RL_FIXED = {"lr_adapt_factor": 1.5, "min_learning_rate": 1e-5, "max_learning_rate": 1e-2}


def torch_device_for(device: jax.Device) -> str:
    """The torch device string of the same accelerator as the JAX `device` ("cuda:0", "cpu")."""
    if device.platform == "cpu":
        return "cpu"
    if device.platform in ("gpu", "cuda", "rocm"):
        return f"cuda:{device.local_hardware_id}"
    raise ValueError(f"no torch device for JAX platform {device.platform!r}")


def _to_torch(x: jax.Array) -> torch.Tensor:
    return torch.from_dlpack(x)


def _to_jax(x: torch.Tensor) -> jax.Array:
    return jax.dlpack.from_dlpack(x.detach().contiguous())


class JaxVecEnv(VecEnv):
    """rsl_rl's `VecEnv` over a batched JAX env with `reset(key)` / `step(state, action)` (see
    `aerloco.rl.env_protocol`) whose state also has `memory.step_count` [N] (control steps since reset).

    Args:
        env: the JAX env; `num_envs`, `action_size` and `episode_length` (control steps) are read from it.
        key: PRNG key of the initial reset.
        device: the JAX device the env runs on (default `jax.devices()[0]`); torch tensors come back on the
            matching torch device.
    """

    def __init__(self, env: Any, key: jax.Array, device: jax.Device | None = None) -> None:
        self.env = env
        self.jax_device = device or jax.devices()[0]
        self.device = torch_device_for(self.jax_device)
        self.num_envs = int(env.num_envs)
        self.num_actions = int(env.action_size)
        self.max_episode_length = int(env.episode_length)
        self.cfg = to_dict(env.cfg) if hasattr(env, "cfg") else {}
        # No donation: torch may still hold views of the previous state's buffers.
        self._step = jax.jit(self._step_and_dones)
        self._state = jax.device_put(jax.jit(env.reset)(key), self.jax_device)
        self._last_actions: jax.Array | None = None

    @staticmethod
    def _dones(state: Any) -> jax.Array:
        return state.terminated | state.time_out

    def _step_and_dones(self, state: Any, action: jax.Array) -> tuple[Any, jax.Array]:
        next_state = self.env.step(state, action)
        return next_state, self._dones(next_state)

    # ---- rsl_rl VecEnv ---------------------------------------------------------------------------------

    @property
    def state(self) -> Any:
        """The current JAX env state."""
        return self._state

    @property
    def episode_length_buf(self) -> torch.Tensor:  # type: ignore[override]
        """[N] int32 control steps since each env's reset (a read-only view of the JAX state)."""
        return _to_torch(self._state.memory.step_count)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # What `learn(init_at_random_ep_len=True)` does: start the envs at random points of an episode.
        memory = self._state.memory
        steps = jnp.asarray(_to_jax(value.to(self.device)), memory.step_count.dtype)
        self._state = self._state._replace(memory=memory._replace(step_count=steps))

    def compile(self) -> float:
        """Compiles the jitted step ahead of the first `step` call; returns the seconds it took."""
        import time

        start = time.perf_counter()
        zeros = jnp.zeros((self.num_envs, self.num_actions), jnp.float32, device=self.jax_device)
        self._step = self._step.lower(self._state, zeros).compile()
        return time.perf_counter() - start

    def get_observations(self) -> TensorDict:
        return self._observations(self._state)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        action = _to_jax(actions)
        self._state, dones = self._step(self._state, action)
        # Keep the torch-owned action buffer referenced until the next step has synchronised with this one.
        self._last_actions = action
        state = self._state
        extras = {"time_outs": _to_torch(state.time_out)}
        return self._observations(state), _to_torch(state.reward), _to_torch(dones), extras

    def _observations(self, state: Any) -> TensorDict:
        return TensorDict(
            {"policy": _to_torch(state.obs), "critic": _to_torch(state.critic_obs)},
            batch_size=[self.num_envs],
            device=self.device,
        )


def rsl_rl_train_cfg(ppo: PPOConfig, seed: int = 0) -> dict:
    """`OnPolicyRunner`'s train config with the hyperparameters of our `PPOConfig`.

    rsl_rl takes no adaptive-LR factor or LR bounds (see `RSL_RL_FIXED`, and `rsl_rl_mismatches`).
    """
    actor_std = {"class_name": "GaussianDistribution", "init_std": ppo.init_noise_std, "std_type": "scalar"}
    return {
        "seed": seed,
        "num_steps_per_env": ppo.num_steps_per_env,
        "save_interval": 10**9,  # only read when a log folder is given; the benchmark gives none
        "check_for_nan": True,  # rsl_rl's default
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.actor_hidden),
            "activation": "elu",
            "obs_normalization": ppo.empirical_normalization,
            "distribution_cfg": actor_std,
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.critic_hidden),
            "activation": "elu",
            "obs_normalization": ppo.empirical_normalization,
        },
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "clip_param": ppo.clip_param,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
            "value_loss_coef": ppo.value_loss_coef,
            "entropy_coef": ppo.entropy_coef,
            "learning_rate": ppo.learning_rate,
            "max_grad_norm": ppo.max_grad_norm,
            "use_clipped_value_loss": ppo.use_clipped_value_loss,
            "schedule": ppo.schedule,
            "desired_kl": ppo.desired_kl,
            "normalize_advantage_per_mini_batch": ppo.normalize_advantage_per_mini_batch,
        },
    }


def rsl_rl_mismatches(ppo: PPOConfig) -> list[str]:
    """Settings of `ppo` that rsl_rl cannot follow (it uses its fixed values instead)."""
    return [
        f"{name}={getattr(ppo, name)} (rsl_rl uses {value})"
        for name, value in RSL_RL_FIXED.items()
        if getattr(ppo, name) != value
    ]
