"""Sim-to-sim check: the exported policy (policy.onnx + policy.json through onnxruntime) walking the full
Menagerie Go2 in plain MuJoCo (C bindings, CPU), scored exactly as `aerloco eval` scores the MJX env.

What differs from training, on purpose: every Menagerie collision geom collides (legs, trunk and head
with the floor and with each other), Menagerie's own solver settings (for the Go2: Newton, 100 iterations,
elliptic cones, impratio 100), its joint damping (Go2: 2 Nm s/rad, training: 0), frictionloss (0.2 Nm,
training: 0) and armature, and its torque motors. The PD law of policy.json runs here at the physics rate:
``tau = clip(kp (q_target - q) - kd qdot, +-limit)``, written to ``data.ctrl``; where training lagged its
servos (training_physics.actuator_lag_s), q_target is lagged the same way (`lagged_target`). The timestep
is policy.json's physics_dt_s by default so that the control period and decimation are the trained ones.

Per control step we record, after the last substep:

* stance of each foot: MuJoCo's collision detection lists a contact between that foot sphere and the floor
  (contacts inside the geom margin count: MuJoCo treats them as active constraints);
* base v_x: the free joint's world-frame linear velocity rotated into the base frame;
* mech power: mean over the substeps of ``sum_j |actuator_force_j qdot_j|`` (qdot after each substep);
* a fall (`FallRule`): base height (free-joint z) below `min_base_height_m`, the base upside down
  (projected gravity z > 0, i.e. tilted past 90 deg), any base-body geom (trunk or head) touching the floor,
  or the physics diverging (non-finite state or a MuJoCo bad-acceleration warning). Hip, thigh and calf
  contacts with the floor are not falls by default (training penalises but does not end on them; opt in
  with `FallRule.leg_floor_contact`); their share of control steps is reported in the meta.

Contacts are read from MuJoCo's contact list, which `mj_step` fills from the state at the start of the
substep; the env's foot heights (`geom_xpos` after `mjx.step`) lag by the same one substep.

After a fall the simulation goes on (the signals of a robot on the floor), so every rollout keeps its full
length; `speed_result_from_rollout` then keeps only the survival = 0 flag meaningful. A diverged rollout
stops and its remaining steps are zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from aerloco.analysis.report import SpeedResult, save_results
from aerloco.analysis.rollout import SpeedRollout, joint_stops_rad
from aerloco.deploy.manifest import (
    MANIFEST_FILE,
    ONNX_FILE,
    ONNX_INPUT,
    ONNX_OUTPUT,
    PolicyManifest,
    load_manifest,
)
from aerloco.envs.observations import POLICY_LAYOUT, stack_history

# The env's observation terms, in the order it concatenates them; sim2sim builds a frame of any of them.
SUPPORTED_OBSERVATION = tuple(name for name, _ in POLICY_LAYOUT)
INIT_FOOT_CLEARANCE_M = 0.005  # the env's start: standing pose, feet 5 mm above the floor
RESULTS_FILE = "results.json"


@dataclass(frozen=True)
class FallRule:
    min_base_height_m: float = 0.12
    max_projected_gravity_z: float = 0.0  # > 0: the base's z axis points below the horizon
    base_floor_contact: bool = True  # trunk or head geoms touching the floor end the run
    leg_floor_contact: bool = False  # hip/thigh/calf geoms on the floor: off, as in training (penalised only)


DEFAULT_FALL_RULE = FallRule()


@dataclass(frozen=True)
class SimModel:
    """The full Menagerie model plus the indices sim2sim needs, all in policy joint order (J joints)."""

    mj_model: mujoco.MjModel
    decimation: int
    qpos_adr: np.ndarray  # [J]
    qvel_adr: np.ndarray  # [J]
    actuator_ids: np.ndarray  # [J] actuator driving each joint
    actuator_gear: np.ndarray  # [J] ctrl = tau / gear
    foot_geom_ids: np.ndarray  # [F]
    base_geom_ids: np.ndarray  # collision geoms of the base body (trunk, head)
    leg_geom_ids: np.ndarray  # the robot's other collision geoms except the feet
    floor_geom_id: int
    joint_leg: np.ndarray  # [J] index into foot_geom_ids of the foot each joint moves

    @property
    def physics_dt_s(self) -> float:
        return float(self.mj_model.opt.timestep)


@dataclass(frozen=True)
class SpeedTrace:
    """Sim2sim-only facts of one rollout, beyond what `SpeedRollout` holds."""

    command_vx: float
    fall_time_s: float | None  # first control step flagged as a fall, in s; None if none
    fall_reason: str | None  # "base_height" | "upside_down" | "base_contact" | "leg_contact" | "diverged"
    leg_floor_contact_fraction: float  # share of control steps with a hip/thigh/calf touching the floor


@dataclass(frozen=True)
class Sim2SimResult:
    policy: str
    rollouts: tuple[SpeedRollout, ...]
    traces: tuple[SpeedTrace, ...]
    results: tuple[SpeedResult, ...]
    meta: dict[str, Any]
    results_path: Path | None


# ---------------------------------------------------------------------------------------------- pure maths
def lagged_target(servo_rad: np.ndarray, q_target_rad: np.ndarray, dt_s: float, lag_s: float) -> np.ndarray:
    """The servo's target after one physics step of `dt_s` towards `q_target_rad` [J], as MuJoCo's
    filterexact dynamics of the training model integrate it; `lag_s` 0 follows the target at once."""
    if lag_s == 0:
        return q_target_rad
    return servo_rad + (q_target_rad - servo_rad) * (1.0 - math.exp(-dt_s / lag_s))


def pd_torque_nm(
    q_target_rad: np.ndarray,
    q_rad: np.ndarray,
    qdot_radps: np.ndarray,
    kp_nm_per_rad: np.ndarray,
    kd_nm_s_per_rad: np.ndarray,
    torque_limit_nm: np.ndarray,
) -> np.ndarray:
    """``clip(kp (q_target - q) - kd qdot, -limit, limit)``; all [J] (or broadcastable) -> [J] Nm."""
    tau = kp_nm_per_rad * (q_target_rad - q_rad) - kd_nm_s_per_rad * qdot_radps
    return np.clip(tau, -torque_limit_nm, torque_limit_nm)


def quat_rotate_inverse_np(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(quat)^T v, quat (w, x, y, z) [4], v [3] -> [3]: `aerloco.envs.observations.quat_rotate_inverse` in
    NumPy (the JAX one costs a dispatch per op at every control step)."""
    w, u = quat[0], quat[1:]
    return v * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, v) + 2.0 * u * np.dot(u, v)


