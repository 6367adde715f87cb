"""Robot specs and the MjSpec edits that turn a Menagerie model into a training model.

A `RobotSpec` holds every robot-specific number (standing pose, PD gains, foot geoms, which bodies may
not touch the ground). `build_model` loads the robot's Menagerie scene through `mujoco_menagerie` and
edits it with `mujoco.MjSpec`: torque motors become PD position servos whose force limits are the
motors' original control ranges, visual meshes are dropped (kept with `keep_visuals=True` for
rendering), and only the foot spheres collide with the floor. Nothing is assumed about joint order:
`RobotModel.joint_names` is read from the compiled model's actuators.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np


class RobotModelError(RuntimeError):
    """The robot's Menagerie files are missing or the spec does not match the model."""


_CHOICES = {
    "solver": {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG},
    "cone": {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC},
}
_FOOT_CONDIMS = (1, 3, 4, 6)  # MuJoCo's: normal only, + 2 sliding, + torsional, + 2 rolling directions


@dataclass(kw_only=True, frozen=True)
class PhysicsConfig:
    """Solver settings of the training model."""

    timestep_s: float = 0.005
    # "newton" (MuJoCo's default) or "cg": conjugate gradient, cheaper trips (no Hessian to factor) but
    # more of them, 16 to match Newton's 4 and slower overall (benchmarks/NOTES.md #51); MJX has no PGS.
    solver: str = "newton"
    solver_iterations: int = 4
    line_search_iterations: int = 6
    # Newton stops early once both its scaled cost improvement and gradient fall below this; None keeps
    # the model's (MuJoCo's 1e-8). A batch's loop runs until its slowest env stops (benchmarks/NOTES.md #47).
    solver_tolerance: float | None = None
    foot_condim: int = 3  # normal + 2 tangential friction directions
    # False drops the joint-range constraints from the solver (12 of the Go2's 28 constraint rows, which
    # MJX solves in every step, active or not); the ranges stay in the model for the dof_pos_limits penalty.
    joint_limits: bool = True
    cone: str = "pyramidal"  # "pyramidal" or "elliptic"
    # Passive joint terms; None keeps the robot spec's (0 for the Go2, whose Menagerie model has 2 and 0.2).
    joint_damping_nm_s_per_rad: float | None = None
    joint_frictionloss_nm: float | None = None
    # Reflected rotor inertia of each actuated joint, kg m^2; None keeps the model's (Menagerie's Go2 and
    # Go1: 0.01). legged_gym and walk-these-ways, the official code's base, give their assets 0.
    joint_armature_kg_m2: float | None = None
    # Time constant (s) of a first-order lag between each PD target and the servo, MuJoCo's filterexact
    # actuator dynamics; 0 is the ideal PD. A real motor does not follow its target at once (the official
    # AER code drives its Go1 through an actuator network fitted to such responses).
    actuator_lag_s: float = 0.0
    # PD gains of every servo; None keeps the robot spec's (Go2: 25 and 0.5). Motor-strength
    # randomisation scales whichever applies.
    kp_nm_per_rad: float | None = None
    kd_nm_s_per_rad: float | None = None
    # Foot-floor contact impedance; None keeps the model's. Menagerie's Go2 feet (solimp 0.015 1 0.022) are
    # soft at first touch: a loaded foot sinks ~5 mm and creeps outwards (~8 mm/s standing), where the
    # official code's rigid PhysX contact holds. MuJoCo's defaults are (0.9, 0.95, 0.001) and (0.02, 1).
    foot_solimp: tuple[float, float, float] | None = None  # (dmin, dmax, width m)
    foot_solref: tuple[float, float] | None = None  # (time constant s, damping ratio)

    def __post_init__(self) -> None:
        if not self.timestep_s > 0:
            raise ValueError(f"physics.timestep_s must be > 0 s, got {self.timestep_s}")
        for name in ("solver", "cone"):
            if getattr(self, name) not in _CHOICES[name]:
                raise ValueError(
                    f"physics.{name} {getattr(self, name)!r} is not allowed; allowed: {list(_CHOICES[name])}"
                )
        for name in ("solver_iterations", "line_search_iterations"):
            if not getattr(self, name) >= 1:
                raise ValueError(f"physics.{name} must be >= 1, got {getattr(self, name)}")
        if self.foot_condim not in _FOOT_CONDIMS:
            raise ValueError(
                f"physics.foot_condim must be one of {list(_FOOT_CONDIMS)}, got {self.foot_condim}"
            )
        if self.kp_nm_per_rad is not None and not self.kp_nm_per_rad > 0:
            raise ValueError(f"physics.kp_nm_per_rad must be > 0, got {self.kp_nm_per_rad}")
        if self.kd_nm_s_per_rad is not None and not self.kd_nm_s_per_rad >= 0:
            raise ValueError(f"physics.kd_nm_s_per_rad must be >= 0, got {self.kd_nm_s_per_rad}")
        if not self.actuator_lag_s >= 0:
            raise ValueError(f"physics.actuator_lag_s must be >= 0 s, got {self.actuator_lag_s}")
        if self.joint_armature_kg_m2 is not None and not self.joint_armature_kg_m2 >= 0:
            raise ValueError(f"physics.joint_armature_kg_m2 must be >= 0, got {self.joint_armature_kg_m2}")
        if self.solver_tolerance is not None and not self.solver_tolerance >= 0:
            raise ValueError(f"physics.solver_tolerance must be >= 0, got {self.solver_tolerance}")
        if self.foot_solimp is not None and not (
            0 < min(self.foot_solimp[:2]) and max(self.foot_solimp[:2]) <= 1 and self.foot_solimp[2] > 0
        ):
            raise ValueError(
                f"physics.foot_solimp must be (dmin, dmax in (0, 1], width > 0 m), got {self.foot_solimp}"
            )
        if self.foot_solref is not None and not min(self.foot_solref) > 0:
            raise ValueError(
                f"physics.foot_solref must be (time constant > 0 s, ratio > 0), got {self.foot_solref}"
            )


