"""The Go2 training model as built from Menagerie through MjSpec."""

import dataclasses

import mujoco
import numpy as np
import pytest

from aerloco.robots import ANYMAL_C, GO1, GO2, ROBOTS, PhysicsConfig, RobotModelError, build_model


def test_actuators_are_pd_servos_with_the_motor_limits(go2_model):
    m = go2_model.mj_model
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 25.0)
    np.testing.assert_allclose(m.actuator_biasprm[:, :3], np.tile([0.0, -25.0, -0.5], (12, 1)))
    # Menagerie's motor ctrlrange: 23.7 N m hip and thigh, 45.43 N m calf.
    np.testing.assert_allclose(go2_model.torque_limit_nm, [23.7, 23.7, 45.43] * 4)
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], [23.7, 23.7, 45.43] * 4)
    assert not m.actuator_ctrllimited.any()


def test_joint_order_comes_from_the_actuators(go2_model):
    names = go2_model.joint_names
    assert names[:3] == ("FL_hip_joint", "FL_thigh_joint", "FL_calf_joint") and len(names) == 12
    expected = {"hip": 0.1, "thigh": 0.8, "calf": -1.5}
    assert go2_model.default_joint_pos_rad[names.index("FR_hip_joint")] == -0.1
    assert go2_model.default_joint_pos_rad[names.index("RL_thigh_joint")] == 1.0
    assert go2_model.default_joint_pos_rad[names.index("FL_thigh_joint")] == expected["thigh"]
    assert go2_model.default_joint_pos_rad[names.index("RR_calf_joint")] == expected["calf"]


def test_only_feet_collide_with_the_floor(go2_model):
    m = go2_model.mj_model
    feet = set(go2_model.foot_geom_ids.tolist())
    for g in range(m.ngeom):
        collides_with_floor = bool(m.geom_contype[g] & m.geom_conaffinity[go2_model.floor_geom_id])
        assert collides_with_floor == (g in feet), mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    assert (m.geom_condim[go2_model.foot_geom_ids] == 3).all()


def test_solver_options_and_no_meshes(go2_model):
    m = go2_model.mj_model
    assert m.opt.timestep == 0.005 and m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.iterations == 4 and m.nmesh == 0
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON


def test_conjugate_gradient_solver():
    m = build_model(GO2, PhysicsConfig(solver="cg", solver_iterations=12)).mj_model
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG and m.opt.iterations == 12


def test_contact_groups(go2_model):
    # 1 trunk box; undesired: head (cylinder + sphere) and 4 x (hip 1 + thigh 1 + calf 2) geoms = 18,
    # in 13 bodies (head, 4 hips, 4 thighs, 4 calves).
    assert len(go2_model.trunk_geom_ids) == 1
    assert len(go2_model.undesired_geom_ids) == 18 and go2_model.num_undesired_bodies == 13
    assert go2_model.total_mass_kg == pytest.approx(15.206, abs=1e-3)


def test_visuals_are_kept_for_rendering():
    assert build_model(GO2, keep_visuals=True).mj_model.nmesh > 0


def test_missing_menagerie_names_the_variable(monkeypatch, tmp_path):
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(RobotModelError) as err:
        build_model(GO2)
    assert "MENAGERIE_ROOT" in str(err.value) and "\n" not in str(err.value)


def test_anymal_feet_are_named_from_their_bodies():
    robot = build_model(ANYMAL_C)
    m = robot.mj_model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in robot.foot_geom_ids]
    assert names == ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"]
    bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) for g in robot.foot_geom_ids]
    assert bodies == ["LF_SHANK", "RF_SHANK", "LH_SHANK", "RH_SHANK"]
    np.testing.assert_allclose(robot.torque_limit_nm, 80.0)  # the position actuators' forcerange
    assert robot.total_mass_kg == pytest.approx(44.965, abs=1e-3)


def test_passive_joint_terms_default_to_zero_and_can_match_menagerie(go2_model):
    actuated = go2_model.qvel_adr
    assert (go2_model.mj_model.dof_damping[actuated] == 0.0).all()  # the tutorial's actuator has only Kd
    assert (go2_model.mj_model.dof_frictionloss[actuated] == 0.0).all()
    # Menagerie's go2.xml default class: damping="2" frictionloss="0.2".
    physics = PhysicsConfig(joint_damping_nm_s_per_rad=2.0, joint_frictionloss_nm=0.2)
    m = build_model(GO2, physics).mj_model
    np.testing.assert_allclose(m.dof_damping[actuated], 2.0)
    np.testing.assert_allclose(m.dof_frictionloss[actuated], 0.2)
    # Armature: Menagerie's 0.01 kg m^2 unless the physics config replaces it (legged_gym's assets: 0).
    np.testing.assert_array_equal(go2_model.mj_model.dof_armature[actuated], 0.01)
    bare = build_model(GO2, PhysicsConfig(joint_armature_kg_m2=0.0)).mj_model
    np.testing.assert_array_equal(bare.dof_armature[actuated], 0.0)
    assert (bare.dof_armature[:6] == go2_model.mj_model.dof_armature[:6]).all()  # the free joint's