def observation_terms(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qpos_adr: np.ndarray,
    qvel_adr: np.ndarray,
    default_joint_pos_rad: np.ndarray,
    command: np.ndarray,
    last_action: np.ndarray,
) -> dict[str, np.ndarray]:
    """The env's raw observation terms from a free-floating robot's qpos [nq] / qvel [nv].

    The free joint's qvel[0:3] is world-frame (rotated into the base frame here), qvel[3:6] is already in
    the base frame; command [3], last_action [J].
    """
    quat = qpos[3:7]
    return {
        "base_lin_vel": quat_rotate_inverse_np(quat, qvel[0:3]),
        "base_ang_vel": np.asarray(qvel[3:6]),
        "projected_gravity": quat_rotate_inverse_np(quat, np.array([0.0, 0.0, -1.0])),
        "velocity_command": np.asarray(command),
        "joint_pos_rel": qpos[qpos_adr] - default_joint_pos_rad,
        "joint_vel_rel": qvel[qvel_adr],
        "last_action": np.asarray(last_action),
    }


def policy_observation(manifest: PolicyManifest, terms: dict[str, np.ndarray]) -> np.ndarray:
    """float32 [D]: ``scale * term`` concatenated in the manifest's order; non-finite entries become 0 as in
    the env."""
    parts = []
    for t in manifest.observation:
        value = np.asarray(terms[t.name], np.float64).reshape(-1)
        if value.shape[0] != t.size:
            raise ValueError(
                f"observation term {t.name!r} has {value.shape[0]} entries, policy.json says {t.size}"
            )
        parts.append(t.scale * value)
    obs = np.concatenate(parts)
    return np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)