@dataclass(kw_only=True, frozen=True)
class RobotSpec:
    """Everything robot-specific. Joint patterns are regular expressions over joint names."""

    name: str
    menagerie_name: str
    scene_entry: str = "scene"
    base_body: str
    foot_geoms: tuple[str, ...]  # policy foot order, e.g. FL, FR, RL, RR
    # Bodies holding each unnamed foot sphere, in `foot_geoms` order; the sphere gets that name (ANYmal C).
    foot_bodies: tuple[str, ...] = ()
    default_joint_pos_rad: dict[str, float]  # pattern -> standing angle
    kp_nm_per_rad: float
    kd_nm_s_per_rad: float
    action_scale_rad: float  # joint target = default + scale * action
    # The abduction joints, and the factor on their action scale that the robot's tasks train with
    # (walk-these-ways' `hip_scale_reduction`: 0.5 for its Go1). Tasks copy it into the env config.
    hip_joints: str = r".*_hip_joint"
    hip_action_scale_factor: float = 1.0
    joint_damping_nm_s_per_rad: float = 0.0  # passive, on top of kd
    joint_frictionloss_nm: float = 0.0
    # The solver settings the robot's tasks simulate with (their `env.physics`, which `--set env.physics.*`
    # overrides): Newton iterations enough for its foot contacts to converge, and MuJoCo's 6 line-search
    # steps unless a policy trained with fewer was checked against one trained with 6. `build_model`
    # without a physics config builds with these.
    physics: PhysicsConfig = PhysicsConfig()
    # Bodies (name patterns) whose collision geoms count as undesired ground contacts.
    undesired_contact_bodies: tuple[str, ...] = ()
    # Base collision geoms whose centre lies forward of this x (m, base frame) form the head: an
    # undesired contact. The others form the trunk: touching the floor terminates the episode.
    head_min_x_m: float = float("inf")


