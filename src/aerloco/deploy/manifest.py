"""`policy.json`: everything a deployment needs besides the network, next to `policy.onnx`.

The manifest is written from the training config and the compiled training model, so joint order, standing
pose, gains and torque limits are the ones the policy was trained with. Layout (JSON object)::

    format_version, robot, menagerie_model, scene, task, preset, source, iteration,
    joint_names [J] (policy / actuator order), foot_names [F],
    default_joint_pos_rad [J], action_scale_rad [J], action_formula,
    kp_nm_per_rad [J], kd_nm_s_per_rad [J], torque_limit_nm [J], pd_formula,
    control_dt_s, physics_dt_s, decimation,
    observation: [{name, size, scale, unit}, ...] of one frame in input order,
    observation_history_steps (frames stacked, oldest first), observation_size, action_size,
    observation_notes, onnx: {file, input, output, opset, normalization},
    training_physics: {...}   (the MJX training model's solver and joint settings, for reference; with
                               joint_damping_range_nm_s_per_rad / joint_frictionloss_range_nm where
                               training drew them per env, actuator_lag_s where its servos lagged,
                               joint_limits: false where it dropped the joint-range constraints,
                               solver: "cg" where it did not use Newton,
                               solver_tolerance, joint_armature_kg_m2, foot_solimp and foot_solref
                               where it replaced the model's)

Format 2 gives `action_scale_rad` per joint (the Go1's hips move half as far per unit action); format 1
files, whose one number serves every joint, still load.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from aerloco.envs.config import RandomizationConfig
    from aerloco.policy import Policy
    from aerloco.robots.spec import PhysicsConfig, RobotModel

FORMAT_VERSION = 2
ONNX_FILE = "policy.onnx"
MANIFEST_FILE = "policy.json"
ONNX_INPUT = "obs"
ONNX_OUTPUT = "actions"
ACTION_FORMULA = "q_target = default + action_scale * action"
PD_FORMULA = "tau = clip(kp * (q_target - q) - kd * qdot, -torque_limit, torque_limit)"
OBSERVATION_NOTES = (
    "raw values, SI units, body frame; obs = concat(scale * term) in this order. joint_pos_rel = q - default "
    "and joint_vel_rel = qdot in joint_names order; velocity_command = [v_x m/s, v_y m/s, yaw rate rad/s]; "
    "last_action = the previous raw network output (0 at start). The input is the last "
    "observation_history_steps such frames, oldest first; after a reset every one is the first frame. "
    "The ONNX graph normalises internally."
)

# Units of the terms of `aerloco.envs.observations.POLICY_LAYOUT`; a term missing here fails the export, so
# a layout change cannot silently ship a manifest that misdescribes the input.
OBSERVATION_UNITS = {
    "base_lin_vel": "m/s",
    "base_ang_vel": "rad/s",
    "projected_gravity": "unit vector",
    "velocity_command": "m/s, m/s, rad/s",
    "joint_pos_rel": "rad",
    "joint_vel_rel": "rad/s",
    "last_action": "policy output",
}


class ManifestError(ValueError):
    """A policy.json that is missing fields or whose fields disagree with each other."""


@dataclass(frozen=True)
class ObsTerm:
    """One block of the observation vector: `size` entries fed as `scale * value`."""

    name: str
    size: int
    scale: float
    unit: str


@dataclass(frozen=True)
class PolicyManifest:
    """Parsed policy.json. Per-joint tuples have length J, in `joint_names` order."""

    robot: str
    menagerie_model: str
    scene: str
    task: str
    preset: str
    source: str
    iteration: int
    joint_names: tuple[str, ...]
    foot_names: tuple[str, ...]
    default_joint_pos_rad: tuple[float, ...]
    action_scale_rad: tuple[float, ...]
    kp_nm_per_rad: tuple[float, ...]
    kd_nm_s_per_rad: tuple[float, ...]
    torque_limit_nm: tuple[float, ...]
    control_dt_s: float
    physics_dt_s: float
    decimation: int
    observation: tuple[ObsTerm, ...]  # one frame
    history_steps: int = 1
    normalization: str = ""
    opset: int = 0
    training_physics: Mapping[str, Any] = field(default_factory=dict)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def frame_size(self) -> int:
        return sum(t.size for t in self.observation)

    @property
    def observation_size(self) -> int:
        return self.frame_size * self.history_steps


def source_label(path: Path) -> str:
    """The policy file relative to its run or policy folder's parent (`run/checkpoints/ckpt_000786.npz`),
    so that a manifest names where a policy came from without naming a machine's paths."""
    path = Path(path)
    parts = path.parts[-3:] if path.parent.name == "checkpoints" else path.parts[-2:]
    return "/".join(parts)


