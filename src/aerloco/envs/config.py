"""Typed configuration of the locomotion env. Every number names its unit."""

from __future__ import annotations

from dataclasses import dataclass, field

from aerloco.robots.spec import PhysicsConfig


@dataclass(kw_only=True, frozen=True)
class CommandConfig:
    """Velocity commands, resampled every `resample_time_s` from ranges held in the env state."""

    resample_time_s: float = 10.0
    # Starting ranges (low, high): v_x, v_y in m/s, w_z in rad/s.
    lin_vel_x_mps: tuple[float, float] = (-1.0, 1.0)
    lin_vel_y_mps: tuple[float, float] = (-1.0, 1.0)
    ang_vel_z_radps: tuple[float, float] = (-1.0, 1.0)
    standing_fraction: float = 0.02  # share of envs given a zero command
    # Share of the other commands that are straight ahead, v_x ~ U(slow_forward_min_mps,
    # slow_forward_max_mps) with v_y = w_z = 0: the uniform ranges, once widened, rarely ask for a slow
    # straight walk, or for any one band of straight-ahead speeds.
    slow_forward_fraction: float = 0.0
    slow_forward_min_mps: float = 0.0
    slow_forward_max_mps: float = 1.0


@dataclass(kw_only=True, frozen=True)
class CurriculumConfig:
    """The tutorial's rule: once per episode length, widen v_x and v_y by `step_mps` each side while the
    mean episodic linear-tracking reward per second exceeds `threshold` x its weight."""

    enabled: bool = True
    step_mps: float = 0.1
    threshold: float = 0.8  # fraction of the tracking term's weight
    limit_lin_vel_x_mps: tuple[float, float] = (-1.0, 3.0)
    limit_lin_vel_y_mps: tuple[float, float] = (-1.0, 1.0)


@dataclass(kw_only=True, frozen=True)
class NoiseConfig:
    """Uniform observation noise half-widths (Isaac Lab's velocity task)."""

    enabled: bool = True
    lin_vel_mps: float = 0.1
    ang_vel_radps: float = 0.2
    gravity: float = 0.05
    joint_pos_rad: float = 0.01
    joint_vel_radps: float = 1.5


@dataclass(kw_only=True, frozen=True)
class ObservationConfig:
    """What the policy observes; the critic always sees the current full frame and the privileged terms.

    The default is Isaac Lab's velocity task. `base_lin_vel=False` with `history_steps` > 1 is the
    official AER code's (walk-these-ways') proprioceptive policy: no base velocity, which a robot has
    no sensor for, but the last frames stacked, from which the policy infers its speed.
    """

    base_lin_vel: bool = True  # include the body-frame base linear velocity (3 entries per frame)
    history_steps: int = 1  # frames stacked, oldest first; a reset fills them with its first frame


@dataclass(kw_only=True, frozen=True)
class RandomizationConfig:
    """Domain randomisation, sampled per env at every reset."""

    friction: tuple[float, float] = (0.6, 1.0)  # foot sliding friction coefficient
    added_base_mass_kg: tuple[float, float] = (-1.0, 3.0)
    motor_strength: tuple[float, float] = (0.9, 1.1)  # scales Kp, Kd and the torque limit
    init_yaw_rad: float = 3.14159  # yaw ~ U(-x, x)
    init_base_vel_mps: float = 0.2  # each linear and angular velocity component ~ U(-x, x)
    init_joint_offset_rad: float = 0.05
    push_enabled: bool = False
    push_interval_s: float = 12.0
    push_vel_mps: float = 0.5  # xy kick ~ U(-x, x)
    # Added to gravity, each world axis ~ U(-x, x) m/s^2, redrawn every interval: a slowly changing
    # slope and push the policy does not observe (the official AER code: 1.0 every 8 s). 0 = off.
    gravity_offset_mps2: float = 0.0
    gravity_interval_s: float = 8.0
    # Passive damping and friction loss of every actuated joint, (low, high); None keeps the physics
    # config's constant. A range from 0 to Menagerie's values (Go2: 2 and 0.2) trains a policy for both.
    joint_damping_nm_s_per_rad: tuple[float, float] | None = None
    joint_frictionloss_nm: tuple[float, float] | None = None