def test_physics_config_replaces_the_pd_gains(go2_model):
    m = build_model(GO2, PhysicsConfig(kp_nm_per_rad=40.0, kd_nm_s_per_rad=1.0)).mj_model
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 40.0)
    np.testing.assert_allclose(m.actuator_biasprm[:, :3], np.tile([0.0, -40.0, -1.0], (12, 1)))
    np.testing.assert_allclose(m.actuator_forcerange, go2_model.mj_model.actuator_forcerange)  # limits kept
    only_kd = build_model(GO2, PhysicsConfig(kd_nm_s_per_rad=0.0)).mj_model
    np.testing.assert_allclose(only_kd.actuator_biasprm[:, :3], np.tile([0.0, -25.0, 0.0], (12, 1)))
    with pytest.raises(ValueError, match="physics.kp_nm_per_rad must be > 0, got 0.0"):
        PhysicsConfig(kp_nm_per_rad=0.0)
    with pytest.raises(ValueError, match="physics.kd_nm_s_per_rad must be >= 0, got -1.0"):
        PhysicsConfig(kd_nm_s_per_rad=-1.0)


def _standing_foot_drift_m(physics) -> tuple[float, float]:
    """(FL foot's sideways drift between 1 and 5 s, its height at 5 s), standing on the PD targets."""
    rm = build_model(GO2, physics)
    m, d = rm.mj_model, mujoco.MjData(rm.mj_model)
    d.qpos[2], d.qpos[3] = 0.33, 1.0
    d.qpos[rm.qpos_adr] = d.ctrl[:] = rm.default_joint_pos_rad
    mujoco.mj_step(m, d, 200)
    y_1s = d.geom_xpos[rm.foot_geom_ids[0], 1]
    mujoco.mj_step(m, d, 800)
    return d.geom_xpos[rm.foot_geom_ids[0], 1] - y_1s, d.geom_xpos[rm.foot_geom_ids[0], 2]


def test_foot_contact_impedance_can_replace_menagerie_soft_feet():
    stiff = PhysicsConfig(foot_solimp=(0.9, 0.95, 0.001), foot_solref=(0.02, 1.0))
    model = build_model(GO2, stiff)
    m, feet = model.mj_model, model.foot_geom_ids
    np.testing.assert_allclose(m.geom_solimp[feet], np.tile([0.9, 0.95, 0.001, 0.5, 2.0], (4, 1)))
    np.testing.assert_allclose(m.geom_solref[feet], np.tile([0.02, 1.0], (4, 1)))
    # Menagerie's feet (solimp 0.015 1 0.022) let a standing Go2's loaded feet sink into the floor (the
    # sphere's radius is 22 mm) and creep outwards; MuJoCo's default impedance holds them.
    soft_drift, soft_z = _standing_foot_drift_m(PhysicsConfig())
    stiff_drift, stiff_z = _standing_foot_drift_m(stiff)
    assert soft_drift > 0.015 and soft_z < 0.018
    assert abs(stiff_drift) < 0.002 and stiff_z > 0.021
    with pytest.raises(ValueError, match=r"physics.foot_solimp must be \(dmin, dmax in \(0, 1\]"):
        PhysicsConfig(foot_solimp=(0.0, 0.95, 0.001))


def test_solver_tolerance_is_the_models_unless_set():
    assert build_model(GO2, PhysicsConfig()).mj_model.opt.tolerance == 1e-8  # MuJoCo's default, kept
    assert build_model(GO2, PhysicsConfig(solver_tolerance=1e-4)).mj_model.opt.tolerance == 1e-4


def test_build_model_without_physics_simulates_with_the_robots_own():
    # Go2: line search 3 (its RobotSpec.physics), ANYmal C: 8 Newton iterations; an explicit config wins.
    assert build_model(GO2).mj_model.opt.ls_iterations == 3
    assert build_model(ANYMAL_C).mj_model.opt.iterations == 8
    assert build_model(GO2, PhysicsConfig()).mj_model.opt.ls_iterations == 6


def test_joint_limits_off_drops_their_solver_rows_and_keeps_the_ranges():
    from mujoco import mjx

    on, off = build_model(GO2), build_model(GO2, PhysicsConfig(joint_limits=False))
    # MJX sizes its constraint rows statically: 4 foot contacts x 4 pyramidal edges (condim 3), plus one
    # range row per limited joint.
    rows = [mjx.make_data(mjx.put_model(r.mj_model))._impl.efc_J.shape[0] for r in (on, off)]
    assert rows == [16 + 12, 16]
    assert on.mj_model.jnt_limited[1:].all() and not off.mj_model.jnt_limited.any()
    np.testing.assert_array_equal(off.joint_range_rad, on.joint_range_rad)
    assert off.joint_range_rad[0].tolist() == [-1.0472, 1.0472]  # Menagerie's Go2 hip range, rad


