"""Sim2sim: PD law, observations identical to the env's, the full Menagerie model, results.json."""

from __future__ import annotations

import argparse
import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from aerloco.config import ConfigError
from test_deploy_common import make_policy


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory):
    from aerloco.deploy.onnx_export import export_onnx

    folder = tmp_path_factory.mktemp("policy")
    export_onnx(make_policy(folder), folder / "export")
    return folder / "export"


@pytest.fixture(scope="module")
def manifest(export_dir):
    from aerloco.deploy.manifest import load_manifest

    return load_manifest(export_dir / "policy.json")


def test_pd_torque_by_hand():
    from aerloco.deploy.sim2sim import pd_torque_nm

    kp, kd = np.array([25.0, 25.0, 25.0, 25.0]), np.array([0.5, 0.5, 0.5, 0.5])
    limit = np.array([23.7, 23.7, 45.43, 45.43])
    q_target = np.array([0.1, 1.0, -1.5, 0.0])
    q = np.array([0.0, 0.0, -0.5, 0.0])
    qdot = np.array([2.0, 1.0, 10.0, -3.0])
    # 25*0.1 - 0.5*2 = 1.5; 25*1 - 0.5 = 24.5 -> 23.7; 25*(-1) - 5 = -30 (inside 45.43); 0 + 1.5 = 1.5
    np.testing.assert_allclose(pd_torque_nm(q_target, q, qdot, kp, kd, limit), [1.5, 23.7, -30.0, 1.5])
    # 25*(-2) - 0.5*3 = -51.5 -> clipped at -45.43
    assert pd_torque_nm(np.array([-2.5]), np.array([-0.5]), np.array([3.0]), 25.0, 0.5, 45.43)[0] == -45.43


def test_observation_matches_env(go2_model, manifest):
    """Our NumPy observation equals `aerloco.envs.observations.observe` on a random tilted, moving state."""
    import jax
    import jax.numpy as jnp

    from aerloco.deploy.sim2sim import observation_terms, policy_observation
    from aerloco.envs.config import NoiseConfig, ObservationConfig
    from aerloco.envs.observations import observe

    rng = np.random.default_rng(1)
    m = go2_model.mj_model
    qpos = m.qpos0.copy()
    quat = rng.standard_normal(4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[go2_model.qpos_adr] += rng.uniform(-0.3, 0.3, 12)
    qvel = rng.standard_normal(m.nv)
    command, last_action = np.array([0.7, 0.0, 0.0]), rng.standard_normal(12)
    env = SimpleNamespace(
        robot=go2_model,
        cfg=SimpleNamespace(noise=NoiseConfig(enabled=False), observations=ObservationConfig()),
        _qpos_adr=jnp.asarray(go2_model.qpos_adr),
        _qvel_adr=jnp.asarray(go2_model.qvel_adr),
        _default_q=jnp.asarray(go2_model.default_joint_pos_rad, jnp.float32),
    )
    memory = SimpleNamespace(
        key=jax.random.PRNGKey(0),
        command=jnp.asarray(command),
        last_action=jnp.asarray(last_action),
        foot_contact=jnp.ones(4),
        friction=jnp.asarray(0.8),
        added_mass_kg=jnp.asarray(0.0),
        motor_strength=jnp.asarray(1.0),
    )
    data = SimpleNamespace(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32))
    expected, _ = observe(env, data, memory)
    terms = observation_terms(
        qpos,
        qvel,
        go2_model.qpos_adr,
        go2_model.qvel_adr,
        go2_model.default_joint_pos_rad,
        command,
        last_action,
    )
    ours = policy_observation(manifest, terms)
    assert ours.shape == (48,) and ours.dtype == np.float32
    np.testing.assert_allclose(ours, np.asarray(expected), atol=2e-6)