# ----------------------------------------------------------------------------------------------- the model
def solver_settings(m: mujoco.MjModel) -> dict[str, Any]:
    """The MuJoCo options that shape contact dynamics, for the results' meta."""
    o = m.opt
    return {
        "timestep_s": float(o.timestep),
        "integrator": mujoco.mjtIntegrator(o.integrator).name,
        "solver": mujoco.mjtSolver(o.solver).name,
        "iterations": int(o.iterations),
        "ls_iterations": int(o.ls_iterations),
        "tolerance": float(o.tolerance),
        "cone": mujoco.mjtCone(o.cone).name,
        "impratio": float(o.impratio),
        "noslip_iterations": int(o.noslip_iterations),
    }


def build_sim_model(
    manifest: PolicyManifest, physics_dt_s: float | None = None, training_joints: bool = False
) -> SimModel:
    """The robot's full Menagerie scene, compiled with its own settings except the timestep.

    Args:
        manifest: the exported policy's manifest (robot, joints, timing).
        physics_dt_s: physics timestep; None keeps policy.json's (and its decimation). Otherwise the
            decimation becomes control_dt_s / physics_dt_s, which must be a whole number.
        training_joints: give the actuated joints training's passive damping and frictionloss, its
            armature where training replaced the model's, and no range constraints where training had
            none (from policy.json's training_physics), to tell their share of a gap from that of
            contacts and solver.
    """
    from aerloco.robots import ROBOTS
    from aerloco.robots.spec import load_spec

    if manifest.robot not in ROBOTS:
        raise ValueError(f"policy.json robot {manifest.robot!r} is unknown; allowed: {sorted(ROBOTS)}")
    dt, decimation = sim_timing(manifest, physics_dt_s)
    spec = load_spec(ROBOTS[manifest.robot])
    spec.option.timestep = dt
    m = spec.compile()
    sim = _index(manifest, m, decimation)
    if training_joints:
        trained = manifest.training_physics
        m.dof_damping[sim.qvel_adr] = trained.get("joint_damping_nm_s_per_rad", 0.0)
        m.dof_frictionloss[sim.qvel_adr] = trained.get("joint_frictionloss_nm", 0.0)
        if "joint_armature_kg_m2" in trained:
            m.dof_armature[sim.qvel_adr] = trained["joint_armature_kg_m2"]
        if trained.get("joint_limits") is False:
            m.jnt_limited[m.dof_jntid[sim.qvel_adr]] = 0
    return sim


def sim_timing(manifest: PolicyManifest, physics_dt_s: float | None) -> tuple[float, int]:
    """(physics timestep s, decimation): policy.json's, or `physics_dt_s` with the decimation that keeps the
    control period; ValueError when `physics_dt_s` does not divide it."""
    if physics_dt_s is None:
        return manifest.physics_dt_s, manifest.decimation
    ratio = manifest.control_dt_s / physics_dt_s if physics_dt_s > 0 else math.nan
    if not (ratio >= 1 and abs(ratio - round(ratio)) < 1e-6):
        raise ValueError(
            f"physics dt {physics_dt_s} s must divide the policy's control period {manifest.control_dt_s} s"
        )
    return physics_dt_s, round(ratio)


