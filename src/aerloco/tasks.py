"""Task registry: a task name plus a preset gives a complete `TaskConfig` (robot, env, reward, PPO, run).

Tasks:
  <robot>-aer       presets `seed` (the Isaac Lab tutorial's weights), `paper` (the official code's) and
                    `variant` (seed with a stronger energy term and a share of slow commands: the AER
                    reward whose Go2 policies spend less than the velocity baseline, NOTES #70, #140)
  <robot>-velocity  presets `plain` (the robot's Isaac Lab flat velocity reward, no energy term) and
                    `energy-<w>`: the same plus a fixed penalty -w * sum|tau qdot| (w per watt), e.g.
                    `energy-2e-4`.
Robots: go2 (the project's), go1 (the paper's walk-these-ways setting), anymal-c (legged_gym's PD setting;
about three times the Go2's mass: the energy scales are `reward.energy_sigma_lin` / `_ang`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from aerloco.envs.config import CommandConfig, EnvConfig
from aerloco.rewards import presets
from aerloco.rewards.compose import RewardConfig
from aerloco.rl.ppo import PPOConfig
from aerloco.robots import ROBOTS


@dataclass(kw_only=True, frozen=True)
class RunConfig:
    """The host loop around the jitted iteration."""

    max_iterations: int = 3000
    seed: int = 0
    save_interval: int = 100  # iterations between checkpoints
    keep_last: int = 3  # checkpoints kept besides the best one
    log_interval: int = 10  # iterations between console summaries
    time_limit_s: float = 0.0  # stop (with a checkpoint) after this much wall time; 0 = no limit
    # Start (and resume) each env at a random point of its episode, as rsl_rl's init_at_random_ep_len.
    random_initial_episode_progress: bool = True

    def __post_init__(self) -> None:
        for name in ("max_iterations", "save_interval", "keep_last", "log_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.time_limit_s >= 0:
            raise ValueError(f"time_limit_s must be >= 0 s (0: no limit), got {self.time_limit_s}")


@dataclass(kw_only=True, frozen=True)
class TaskConfig:
    task: str
    preset: str
    robot: str
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=presets.aer_seed)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    run: RunConfig = field(default_factory=RunConfig)


VELOCITY_PRESETS = ("plain", "energy-<w>")


# The velocity baseline each robot's Isaac Lab flat task uses (Go1's is the Go2's).
VELOCITY_REWARDS: dict[str, Callable[[float], RewardConfig]] = {
    "go2": presets.velocity,
    "go1": presets.velocity,
    "anymal-c": presets.velocity_anymal_c,
}


def _velocity_reward(preset: str, robot: str) -> RewardConfig:
    base = VELOCITY_REWARDS[robot]
    if preset == "plain":
        return base(0.0)
    if preset.startswith("energy-"):
        try:
            weight = float(preset.removeprefix("energy-"))
        except ValueError:
            weight = 0.0
        if weight > 0:
            return base(-weight)
    raise ValueError(
        f"unknown preset {preset!r} for the velocity tasks; allowed: plain, energy-<w> with w > 0 "
        "(e.g. energy-2e-4)"
    )


def _aer_reward(preset: str, robot: str) -> RewardConfig:
    if preset not in presets.PRESETS:
        raise ValueError(f"unknown preset {preset!r} for the aer tasks; allowed: {sorted(presets.PRESETS)}")
    return presets.PRESETS[preset]()


# task -> (robot, default preset, allowed presets for messages, reward factory of (preset, robot))
TASKS: dict[str, tuple[str, str, tuple[str, ...], Callable[[str, str], RewardConfig]]] = {
    f"{robot}-{kind}": (robot, default, allowed, reward)
    for robot in ("go2", "go1", "anymal-c")
    for kind, default, allowed, reward in (
        ("aer", "seed", tuple(presets.PRESETS), _aer_reward),
        ("velocity", "plain", VELOCITY_PRESETS, _velocity_reward),
    )
}


# Command mixes that are part of a preset: `variant` sends 30 % of the commands straight ahead at
# U(0, 1) m/s, which the widening uniform ranges rarely ask for (NOTES #49, #70).
PRESET_COMMANDS: dict[str, dict[str, float]] = {
    "variant": {"slow_forward_fraction": 0.3, "slow_forward_max_mps": 1.0},
}


# Initial action std where PPO's default 1.0 gives nothing to learn from: under the ANYmal C velocity
# task's floored reward almost every step of a std-1 policy scores 0 (NOTES #22), and on a GPU at 4,096
# envs the std then grew to 2.7 on the entropy bonus in 23 M steps (NOTES #54); at 0.5 it learns.
INIT_NOISE_STD: dict[str, float] = {"anymal-c-velocity": 0.5}


def make_task(task: str, preset: str | None = None) -> TaskConfig:
    """The complete default config of `task` with `preset` (the task's default when None)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; allowed: {sorted(TASKS)}")
    robot, default, _, reward = TASKS[task]
    preset = preset or default
    reward_cfg = reward(preset, robot)  # raises first on a preset the task does not have
    spec = ROBOTS[robot]
    env = EnvConfig(
        physics=spec.physics,
        hip_action_scale_factor=spec.hip_action_scale_factor,
        commands=CommandConfig(**PRESET_COMMANDS.get(preset, {})),
    )
    ppo = PPOConfig(init_noise_std=INIT_NOISE_STD.get(task, PPOConfig.init_noise_std))
    return TaskConfig(task=task, preset=preset, robot=robot, env=env, reward=reward_cfg, ppo=ppo)


def build_env(cfg: TaskConfig):
    """The `LocomotionEnv` a config describes (compiles the robot model)."""
    from aerloco.envs.locomotion import LocomotionEnv
    from aerloco.robots import build_model

    return LocomotionEnv(build_model(ROBOTS[cfg.robot], cfg.env.physics), cfg.env, cfg.reward)