@dataclass(kw_only=True, frozen=True)
class RobotModel:
    """A compiled training model plus the indices the env needs, all in actuator (policy) order."""

    spec: RobotSpec
    mj_model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray  # [J] qpos index of each actuated joint
    qvel_adr: np.ndarray  # [J]
    default_joint_pos_rad: np.ndarray  # [J]
    joint_range_rad: np.ndarray  # [J, 2]
    torque_limit_nm: np.ndarray  # [J]
    base_body_id: int
    foot_geom_ids: np.ndarray  # [F]
    foot_radius_m: np.ndarray  # [F]
    trunk_geom_ids: np.ndarray  # geoms whose floor contact terminates
    undesired_geom_ids: np.ndarray  # geoms whose floor contact is penalised
    undesired_geom_group: np.ndarray  # body index of each undesired geom, to count bodies not geoms
    num_undesired_bodies: int
    floor_geom_id: int
    hip_joint_mask: np.ndarray  # [J] bool, the joints `spec.hip_joints` names
    joint_leg: np.ndarray  # [J] index into `foot_geom_ids` of the foot each joint moves

    def action_scale_rad(self, hip_factor: float) -> np.ndarray:
        """[J] joint target per unit action: the spec's scale, times `hip_factor` on the hip joints."""
        return self.spec.action_scale_rad * np.where(self.hip_joint_mask, hip_factor, 1.0)

    @property
    def total_mass_kg(self) -> float:
        return float(self.mj_model.body_subtreemass[0])

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)


def load_spec(robot: RobotSpec) -> mujoco.MjSpec:
    """Parses the robot's Menagerie scene, with a one-line error naming MENAGERIE_ROOT when absent."""
    import mujoco_menagerie

    try:
        return mujoco_menagerie.get(robot.menagerie_name).spec(robot.scene_entry)
    except (mujoco_menagerie.MenagerieError, FileNotFoundError, ValueError, OSError) as err:
        raise RobotModelError(
            f"cannot load Menagerie model {robot.menagerie_name!r} ({err}); set MENAGERIE_ROOT to a folder "
            f"holding {robot.menagerie_name}/ (for example the repository's ../shared/menagerie) or allow "
            "mujoco-menagerie to download it"
        ) from None


def build_model(
    robot: RobotSpec, physics: PhysicsConfig | None = None, keep_visuals: bool = False
) -> RobotModel:
    """Builds the training (or, with `keep_visuals`, rendering) model of `robot`, simulated with
    `physics` (default: the robot's own, `robot.physics`)."""
    physics = robot.physics if physics is None else physics
    spec = load_spec(robot)
    _name_feet(spec, robot)
    _set_options(spec, physics)
    _set_joints(spec, robot, physics)
    limits = _to_position_servos(spec, *pd_gains(robot, physics), physics.actuator_lag_s)
    if not keep_visuals:
        _drop_visual_assets(spec)
    floor = _feet_only_collisions(spec, robot, physics)
    mj_model = spec.compile()
    return _index(robot, mj_model, limits, floor)