def _index(manifest: PolicyManifest, m: mujoco.MjModel, decimation: int) -> SimModel:
    from aerloco.robots.spec import joint_legs

    def gid(name: str) -> int:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if i < 0:
            raise ValueError(f"geom {name!r} of policy.json is not in {manifest.menagerie_model}")
        return i

    joint_ids = []
    for name in manifest.joint_names:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"joint {name!r} of policy.json is not in {manifest.menagerie_model}")
        joint_ids.append(j)
    actuators = []
    for name, j in zip(manifest.joint_names, joint_ids, strict=True):
        hits = [
            a
            for a in range(m.nu)
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == j
        ]
        if len(hits) != 1:
            raise ValueError(
                f"joint {name!r} is driven by {len(hits)} actuators in {manifest.menagerie_model}"
            )
        a = hits[0]
        # ctrl must be a torque: a plain motor has a fixed unit gain and no bias.
        is_motor = (
            m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
            and m.actuator_gainprm[a, 0] == 1.0
        )
        if not is_motor:
            raise ValueError(
                f"actuator of joint {name!r} is not a torque motor; sim2sim writes torques to ctrl"
            )
        actuators.append(a)
    feet = np.array([gid(n) for n in manifest.foot_names], dtype=np.int32)
    floor = _floor_geom(m)
    base_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _base_body(manifest))
    collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
    robot_geoms = np.flatnonzero(collides & (m.geom_bodyid != 0))
    base = robot_geoms[m.geom_bodyid[robot_geoms] == base_body]
    legs = np.setdiff1d(robot_geoms, np.concatenate([base, feet]))
    return SimModel(
        mj_model=m,
        decimation=decimation,
        qpos_adr=m.jnt_qposadr[joint_ids].copy(),
        qvel_adr=m.jnt_dofadr[joint_ids].copy(),
        actuator_ids=np.array(actuators, dtype=np.int32),
        actuator_gear=m.actuator_gear[actuators, 0].copy(),
        foot_geom_ids=feet,
        base_geom_ids=base.astype(np.int32),
        leg_geom_ids=legs.astype(np.int32),
        floor_geom_id=floor,
        joint_leg=joint_legs(m, m.jnt_bodyid[joint_ids], m.geom_bodyid[feet]),
    )


def _base_body(manifest: PolicyManifest) -> str:
    from aerloco.robots import ROBOTS

    return ROBOTS[manifest.robot].base_body


def _floor_geom(m: mujoco.MjModel) -> int:
    planes = [
        g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE
    ]
    if len(planes) != 1:
        raise ValueError(f"the scene has {len(planes)} floor planes, expected 1")
    return planes[0]


def standing_data(sim: SimModel, default_joint_pos_rad: np.ndarray) -> mujoco.MjData:
    """The env's start: upright, joints at the standing pose, at rest, feet 5 mm above the floor."""
    m = sim.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[2] = 0.5
    d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    d.qpos[sim.qpos_adr] = default_joint_pos_rad
    mujoco.mj_kinematics(m, d)
    radius = m.geom_size[sim.foot_geom_ids, 0]
    clearance = float((d.geom_xpos[sim.foot_geom_ids, 2] - radius).min())
    d.qpos[2] += INIT_FOOT_CLEARANCE_M - clearance
    mujoco.mj_forward(m, d)
    return d


def floor_contacts(sim: SimModel, d: mujoco.MjData) -> tuple[np.ndarray, bool, bool]:
    """(foot stance [F] bool, a base geom touches the floor, a leg geom touches the floor) from the contact
    list of the last collision pass."""
    geoms = np.asarray(d.contact.geom[: d.ncon])
    floor = sim.floor_geom_id
    on_floor = geoms[(geoms == floor).any(axis=1)]
    other = np.where(on_floor[:, 0] == floor, on_floor[:, 1], on_floor[:, 0])
    feet = np.isin(sim.foot_geom_ids, other)
    return feet, bool(np.isin(other, sim.base_geom_ids).any()), bool(np.isin(other, sim.leg_geom_ids).any())


def fall_reason(
    qpos: np.ndarray, gravity_b: np.ndarray, base_contact: bool, leg_contact: bool, rule: FallRule
) -> str | None:
    """Which `FallRule` condition the state meets first, or None. qpos [nq], gravity_b [3] (base frame)."""
    if qpos[2] < rule.min_base_height_m:
        return "base_height"
    if gravity_b[2] > rule.max_projected_gravity_z:
        return "upside_down"
    if rule.base_floor_contact and base_contact:
        return "base_contact"
    if rule.leg_floor_contact and leg_contact:
        return "leg_contact"
    return None


# -------------------------------------------------------------------------------------------- the rollout
def _diverged(d: mujoco.MjData) -> bool:
    # MuJoCo resets the state itself on a bad acceleration, so finiteness alone would miss a blow-up.
    bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    return bad or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())