@dataclass(kw_only=True, frozen=True)
class EnvConfig:
    num_envs: int = 4096
    episode_length_s: float = 20.0
    decimation: int = 4  # physics steps per control step
    # Multiplies the hip (abduction) joints' action scale; the tasks set the robot's value (Go1: 0.5).
    hip_action_scale_factor: float = 1.0
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    observations: ObservationConfig = field(default_factory=ObservationConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    foot_contact_height_m: float = 0.003  # a foot whose sphere bottom is below this is in stance
    body_contact_height_m: float = 0.0  # a non-colliding geom whose lowest point is below this touches

    def __post_init__(self) -> None:
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        if self.decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {self.decimation}")
        if not self.hip_action_scale_factor > 0:
            raise ValueError(f"hip_action_scale_factor must be > 0, got {self.hip_action_scale_factor}")
        if self.episode_length_s <= 0:
            raise ValueError(f"episode_length_s must be > 0, got {self.episode_length_s}")
        c, k, r = self.commands, self.curriculum, self.randomization
        for name, (lo, hi) in {
            "commands.lin_vel_x_mps": c.lin_vel_x_mps,
            "commands.lin_vel_y_mps": c.lin_vel_y_mps,
            "commands.ang_vel_z_radps": c.ang_vel_z_radps,
            "curriculum.limit_lin_vel_x_mps": k.limit_lin_vel_x_mps,
            "curriculum.limit_lin_vel_y_mps": k.limit_lin_vel_y_mps,
            "randomization.friction": r.friction,
            "randomization.added_base_mass_kg": r.added_base_mass_kg,
            "randomization.motor_strength": r.motor_strength,
        }.items():
            if lo > hi:
                raise ValueError(f"{name} must be (low, high) with low <= high, got {(lo, hi)}")
        for name, value in {
            "commands.resample_time_s": c.resample_time_s,
            "curriculum.threshold": k.threshold,
            "randomization.push_interval_s": r.push_interval_s,
            "randomization.gravity_interval_s": r.gravity_interval_s,
        }.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not k.step_mps >= 0:
            raise ValueError(f"curriculum.step_mps must be >= 0, got {k.step_mps}")
        if not r.gravity_offset_mps2 >= 0:
            raise ValueError(
                f"randomization.gravity_offset_mps2 must be >= 0 m/s^2 (0: off), got {r.gravity_offset_mps2}"
            )
        for name, bounds in {
            "randomization.joint_damping_nm_s_per_rad": r.joint_damping_nm_s_per_rad,
            "randomization.joint_frictionloss_nm": r.joint_frictionloss_nm,
        }.items():
            if bounds is not None and not 0.0 <= bounds[0] <= bounds[1]:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got {bounds}")
        for name, share in {
            "commands.standing_fraction": c.standing_fraction,
            "commands.slow_forward_fraction": c.slow_forward_fraction,
        }.items():
            if not 0.0 <= share <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {share}")
        if self.observations.history_steps < 1:
            raise ValueError(
                f"observations.history_steps must be an integer >= 1, got {self.observations.history_steps}"
            )
        if not 0 <= c.slow_forward_min_mps < c.slow_forward_max_mps:
            raise ValueError(
                "commands.slow_forward_min_mps and slow_forward_max_mps must satisfy 0 <= min < max, "
                f"got {c.slow_forward_min_mps} and {c.slow_forward_max_mps}"
            )

    @property
    def control_dt_s(self) -> float:
        return self.physics.timestep_s * self.decimation

    @property
    def episode_length_steps(self) -> int:
        return round(self.episode_length_s / self.control_dt_s)