def manifest_from_training(
    policy: Policy, robot: RobotModel, normalization: str, opset: int
) -> PolicyManifest:
    """The manifest of `policy` trained on `robot` (the compiled training model of its config)."""
    from aerloco.envs.observations import policy_layout
    from aerloco.robots.spec import passive_joint_terms, pd_gains

    cfg, spec = policy.cfg, robot.spec
    j = robot.num_joints
    obs_cfg = cfg.env.observations
    unknown = [n for n, _ in policy_layout(j, obs_cfg) if n not in OBSERVATION_UNITS]
    if unknown:
        raise ManifestError(f"observation terms {unknown} have no unit in aerloco.deploy.manifest")
    phys = cfg.env.physics
    damping, frictionloss = passive_joint_terms(spec, phys)
    kp, kd = pd_gains(spec, phys)
    return PolicyManifest(
        robot=spec.name,
        menagerie_model=spec.menagerie_name,
        scene=spec.scene_entry,
        task=cfg.task,
        preset=cfg.preset,
        source=source_label(policy.source),
        iteration=int(policy.iteration),
        joint_names=tuple(robot.joint_names),
        foot_names=tuple(spec.foot_geoms),
        default_joint_pos_rad=_floats(robot.default_joint_pos_rad),
        action_scale_rad=_floats(robot.action_scale_rad(cfg.env.hip_action_scale_factor)),
        # The env's PD servos share one gain pair; per-joint lists let a deployment tune joints separately.
        kp_nm_per_rad=(float(kp),) * j,
        kd_nm_s_per_rad=(float(kd),) * j,
        torque_limit_nm=_floats(robot.torque_limit_nm),
        control_dt_s=float(cfg.env.control_dt_s),
        physics_dt_s=float(phys.timestep_s),
        decimation=int(cfg.env.decimation),
        # Scale 1: the env feeds unscaled SI values and the normaliser inside the graph does the rest.
        observation=tuple(ObsTerm(n, s, 1.0, OBSERVATION_UNITS[n]) for n, s in policy_layout(j, obs_cfg)),
        history_steps=obs_cfg.history_steps,
        normalization=normalization,
        opset=opset,
        training_physics={
            "simulator": "mujoco-mjx",
            "timestep_s": phys.timestep_s,
            "solver_iterations": phys.solver_iterations,
            "line_search_iterations": phys.line_search_iterations,
            "cone": phys.cone,
            "foot_condim": phys.foot_condim,
            "collisions": "foot spheres vs floor only",
            "joint_damping_nm_s_per_rad": damping,
            "joint_frictionloss_nm": frictionloss,
            "actuators": "PD position servos (MuJoCo) with the kp, kd and torque limits above",
        }
        | _randomised_joints(cfg.env.randomization)
        | ({"actuator_lag_s": phys.actuator_lag_s} if phys.actuator_lag_s > 0 else {})
        | ({} if phys.joint_limits else {"joint_limits": False})
        | ({} if phys.solver == "newton" else {"solver": phys.solver})
        | _replaced(phys, "solver_tolerance", "joint_armature_kg_m2", "foot_solimp", "foot_solref"),
    )


def _replaced(phys: PhysicsConfig, *names: str) -> dict[str, Any]:
    """The physics options among `names` that training set in place of the model's (None: kept)."""
    values = {n: getattr(phys, n) for n in names}
    return {n: list(v) if isinstance(v, tuple) else v for n, v in values.items() if v is not None}


def _randomised_joints(r: RandomizationConfig) -> dict[str, list[float]]:
    """The per-env ranges the passive joint terms were drawn from, where training randomised them."""
    ranges = {
        "joint_damping_range_nm_s_per_rad": r.joint_damping_nm_s_per_rad,
        "joint_frictionloss_range_nm": r.joint_frictionloss_nm,
    }
    return {k: [float(v[0]), float(v[1])] for k, v in ranges.items() if v is not None}


def manifest_to_dict(m: PolicyManifest) -> dict[str, Any]:
    """The JSON document of the module docstring."""
    return {
        "format_version": FORMAT_VERSION,
        "robot": m.robot,
        "menagerie_model": m.menagerie_model,
        "scene": m.scene,
        "task": m.task,
        "preset": m.preset,
        "source": m.source,
        "iteration": m.iteration,
        "joint_names": list(m.joint_names),
        "foot_names": list(m.foot_names),
        "default_joint_pos_rad": list(m.default_joint_pos_rad),
        "action_scale_rad": list(m.action_scale_rad),
        "action_formula": ACTION_FORMULA,
        "kp_nm_per_rad": list(m.kp_nm_per_rad),
        "kd_nm_s_per_rad": list(m.kd_nm_s_per_rad),
        "torque_limit_nm": list(m.torque_limit_nm),
        "pd_formula": PD_FORMULA,
        "control_dt_s": m.control_dt_s,
        "physics_dt_s": m.physics_dt_s,
        "decimation": m.decimation,
        "observation": [
            {"name": t.name, "size": t.size, "scale": t.scale, "unit": t.unit} for t in m.observation
        ],
        "observation_history_steps": m.history_steps,
        "observation_size": m.observation_size,
        "action_size": m.num_joints,
        "observation_notes": OBSERVATION_NOTES,
        "onnx": {
            "file": ONNX_FILE,
            "input": ONNX_INPUT,
            "output": ONNX_OUTPUT,
            "opset": m.opset,
            "normalization": m.normalization,
        },
        "training_physics": dict(m.training_physics),
    }