def rollout_speed(
    sim: SimModel,
    manifest: PolicyManifest,
    act: Callable[[np.ndarray], np.ndarray],
    command_vx: float,
    steps: int,
    rule: FallRule = DEFAULT_FALL_RULE,
) -> tuple[SpeedRollout, SpeedTrace]:
    """`steps` control steps at command [command_vx, 0, 0]; `act` maps obs [D] float32 to action [J]."""
    m = sim.mj_model
    default, scale = np.asarray(manifest.default_joint_pos_rad), np.asarray(manifest.action_scale_rad)
    kp, kd = np.asarray(manifest.kp_nm_per_rad), np.asarray(manifest.kd_nm_s_per_rad)
    limit = np.asarray(manifest.torque_limit_nm)
    command = np.array([command_vx, 0.0, 0.0])
    j, f = manifest.num_joints, len(sim.foot_geom_ids)
    contacts, vx, power = np.zeros((steps, f), bool), np.zeros(steps), np.zeros(steps)
    joint_vel, joint_torque = np.zeros((steps, j)), np.zeros((steps, j))
    qpos = np.zeros((steps, m.nq))
    d = standing_data(sim, default)
    lag_s = float(manifest.training_physics.get("actuator_lag_s", 0.0))
    servo_target = default.copy()
    last_action = np.zeros(j)
    fall_step, reason, leg_steps = None, None, 0
    obs = np.zeros(manifest.observation_size, np.float32)
    for t in range(steps):
        frame = policy_observation(
            manifest,
            observation_terms(d.qpos, d.qvel, sim.qpos_adr, sim.qvel_adr, default, command, last_action),
        )
        obs = stack_history(obs, frame, t == 0)  # the env's rule: a start fills every frame
        action = np.asarray(act(obs), np.float64).reshape(j)
        action = np.where(np.isfinite(action), action, 0.0)  # as the env does
        q_target = default + scale * action
        substep_power = 0.0
        if lag_s == 0:
            servo_target = q_target
        for _ in range(sim.decimation):
            tau = pd_torque_nm(servo_target, d.qpos[sim.qpos_adr], d.qvel[sim.qvel_adr], kp, kd, limit)
            d.ctrl[sim.actuator_ids] = tau / sim.actuator_gear
            mujoco.mj_step(m, d)
            servo_target = lagged_target(servo_target, q_target, m.opt.timestep, lag_s)
            substep_power += float(np.abs(d.actuator_force[sim.actuator_ids] * d.qvel[sim.qvel_adr]).sum())
        if _diverged(d):
            fall_step = t if fall_step is None else fall_step
            reason = reason or "diverged"
            break
        feet, base_contact, leg_contact = floor_contacts(sim, d)
        contacts[t], power[t] = feet, substep_power / sim.decimation
        joint_vel[t], joint_torque[t] = d.qvel[sim.qvel_adr], d.actuator_force[sim.actuator_ids]
        qpos[t] = d.qpos
        vx[t] = quat_rotate_inverse_np(d.qpos[3:7], d.qvel[0:3])[0]
        leg_steps += leg_contact
        gravity_b = quat_rotate_inverse_np(d.qpos[3:7], np.array([0.0, 0.0, -1.0]))
        why = fall_reason(d.qpos, gravity_b, base_contact, leg_contact, rule)
        if why is not None and fall_step is None:
            fall_step, reason = t, why
        last_action = action
    dt = manifest.control_dt_s
    rollout = SpeedRollout(
        command_vx=float(command_vx),
        contacts=contacts[None],
        base_vx=vx[None],
        mech_power_w=power[None],
        fell=np.array([fall_step is not None]),
        dt_s=dt,
        joint_vel=joint_vel[None],
        joint_torque=joint_torque[None],
        joint_leg=sim.joint_leg,
        qpos=qpos[None],
        qpos_adr=sim.qpos_adr,
        # From the model as it runs: build_sim_model may have dropped the range constraints.
        joint_stops_rad=joint_stops_rad(m, m.dof_jntid[sim.qvel_adr]),
    )
    trace = SpeedTrace(
        command_vx=float(command_vx),
        fall_time_s=None if fall_step is None else (fall_step + 1) * dt,
        fall_reason=reason,
        leg_floor_contact_fraction=leg_steps / steps,
    )
    return rollout, trace


