"""ONNX export: onnxruntime reproduces the JAX policy; policy.json describes the trained robot."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest

from aerloco.config import ConfigError
from test_deploy_common import make_policy


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from aerloco.deploy.onnx_export import export_onnx

    folder = tmp_path_factory.mktemp("policy")
    policy = make_policy(folder)
    onnx_path, json_path = export_onnx(policy, folder / "export")
    return policy, onnx_path, json_path


def _run_onnx(onnx_path, obs: np.ndarray) -> np.ndarray:
    from aerloco.deploy.onnx_export import onnx_session

    return onnx_session(onnx_path).run(["actions"], {"obs": obs})[0]


def _random_obs(policy, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mean, std = np.asarray(policy.obs_norm.mean), np.sqrt(np.asarray(policy.obs_norm.var))
    # Around the normaliser's statistics, plus far-out samples that drive the ELUs into both regimes.
    return (mean + (std + 0.1) * rng.standard_normal((n, 48)) * rng.choice([1.0, 5.0], (n, 1))).astype(
        np.float32
    )


def _manifest_with_env(policy, robot, **env_fields):
    """The manifest of `policy` had it trained with these EnvConfig fields replaced."""
    from aerloco.deploy.manifest import manifest_from_training

    cfg = dataclasses.replace(policy.cfg, env=dataclasses.replace(policy.cfg.env, **env_fields))
    return manifest_from_training(dataclasses.replace(policy, cfg=cfg), robot, "x", 17)


def test_onnx_matches_jax_policy(exported):
    policy, onnx_path, _ = exported
    for batch, seed in ((1, 0), (7, 1), (256, 2)):  # the batch axis is dynamic
        obs = _random_obs(policy, batch, seed)
        ours = _run_onnx(onnx_path, obs)
        assert ours.shape == (batch, 12) and ours.dtype == np.float32
        np.testing.assert_allclose(ours, np.asarray(policy.act(obs)), rtol=0, atol=1e-5)


def test_onnx_graph_structure(exported):
    import onnx

    _, onnx_path, _ = exported
    model = onnx.load(onnx_path)
    ops = [n.op_type for n in model.graph.node]
    # Normalisation as explicit Sub/Div, then Gemm+Elu per hidden layer and a linear Gemm last.
    assert ops == ["Sub", "Div", "Gemm", "Elu", "Gemm", "Elu", "Gemm"]
    assert model.opset_import[0].version == 17
    (inp,), (out,) = model.graph.input, model.graph.output
    assert inp.name == "obs" and out.name == "actions"
    dims = [(d.dim_param, d.dim_value) for d in inp.type.tensor_type.shape.dim]
    assert dims == [("batch", 0), ("", 48)]
    assert [d.dim_value for d in out.type.tensor_type.shape.dim][1] == 12


def test_manifest_fields(exported, go2_model):
    from aerloco.deploy.manifest import load_manifest

    policy, _, json_path = exported
    doc = json.loads(json_path.read_text())
    assert doc["robot"] == "go2" and doc["task"] == "go2-aer" and doc["preset"] == "seed"
    assert doc["iteration"] == 7
    assert doc["joint_names"] == list(go2_model.joint_names)  # the model's actuator order
    np.testing.assert_allclose(doc["default_joint_pos_rad"], go2_model.default_joint_pos_rad)
    np.testing.assert_allclose(doc["torque_limit_nm"], go2_model.torque_limit_nm)
    assert doc["kp_nm_per_rad"] == [25.0] * 12 and doc["kd_nm_s_per_rad"] == [0.5] * 12
    assert doc["format_version"] == 2 and doc["action_scale_rad"] == [0.25] * 12
    assert doc["action_formula"] == "q_target = default + action_scale * action"
    assert doc["physics_dt_s"] == 0.005 and doc["decimation"] == 4
    assert doc["control_dt_s"] == pytest.approx(0.02)
    names = [t["name"] for t in doc["observation"]]
    assert names == [
        "base_lin_vel",
        "base_ang_vel",
        "projected_gravity",
        "velocity_command",
        "joint_pos_rel",
        "joint_vel_rel",
        "last_action",
    ]
    assert [t["size"] for t in doc["observation"]] == [3, 3, 3, 3, 12, 12, 12]
    assert sum(t["size"] for t in doc["observation"]) == doc["observation_size"] == 48
    assert all(t["scale"] == 1.0 for t in doc["observation"])
    assert doc["action_size"] == 12 and doc["foot_names"] == ["FL", "FR", "RL", "RR"]
    assert doc["onnx"]["input"] == "obs" and doc["onnx"]["output"] == "actions"
    assert "Sub/Div" in doc["onnx"]["normalization"]
    manifest = load_manifest(json_path)
    assert manifest.observation_size == 48 and manifest.joint_names == go2_model.joint_names
    assert "joint_damping_range_nm_s_per_rad" not in doc["training_physics"]  # not randomised
    assert "actuator_lag_s" not in doc["training_physics"]  # ideal servos: shipped policy.json unchanged


def test_manifest_names_randomised_joint_ranges(exported, go2_model):
    from aerloco.envs.config import RandomizationConfig

    rand = RandomizationConfig(joint_damping_nm_s_per_rad=(0, 2), joint_frictionloss_nm=(0, 0.2))
    physics = _manifest_with_env(exported[0], go2_model, randomization=rand).training_physics
    assert physics["joint_damping_range_nm_s_per_rad"] == [0.0, 2.0]
    assert physics["joint_frictionloss_range_nm"] == [0.0, 0.2]
    assert physics["joint_damping_nm_s_per_rad"] == 0.0  # the constant --training-joints applies


def test_manifest_names_a_servo_lag_for_sim2sim(exported, go2_model):
    from aerloco.robots.spec import PhysicsConfig

    lagged = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(actuator_lag_s=0.02))
    assert lagged.training_physics["actuator_lag_s"] == 0.02
    assert "joint_armature_kg_m2" not in lagged.training_physics  # the model's, not replaced
    bare = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(joint_armature_kg_m2=0.0))
    assert bare.training_physics["joint_armature_kg_m2"] == 0.0
    assert "foot_solimp" not in bare.training_physics and "foot_solref" not in bare.training_physics
    assert "solver_tolerance" not in bare.training_physics and "joint_limits" not in bare.training_physics
    assert "solver" not in bare.training_physics  # Newton: shipped policy.json unchanged
    cg = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(solver="cg"))
    assert cg.training_physics["solver"] == "cg"
    free = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(joint_limits=False))
    assert free.training_physics["joint_limits"] is False
    loose = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(solver_tolerance=1e-4))
    assert loose.training_physics["solver_tolerance"] == 1e-4
    hard = PhysicsConfig(foot_solimp=(0.9, 0.95, 0.001), foot_solref=(0.02, 1.0))
    hard_physics = _manifest_with_env(exported[0], go2_model, physics=hard).training_physics
    assert hard_physics["foot_solimp"] == [0.9, 0.95, 0.001] and hard_physics["foot_solref"] == [0.02, 1.0]
    # Gains the physics config replaced are the ones sim2sim and a deployment must apply.
    stiff = _manifest_with_env(exported[0], go2_model, physics=PhysicsConfig(kp_nm_per_rad=40.0))
    assert stiff.kp_nm_per_rad == (40.0,) * 12 and stiff.kd_nm_s_per_rad == (0.5,) * 12


def test_manifest_gives_the_hip_scale_per_joint_and_reads_format_1(exported, go2_model, tmp_path):
    from aerloco.deploy.manifest import load_manifest, manifest_to_dict

    manifest = _manifest_with_env(exported[0], go2_model, hip_action_scale_factor=0.5)
    assert manifest.action_scale_rad == (0.125, 0.25, 0.25) * 4  # FL hip, thigh, calf, FR hip, ...
    # A format 1 file (the shipped policies') gives one number for every joint.
    doc = manifest_to_dict(manifest) | {"format_version": 1, "action_scale_rad": 0.25}
    old = tmp_path / "policy.json"
    old.write_text(json.dumps(doc))
    assert load_manifest(old).action_scale_rad == (0.25,) * 12


def test_manifest_rejects_inconsistent_fields(exported, tmp_path):
    from aerloco.deploy.manifest import ManifestError, load_manifest

    doc = json.loads(exported[2].read_text())
    doc["observation"][0]["size"] = 4
    bad = tmp_path / "policy.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ManifestError, match="observation_history_steps give 49"):
        load_manifest(bad)
    doc["observation"][0]["size"] = 3
    doc["observation_history_steps"] = 2  # 2 x 48 frames are not the 48 entries observation_size says
    bad.write_text(json.dumps(doc))
    with pytest.raises(ManifestError, match="give 96, observation_size says 48"):
        load_manifest(bad)
    doc["observation_history_steps"] = 1
    doc["action_scale_rad"] = [0.25] * 11
    bad.write_text(json.dumps(doc))
    with pytest.raises(ManifestError, match="action_scale_rad has 11 entries, joint_names has 12"):
        load_manifest(bad)
    del doc["joint_names"]
    bad.write_text(json.dumps(doc))
    with pytest.raises(ManifestError, match="joint_names"):
        load_manifest(bad)


def test_export_without_normalizer(tmp_path):
    import onnx

    from aerloco.deploy.onnx_export import export_onnx

    policy = make_policy(tmp_path / "p", normalizer=False)
    onnx_path, _ = export_onnx(policy, tmp_path / "out")
    assert [n.op_type for n in onnx.load(onnx_path).graph.node][:2] == ["Gemm", "Elu"]
    obs = np.random.default_rng(0).standard_normal((16, 48)).astype(np.float32)
    np.testing.assert_allclose(_run_onnx(onnx_path, obs), np.asarray(policy.act(obs)), rtol=0, atol=1e-5)


def _parse(argv: list[str]) -> argparse.Namespace:
    from aerloco.deploy.cli import add_commands

    parser = argparse.ArgumentParser(prog="aerloco")
    add_commands(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_export(exported, tmp_path, capsys):
    policy, _, _ = exported
    args = _parse(["export", str(policy.source.parent), "--out", str(tmp_path / "cli")])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert (
        str(tmp_path / "cli" / "policy.onnx") in printed and str(tmp_path / "cli" / "policy.json") in printed
    )
    with pytest.raises(ConfigError, match="no config.yaml"):
        bad = _parse(["export", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")])
        bad.func(bad)


def test_cli_export_writes_a_policy_folder_with_the_training_record(exported, tmp_path):
    import shutil

    from aerloco.policy import load_policy

    policy, _, _ = exported
    source = tmp_path / "run"
    shutil.copytree(policy.source.parent, source)
    rows = [{"iteration": i, "env_steps": 96 * i, "mean_reward": 0.01 * i} for i in (1, 2)]
    (source / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    # A resumed run's record: every command line in it loses its machine's paths on the way out.
    resume = {"from_iteration": 1, "argv": ["/x/bin/aerloco", "train", "--resume", "/x/runs/r"]}
    info = {"argv": ["/x/bin/aerloco", "train", "--logdir", "/x/runs"], "commit": "abc1234"}
    info["resumes"] = [resume]
    (source / "run.json").write_text(json.dumps(info))
    args = _parse(["export", str(source), "--out", str(tmp_path / "pub")])
    assert args.func(args) == 0
    pub = tmp_path / "pub"
    record = json.loads((pub / "run.json").read_text())
    assert record["argv"] == ["aerloco", "train", "--logdir", "runs"] and record["commit"] == "abc1234"
    assert record["resumes"] == [resume | {"argv": ["aerloco", "train", "--resume", "r"]}]
    assert (pub / "training_curves.png").stat().st_size > 0
    assert (pub / "metrics.jsonl").read_text() == (source / "metrics.jsonl").read_text()
    assert json.loads((pub / "policy.json").read_text())["source"] == "run/policy.npz"
    obs = _random_obs(policy, 4, seed=3)
    np.testing.assert_array_equal(np.asarray(load_policy(pub).act(obs)), np.asarray(policy.act(obs)))


def test_records_name_no_machine_paths():
    from pathlib import Path

    from aerloco.deploy.manifest import source_label
    from aerloco.runner import portable_argv

    assert source_label(Path("/x/y/run7/checkpoints/ckpt_000786.npz")) == "run7/checkpoints/ckpt_000786.npz"
    assert source_label(Path("/x/policies/go2-aer-seed/policy.npz")) == "go2-aer-seed/policy.npz"
    from aerloco.cli_eval import _portable_path

    assert _portable_path(Path("/x/y/go2-77m/policy.npz")) == "go2-77m/policy.npz"
    assert _portable_path(Path.cwd() / "policies" / "p" / "policy.npz") == "policies/p/policy.npz"
    argv = ["/x/y/cli.py", "train", "--logdir", "/x/runs", "--set", "run.seed=1"]
    assert portable_argv(argv) == ["cli.py", "train", "--logdir", "runs", "--set", "run.seed=1"]


def test_a_long_training_record_is_thinned_to_every_kth_row_and_the_last():
    from aerloco.record import thin_rows

    rows = [{"iteration": i} for i in range(1, 1770)]  # 1769 rows, as a 1769-iteration run logs
    kept = thin_rows(rows, 250)
    # k = ceil(1769 / 250) = 8: iterations 1, 9, ..., 1761 (221 rows), then the last, 1769.
    assert [r["iteration"] for r in kept[:3]] == [1, 9, 17]
    assert len(kept) == 222 and kept[-1]["iteration"] == 1769
    assert thin_rows(rows[:2], 250) == rows[:2]
    exact = [{"iteration": i} for i in range(1, 501)]  # k = 2: 1, 3, ..., 499 (250 rows) + 500 -> 250
    assert len(thin_rows(exact, 250)) == 250 and thin_rows(exact, 250)[-1]["iteration"] == 500