def test_full_model_and_timing(manifest, go2_model):
    import mujoco

    from aerloco.deploy.sim2sim import build_sim_model, standing_data

    sim = build_sim_model(manifest)
    m = sim.mj_model
    assert m.opt.timestep == 0.005 and sim.decimation == 4
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 100.0  # Menagerie's own
    np.testing.assert_array_equal(sim.qpos_adr, go2_model.qpos_adr)
    np.testing.assert_array_equal(sim.qvel_adr, go2_model.qvel_adr)
    assert (m.dof_damping[sim.qvel_adr] == 2.0).all()  # Menagerie's joint damping kept
    assert len(sim.foot_geom_ids) == 4 and len(sim.base_geom_ids) == 3 and len(sim.leg_geom_ids) == 16
    d = standing_data(sim, np.asarray(manifest.default_joint_pos_rad))
    bottom = d.geom_xpos[sim.foot_geom_ids, 2] - m.geom_size[sim.foot_geom_ids, 0]
    assert bottom.min() == pytest.approx(0.005, abs=1e-9)
    fine = build_sim_model(manifest, physics_dt_s=0.002)
    assert fine.mj_model.opt.timestep == 0.002 and fine.decimation == 10
    with pytest.raises(ValueError, match="must divide"):
        build_sim_model(manifest, physics_dt_s=0.003)
    trained = build_sim_model(manifest, training_joints=True).mj_model
    assert (trained.dof_damping[sim.qvel_adr] == 0.0).all() and (
        trained.dof_frictionloss[sim.qvel_adr] == 0.0
    ).all()
    assert (trained.dof_armature == m.dof_armature).all()  # training kept the model's armature
    physics = dict(manifest.training_physics) | {"joint_armature_kg_m2": 0.0}
    zero = build_sim_model(dataclasses.replace(manifest, training_physics=physics), training_joints=True)
    assert (zero.mj_model.dof_armature[sim.qvel_adr] == 0.0).all()
    assert (m.dof_armature[sim.qvel_adr] == 0.01).all()  # Menagerie's go2.xml default class
    assert zero.mj_model.jnt_limited[m.dof_jntid[sim.qvel_adr]].all()  # training's ranges held
    physics = dict(manifest.training_physics) | {"joint_limits": False}
    free = build_sim_model(dataclasses.replace(manifest, training_physics=physics), training_joints=True)
    assert not free.mj_model.jnt_limited[m.dof_jntid[sim.qvel_adr]].any()
    from aerloco.analysis.rollout import joint_stops_rad

    ids = m.dof_jntid[sim.qvel_adr]  # the stops sim2sim reads from the model it runs: none to be on
    assert joint_stops_rad(free.mj_model, ids) is None
    assert joint_stops_rad(zero.mj_model, ids).shape == (12, 2)
    assert m.jnt_limited[m.dof_jntid[sim.qvel_adr]].all()  # Menagerie's ranges unless asked


def test_run_sim2sim_writes_results(export_dir, tmp_path):
    from aerloco.deploy.sim2sim import run_sim2sim

    result = run_sim2sim(export_dir, [0.5], duration_s=2.0, warmup_s=0.5, out_dir=tmp_path)
    (rollout,) = result.rollouts
    assert rollout.contacts.shape == (1, 100, 4) and rollout.base_vx.shape == (1, 100)
    assert rollout.mech_power_w.shape == (1, 100) and rollout.fell.shape == (1,)
    assert np.isfinite(rollout.mech_power_w).all() and (rollout.mech_power_w >= 0).all()
    doc = json.loads((tmp_path / "results.json").read_text())
    assert result.results_path == tmp_path / "results.json"
    assert set(doc) == {"policy", "meta", "speeds"} and doc["policy"] == "export"
    (speed,) = doc["speeds"]
    assert set(speed) == {
        "command_vx",
        "measured_vx",
        "tracking_error",
        "survival",
        "mean_power_w",
        "cot",
        "energy_reward_mean",
        "reward_per_s",
        "reward_terms_per_s",
        "joint_speed_p99_radps",
        "joint_torque_p99_nm",
        "torque_sq_sum_nm2",
        "swing_power_share",
        "joint_stop_fraction",
        "gait",
    }
    assert rollout.joint_vel.shape == rollout.joint_torque.shape == (1, 100, 12)
    # The applied torque is the PD command clipped to the limit, so its percentile cannot pass it.
    limit = np.array(doc["meta"]["joint_torque_limit_nm"])
    assert (
        len(speed["joint_speed_p99_radps"]) == 12 and (np.array(speed["joint_torque_p99_nm"]) <= limit).all()
    )
    stops = speed["joint_stop_fraction"]  # the full model keeps its joint ranges
    assert len(stops) == 12 and all(0.0 <= f <= 1.0 for f in stops)
    assert speed["energy_reward_mean"] is None and speed["reward_per_s"] is None  # not recorded here
    assert speed["reward_terms_per_s"] == {}
    assert speed["command_vx"] == 0.5 and speed["survival"] in (0.0, 1.0)
    meta = doc["meta"]
    assert meta["simulator"] == "mujoco-c"
    assert meta["solver"]["cone"] == "mjCONE_ELLIPTIC" and meta["solver"]["timestep_s"] == 0.005
    assert meta["task"] == "go2-aer" and meta["duration_s"] == 2.0 and meta["warmup_s"] == 0.5
    (trace,) = meta["per_speed"]
    assert (trace["fall_time_s"] is None) == (speed["survival"] == 1.0)