def _name_feet(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    for name, body_name in zip(robot.foot_geoms, robot.foot_bodies, strict=False):
        body = spec.body(body_name)
        spheres = [g for g in body.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE] if body else []
        if len(spheres) != 1:
            raise RobotModelError(f"body {body_name!r} of {robot.menagerie_name} has no single foot sphere")
        spheres[0].name = name


def _set_options(spec: mujoco.MjSpec, physics: PhysicsConfig) -> None:
    spec.option.timestep = physics.timestep_s
    spec.option.solver = _CHOICES["solver"][physics.solver]
    spec.option.iterations = physics.solver_iterations
    spec.option.ls_iterations = physics.line_search_iterations
    if physics.solver_tolerance is not None:
        spec.option.tolerance = physics.solver_tolerance
    spec.option.cone = _CHOICES["cone"][physics.cone]


def passive_joint_terms(robot: RobotSpec, physics: PhysicsConfig) -> tuple[float, float]:
    """(damping N m s/rad, frictionloss N m): the physics config's, else the robot's."""
    damping = physics.joint_damping_nm_s_per_rad
    friction = physics.joint_frictionloss_nm
    return (
        robot.joint_damping_nm_s_per_rad if damping is None else damping,
        robot.joint_frictionloss_nm if friction is None else friction,
    )


def pd_gains(robot: RobotSpec, physics: PhysicsConfig) -> tuple[float, float]:
    """(kp N m/rad, kd N m s/rad): the physics config's, else the robot's."""
    kp, kd = physics.kp_nm_per_rad, physics.kd_nm_s_per_rad
    return (robot.kp_nm_per_rad if kp is None else kp, robot.kd_nm_s_per_rad if kd is None else kd)


def _set_joints(spec: mujoco.MjSpec, robot: RobotSpec, physics: PhysicsConfig) -> None:
    damping_nm_s_per_rad, frictionloss_nm = passive_joint_terms(robot, physics)
    for joint in spec.joints:
        if joint.type == mujoco.mjtJoint.mjJNT_FREE:
            continue
        joint.damping = [damping_nm_s_per_rad, 0.0, 0.0]  # linear coefficient only
        joint.frictionloss = frictionloss_nm
        if physics.joint_armature_kg_m2 is not None:
            joint.armature = physics.joint_armature_kg_m2
        if not physics.joint_limits:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _to_position_servos(
    spec: mujoco.MjSpec, kp_nm_per_rad: float, kd_nm_s_per_rad: float, lag_s: float
) -> dict[str, float]:
    """Replaces the actuators by PD servos, their targets lagged by `lag_s` where > 0; returns each one's
    torque limit: its forcerange where the model gives one (position actuators, e.g. Go1), else the
    ctrlrange of its torque motor (Go2)."""
    limits = {}
    for act in spec.actuators:
        source = act.forcerange if np.any(act.forcerange) else act.ctrlrange
        limit = float(np.max(np.abs(source)))
        if limit <= 0:
            raise RobotModelError(f"actuator {act.name!r} has no force or control range for its torque limit")
        limits[act.name] = limit
        # MuJoCo's convention for a lagged servo: filterexact dynamics, and the force reads the activation
        # of the start of the physics step (actearly off), so the target also waits one physics step.
        act.set_to_position(kp=kp_nm_per_rad, kv=kd_nm_s_per_rad, timeconst=lag_s or -1)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-limit, limit])
    return limits


def _drop_visual_assets(spec: mujoco.MjSpec) -> None:
    """Mesh geoms, meshes and image textures: physics needs none of them, and without them a robot
    folder of XML files alone compiles (ANYmal C's materials name PNG textures)."""
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    for texture in list(spec.textures):
        if texture.file:
            spec.delete(texture)
    for material in spec.materials:
        material.textures = [""] * len(material.textures)


def _feet_only_collisions(spec: mujoco.MjSpec, robot: RobotSpec, physics: PhysicsConfig) -> str:
    """Only foot-floor pairs collide: feet have contype 1, the floor conaffinity 1, the rest nothing."""
    floor = None
    for geom in spec.geoms:
        if geom.parent.name == "world" and geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            floor = geom.name or "floor"
            geom.name = floor
            geom.contype, geom.conaffinity = 0, 1
        elif geom.name in robot.foot_geoms:
            geom.contype, geom.conaffinity = 1, 0
            geom.condim = physics.foot_condim
            if physics.foot_solimp is not None:  # the feet have priority: their impedance is the contact's
                geom.solimp = [*physics.foot_solimp, *geom.solimp[3:]]
            if physics.foot_solref is not None:
                geom.solref = list(physics.foot_solref)
        else:
            geom.contype, geom.conaffinity = 0, 0
    if floor is None:
        raise RobotModelError(f"scene {robot.scene_entry!r} of {robot.menagerie_name!r} has no floor plane")
    return floor


def _resolve_pattern_values(names: tuple[str, ...], table: dict[str, float], what: str) -> np.ndarray:
    out = np.full(len(names), np.nan)
    for pattern, value in table.items():
        hits = [i for i, n in enumerate(names) if re.fullmatch(pattern, n)]
        if not hits:
            raise RobotModelError(f"{what} pattern {pattern!r} matches no joint of {names}")
        out[hits] = value
    missing = [n for n, v in zip(names, out, strict=True) if np.isnan(v)]
    if missing:
        raise RobotModelError(f"{what} gives no value for joints {missing}")
    return out