def manifest_from_dict(doc: Mapping[str, Any]) -> PolicyManifest:
    """Inverse of `manifest_to_dict`, checking that the per-joint fields and sizes agree."""
    try:
        m = PolicyManifest(
            robot=str(doc["robot"]),
            menagerie_model=str(doc["menagerie_model"]),
            scene=str(doc["scene"]),
            task=str(doc["task"]),
            preset=str(doc["preset"]),
            source=str(doc["source"]),
            iteration=int(doc["iteration"]),
            joint_names=tuple(str(n) for n in doc["joint_names"]),
            foot_names=tuple(str(n) for n in doc["foot_names"]),
            default_joint_pos_rad=_floats(doc["default_joint_pos_rad"]),
            action_scale_rad=_action_scale(doc["action_scale_rad"], len(doc["joint_names"])),
            kp_nm_per_rad=_floats(doc["kp_nm_per_rad"]),
            kd_nm_s_per_rad=_floats(doc["kd_nm_s_per_rad"]),
            torque_limit_nm=_floats(doc["torque_limit_nm"]),
            control_dt_s=float(doc["control_dt_s"]),
            physics_dt_s=float(doc["physics_dt_s"]),
            decimation=int(doc["decimation"]),
            observation=tuple(
                ObsTerm(str(t["name"]), int(t["size"]), float(t["scale"]), str(t.get("unit", "")))
                for t in doc["observation"]
            ),
            history_steps=int(doc.get("observation_history_steps", 1)),
            normalization=str(doc.get("onnx", {}).get("normalization", "")),
            opset=int(doc.get("onnx", {}).get("opset", 0)),
            training_physics=dict(doc.get("training_physics", {})),
        )
    except KeyError as err:
        raise ManifestError(f"policy.json lacks the field {err}") from None
    except (TypeError, ValueError) as err:
        raise ManifestError(f"policy.json has a malformed field: {err}") from None
    _check(m, doc)
    return m


def _action_scale(value: Any, num_joints: int) -> tuple[float, ...]:
    """Format 2's per-joint list, or format 1's one number for every joint."""
    if isinstance(value, int | float):
        return (float(value),) * num_joints
    return _floats(value)


def _check(m: PolicyManifest, doc: Mapping[str, Any]) -> None:
    j = m.num_joints
    per_joint = (
        "default_joint_pos_rad",
        "action_scale_rad",
        "kp_nm_per_rad",
        "kd_nm_s_per_rad",
        "torque_limit_nm",
    )
    for name in per_joint:
        if len(getattr(m, name)) != j:
            raise ManifestError(
                f"policy.json {name} has {len(getattr(m, name))} entries, joint_names has {j}"
            )
    if m.history_steps < 1:
        raise ManifestError(f"policy.json observation_history_steps must be >= 1, got {m.history_steps}")
    if "observation_size" in doc and int(doc["observation_size"]) != m.observation_size:
        raise ManifestError(
            f"policy.json observation sizes x observation_history_steps give {m.observation_size}, "
            f"observation_size says {doc['observation_size']}"
        )
    if m.decimation < 1 or m.physics_dt_s <= 0:
        raise ManifestError(
            f"policy.json needs decimation >= 1 and physics_dt_s > 0, got {m.decimation}, {m.physics_dt_s}"
        )
    if not np.isclose(m.physics_dt_s * m.decimation, m.control_dt_s, rtol=1e-6):
        raise ManifestError(
            f"policy.json control_dt_s {m.control_dt_s} != physics_dt_s {m.physics_dt_s} x decimation "
            f"{m.decimation}"
        )


def save_manifest(m: PolicyManifest, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(manifest_to_dict(m), indent=2, allow_nan=False) + "\n")
    return path


def load_manifest(path: Path) -> PolicyManifest:
    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ManifestError(f"{path} is not JSON ({err})") from None
    if not isinstance(doc, dict):
        raise ManifestError(f"{path} holds no JSON object")
    return manifest_from_dict(doc)


def _floats(values) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(values, dtype=float).reshape(-1))