def onnx_actor(onnx_path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """obs [D] float32 -> action [J] through onnxruntime."""
    from aerloco.deploy.onnx_export import onnx_session

    session = onnx_session(onnx_path)
    return lambda obs: session.run([ONNX_OUTPUT], {ONNX_INPUT: obs[None]})[0][0]


def check_policy_dir(policy_dir: str | Path) -> tuple[Path, Path]:
    """(policy.onnx, policy.json) of an export folder; FileNotFoundError naming what is missing."""
    folder = Path(policy_dir)
    missing = [n for n in (ONNX_FILE, MANIFEST_FILE) if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder} lacks {' and '.join(missing)}: not an export folder (make one with `aerloco export`)"
        )
    return folder / ONNX_FILE, folder / MANIFEST_FILE


def run_sim2sim(
    policy_dir: str | Path,
    speeds: Sequence[float],
    duration_s: float,
    warmup_s: float,
    out_dir: str | Path | None = None,
    physics_dt_s: float | None = None,
    rule: FallRule = DEFAULT_FALL_RULE,
    training_joints: bool = False,
) -> Sim2SimResult:
    """Runs the exported policy in `policy_dir` at each forward speed (m/s), one robot per speed.

    Args:
        policy_dir: folder with policy.onnx and policy.json (from `export_onnx`).
        speeds: commanded forward speeds, m/s.
        duration_s: simulated seconds per speed.
        warmup_s: leading seconds left out of the statistics.
        out_dir: where results.json goes (as `aerloco eval` writes it); None writes nothing.
        physics_dt_s: MuJoCo timestep; None uses policy.json's physics_dt_s and decimation.
        rule: what counts as a fall.
        training_joints: see `build_sim_model`.
    """
    onnx_path, json_path = check_policy_dir(policy_dir)
    if duration_s <= 0 or not 0 <= warmup_s < duration_s:
        raise ValueError(f"need duration_s > 0 and 0 <= warmup_s < duration_s, got {duration_s}, {warmup_s}")
    manifest = load_manifest(json_path)
    unknown = [t.name for t in manifest.observation if t.name not in SUPPORTED_OBSERVATION]
    if unknown:
        raise ValueError(
            f"policy.json observation terms {unknown} are not among those sim2sim builds: "
            f"{SUPPORTED_OBSERVATION}"
        )
    sim = build_sim_model(manifest, physics_dt_s, training_joints)
    act = onnx_actor(onnx_path)
    steps = round(duration_s / manifest.control_dt_s)
    mass_kg = float(sim.mj_model.body_subtreemass[0])
    rollouts, traces = zip(*(rollout_speed(sim, manifest, act, v, steps, rule) for v in speeds), strict=True)
    results = tuple(r.result(mass_kg, warmup_s) for r in rollouts)
    m = sim.mj_model
    meta = {
        "simulator": "mujoco-c",
        "mujoco_version": mujoco.__version__,
        "model": f"{manifest.menagerie_model}/{manifest.scene} (full Menagerie model, torque motors)",
        "solver": solver_settings(m),
        "decimation": sim.decimation,
        "training_joints": training_joints,
        "joint_damping_nm_s_per_rad": m.dof_damping[sim.qvel_adr].tolist(),
        "joint_frictionloss_nm": m.dof_frictionloss[sim.qvel_adr].tolist(),
        "joint_armature_kg_m2": m.dof_armature[sim.qvel_adr].tolist(),
        "source": str(onnx_path),
        "trained_from": manifest.source,
        "iteration": manifest.iteration,
        "task": manifest.task,
        "preset": manifest.preset,
        "mass_kg": mass_kg,
        "joint_names": list(manifest.joint_names),  # order of the per-joint lists
        "joint_torque_limit_nm": list(manifest.torque_limit_nm),
        "envs_per_speed": 1,
        "duration_s": duration_s,
        "warmup_s": warmup_s,
        "contact_rule": "MuJoCo lists a foot-floor contact at the control step's last substep",
        "fall_rule": asdict(rule) | {"also": "non-finite state or MuJoCo bad-acceleration warning"},
        "per_speed": [asdict(t) for t in traces],
    }
    name = Path(policy_dir).resolve().name
    path = None if out_dir is None else save_results(Path(out_dir) / RESULTS_FILE, name, results, meta)
    return Sim2SimResult(name, tuple(rollouts), tuple(traces), results, meta, path)