def _index(robot: RobotSpec, m: mujoco.MjModel, limits: dict[str, float], floor: str) -> RobotModel:
    def name(obj: mujoco.mjtObj, i: int) -> str:
        return mujoco.mj_id2name(m, obj, i) or ""

    act_names = [name(mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    joint_ids = m.actuator_trnid[:, 0]
    joint_names = tuple(name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in joint_ids)
    base_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.base_body)
    if base_id < 0:
        raise RobotModelError(f"base body {robot.base_body!r} not in {robot.menagerie_name}")
    foot_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in robot.foot_geoms])
    if (foot_ids < 0).any():
        raise RobotModelError(f"foot geoms {robot.foot_geoms} not all in {robot.menagerie_name}")
    trunk, undesired, group = _contact_geoms(robot, m, base_id, name)
    return RobotModel(
        spec=robot,
        mj_model=m,
        joint_names=joint_names,
        qpos_adr=m.jnt_qposadr[joint_ids].copy(),
        qvel_adr=m.jnt_dofadr[joint_ids].copy(),
        default_joint_pos_rad=_resolve_pattern_values(
            joint_names, robot.default_joint_pos_rad, "standing pose"
        ),
        joint_range_rad=m.jnt_range[joint_ids].copy(),
        torque_limit_nm=np.array([limits[a] for a in act_names]),
        base_body_id=base_id,
        foot_geom_ids=foot_ids,
        foot_radius_m=m.geom_size[foot_ids, 0].copy(),
        trunk_geom_ids=trunk,
        undesired_geom_ids=undesired,
        undesired_geom_group=group,
        num_undesired_bodies=int(group.max() + 1) if len(group) else 0,
        floor_geom_id=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, floor),
        hip_joint_mask=_hip_mask(robot, joint_names),
        joint_leg=joint_legs(m, m.jnt_bodyid[joint_ids], m.geom_bodyid[foot_ids]),
    )


def joint_legs(m: mujoco.MjModel, joint_bodies: np.ndarray, foot_bodies: np.ndarray) -> np.ndarray:
    """[J] the foot whose body descends from each joint's body (robots list joints in their own order:
    Menagerie's Go1 starts with FR, its foot list with FL)."""

    def ancestors(body: int) -> set[int]:
        chain = {body}
        while body:
            body = int(m.body_parentid[body])
            chain.add(body)
        return chain

    feet = [ancestors(int(b)) for b in foot_bodies]
    legs = [[f for f, chain in enumerate(feet) if int(j) in chain] for j in joint_bodies]
    if any(len(hits) != 1 for hits in legs):
        raise RobotModelError(f"each actuated joint must move exactly one foot, got feet {legs}")
    return np.array([hits[0] for hits in legs])


def _hip_mask(robot: RobotSpec, joint_names: tuple[str, ...]) -> np.ndarray:
    mask = np.array([re.fullmatch(robot.hip_joints, n) is not None for n in joint_names])
    if not mask.any():
        raise RobotModelError(f"hip pattern {robot.hip_joints!r} matches no joint of {joint_names}")
    return mask


def _contact_geoms(robot: RobotSpec, m: mujoco.MjModel, base_id: int, name) -> tuple[np.ndarray, ...]:
    """Splits the robot's collision geoms (group 3 in Menagerie) into trunk and undesired sets."""
    trunk, undesired, owners = [], [], []
    collision = [g for g in range(m.ngeom) if m.geom_group[g] == 3 and m.geom_bodyid[g] != 0]
    for g in collision:
        body = int(m.geom_bodyid[g])
        if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) in robot.foot_geoms:
            continue
        if body == base_id:
            if m.geom_pos[g, 0] > robot.head_min_x_m:
                undesired.append(g)
                owners.append(("head", body))
            else:
                trunk.append(g)
        elif any(re.search(p, name(mujoco.mjtObj.mjOBJ_BODY, body)) for p in robot.undesired_contact_bodies):
            undesired.append(g)
            owners.append(("body", body))
    labels = {o: i for i, o in enumerate(dict.fromkeys(owners))}
    group = np.array([labels[o] for o in owners], dtype=np.int32)
    return np.array(trunk, dtype=np.int32), np.array(undesired, dtype=np.int32), group