def test_actuator_lag_filters_each_pd_target():
    from aerloco.deploy.sim2sim import lagged_target

    lagged = build_model(GO2, PhysicsConfig(actuator_lag_s=0.02))
    m = lagged.mj_model
    assert m.na == 12 and (m.actuator_dyntype == mujoco.mjtDyn.mjDYN_FILTEREXACT).all()
    np.testing.assert_allclose(m.actuator_dynprm[:, 0], 0.02)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[lagged.qpos_adr] = lagged.default_joint_pos_rad
    d.act[:] = lagged.default_joint_pos_rad
    d.ctrl[:] = lagged.default_joint_pos_rad + 0.1
    mujoco.mj_step(m, d)
    # The force reads the activation of the step's start: the servo still holds the standing pose (an
    # ideal PD would push kp x 0.1 = 2.5 N m), and the activation closes 1 - exp(-0.005 / 0.02) = 0.22120
    # of the 0.1 rad gap.
    np.testing.assert_allclose(d.actuator_force, 0.0, atol=1e-12)
    np.testing.assert_allclose(d.act - lagged.default_joint_pos_rad, 0.1 * (1 - np.exp(-0.25)), rtol=1e-12)
    # sim2sim's NumPy lag of the target, fed to an ideal servo, walks the same trajectory as the lagged
    # servo does in MuJoCo: the two conventions (what the force reads, when the target moves) agree.
    ideal = build_model(GO2).mj_model
    a, b = mujoco.MjData(m), mujoco.MjData(ideal)
    for d in (a, b):
        d.qpos[:] = m.qpos0
        d.qpos[2] = 0.5
        d.qpos[lagged.qpos_adr] = lagged.default_joint_pos_rad
    a.act[:] = servo = lagged.default_joint_pos_rad
    target = lagged.default_joint_pos_rad + 0.3 * np.sin(np.arange(12))
    a.ctrl[:] = target
    for _ in range(40):
        b.ctrl[:] = servo
        mujoco.mj_step(m, a)
        mujoco.mj_step(ideal, b)
        servo = lagged_target(servo, target, m.opt.timestep, 0.02)
    np.testing.assert_allclose(a.qpos, b.qpos, atol=1e-12)
    np.testing.assert_allclose(a.actuator_force, b.actuator_force, atol=1e-9)
    assert np.abs(a.actuator_force).max() > 1.0  # the servos did move the legs
    np.testing.assert_array_equal(lagged_target(servo, target, 0.005, 0.0), target)


def test_each_joint_knows_the_foot_it_moves(go2_model):
    np.testing.assert_array_equal(go2_model.joint_leg, np.repeat([0, 1, 2, 3], 3))
    # Menagerie's Go1 lists its FR joints first; its feet keep the FL, FR, RL, RR order of every spec.
    go1 = build_model(ROBOTS["go1"])
    assert go1.joint_names[0] == "FR_hip_joint" and go1.spec.foot_geoms[:2] == ("FL", "FR")
    np.testing.assert_array_equal(go1.joint_leg, np.repeat([1, 0, 3, 2], 3))


def test_hip_joints_and_their_action_scale(go2_model):
    hips = [n for n, h in zip(go2_model.joint_names, go2_model.hip_joint_mask, strict=True) if h]
    assert hips == ["FL_hip_joint", "FR_hip_joint", "RL_hip_joint", "RR_hip_joint"]
    np.testing.assert_array_equal(go2_model.action_scale_rad(1.0), 0.25)
    # Walk-these-ways' Go1: 0.25 rad per unit action, halved at the hips.
    go1 = build_model(GO1)
    assert GO1.hip_action_scale_factor == 0.5
    np.testing.assert_array_equal(go1.action_scale_rad(0.5), [0.125, 0.25, 0.25] * 4)
    anymal = build_model(ANYMAL_C)  # abduction joints are named HAA
    assert [anymal.joint_names[i] for i in np.flatnonzero(anymal.hip_joint_mask)] == [
        "LF_HAA", "RF_HAA", "LH_HAA", "RH_HAA",
    ]  # fmt: skip
    with pytest.raises(RobotModelError, match=r"hip pattern '\.\*_abad' matches no joint"):
        build_model(dataclasses.replace(GO2, hip_joints=r".*_abad"))


def test_a_robot_folder_without_image_or_mesh_files_builds(tmp_path, monkeypatch):
    """ANYmal C's materials name PNG textures; the training model drops them, so XML files suffice."""
    import os
    import shutil

    src = os.path.join(os.environ["MENAGERIE_ROOT"], "anybotics_anymal_c")
    dst = tmp_path / "anybotics_anymal_c"
    dst.mkdir()
    for name in os.listdir(src):
        if name.endswith(".xml") or name == "LICENSE":
            shutil.copy(os.path.join(src, name), dst)
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    model = build_model(ANYMAL_C)
    assert model.mj_model.nmesh == 0
    assert model.total_mass_kg == pytest.approx(44.97, abs=0.01)  # Menagerie's anymal_c.xml body masses