def test_stack_history_fills_then_shifts_on_numpy_arrays():
    from aerloco.envs.observations import stack_history

    first = stack_history(np.zeros(6), np.array([1.0, 2.0]), True)
    assert isinstance(first, np.ndarray)
    np.testing.assert_array_equal(first, [1, 2, 1, 2, 1, 2])
    np.testing.assert_array_equal(stack_history(first, np.array([3.0, 4.0]), False), [1, 2, 1, 2, 3, 4])


def test_sim2sim_runs_a_proprioceptive_history_policy(tmp_path):
    from aerloco.deploy.manifest import load_manifest
    from aerloco.deploy.onnx_export import export_onnx
    from aerloco.deploy.sim2sim import run_sim2sim
    from aerloco.envs.config import ObservationConfig

    obs_cfg = ObservationConfig(base_lin_vel=False, history_steps=2)
    export_onnx(make_policy(tmp_path / "run", observations=obs_cfg), tmp_path / "export")
    manifest = load_manifest(tmp_path / "export" / "policy.json")
    assert manifest.observation[0].name == "base_ang_vel" and manifest.frame_size == 45
    assert manifest.history_steps == 2 and manifest.observation_size == 90
    doc = json.loads((tmp_path / "export" / "policy.json").read_text())
    assert doc["observation_history_steps"] == 2 and doc["observation_size"] == 90
    result = run_sim2sim(tmp_path / "export", [0.5], duration_s=0.2, warmup_s=0.0, out_dir=None)
    assert result.rollouts[0].base_vx.shape == (1, 10)  # the 90-entry ONNX input was fed every step


def _parse(argv: list[str]) -> argparse.Namespace:
    from aerloco.deploy.cli import add_commands

    parser = argparse.ArgumentParser(prog="aerloco")
    add_commands(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_sim2sim(export_dir, tmp_path, capsys):
    args = _parse(
        [
            "sim2sim",
            str(export_dir),
            "--speeds",
            "0.3",
            "--duration",
            "0.5",
            "--warmup",
            "0.1",
            "--out",
            str(tmp_path / "s2s"),
        ]
    )
    assert args.func(args) == 0
    assert f"results: {tmp_path / 's2s' / 'results.json'}" in capsys.readouterr().out
    for argv, message in (
        (["sim2sim", str(tmp_path), "--speeds", "0.5"], "lacks policy.onnx and policy.json"),
        (["sim2sim", str(export_dir), "--speeds", "fast"], "--speeds 'fast'"),
        (
            ["sim2sim", str(export_dir), "--duration", "1", "--warmup", "2"],
            "--warmup 2.0 must be shorter than --duration 1.0",
        ),
        # The same window check as eval's, in its words (cli_eval.check_rollout_window).
        (["sim2sim", str(export_dir), "--duration", "nan"], "--duration must be > 0 and finite, got nan"),
        (["sim2sim", str(export_dir), "--warmup", "inf"], "--warmup must be >= 0 s and finite, got inf"),
        (
            ["sim2sim", str(export_dir), "--physics-dt", "0.003", "--duration", "0.1", "--warmup", "0"],
            "--physics-dt",
        ),
    ):
        bad = _parse(argv)
        with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
            bad.func(bad)


def test_zero_action_stands(export_dir, manifest):
    """Holding the standing pose through our PD law keeps the full model up on four feet."""
    from aerloco.deploy.sim2sim import build_sim_model, rollout_speed

    rollout, trace = rollout_speed(
        build_sim_model(manifest), manifest, lambda obs: np.zeros(12), 0.0, steps=50
    )
    assert trace.fall_reason is None and not rollout.fell[0]
    assert rollout.contacts[0, 5:].all()  # after the 5 mm drop
    assert np.abs(rollout.base_vx[0, 5:]).max() < 0.1 and rollout.mech_power_w[0, 25:].max() < 5.0


def test_fall_rule():
    from aerloco.deploy.sim2sim import FallRule, fall_reason

    up, rule = np.array([0.0, 0.0, -1.0]), FallRule()
    qpos = np.array([0.0, 0.0, 0.3])
    assert fall_reason(qpos, up, False, True, rule) is None  # legs on the floor: not a fall by default
    assert fall_reason(qpos, up, False, True, FallRule(leg_floor_contact=True)) == "leg_contact"
    assert fall_reason(np.array([0.0, 0.0, 0.1]), up, False, False, rule) == "base_height"
    assert fall_reason(qpos, np.array([0.0, 0.3, 0.2]), False, False, rule) == "upside_down"
    assert fall_reason(qpos, up, True, False, rule) == "base_contact"
