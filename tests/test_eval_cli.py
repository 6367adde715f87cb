"""`aerloco demo` / `eval` / `play` on a small untrained policy: every output file is written."""

import json
from types import SimpleNamespace

import imageio.v2 as imageio
import numpy as np
import pytest

from aerloco.cli import main
from aerloco.rewards.presets import aer_paper, aer_seed
from test_deploy_common import make_policy


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("policy")
    make_policy(folder)
    return folder


@pytest.fixture(scope="module")
def go2_visual():
    from aerloco.robots import GO2, build_model

    return build_model(GO2, keep_visuals=True)


def test_demo_writes_report_results_plots_and_video(policy_dir, tmp_path):
    out = tmp_path / "demo"
    # Small fast frames: software rendering with shadows, reflections and multisampling costs ~0.75 s a
    # frame on 2 cores at any size, 0.11 s without them.
    argv = [
        "demo",
        "--policy",
        str(policy_dir),
        "--speeds",
        "0.5,1.0",
        "--num-envs",
        "2",
        "--video-size",
        "160x96",
        "--video-quality",
        "fast",
    ]
    assert main([*argv, "--duration", "1.5", "--warmup", "0.5", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "results.json", "cot_vs_speed.png", "gait_map.png", "demo.mp4"} <= names
    assert {"gait_diagram_0.5.png", "gait_diagram_1.png"} <= names
    results = json.loads((out / "results.json").read_text())
    assert [s["command_vx"] for s in results["speeds"]] == [0.5, 1.0]
    assert results["meta"]["envs_per_speed"] == 2 and results["meta"]["mass_kg"] == pytest.approx(
        15.206, abs=1e-3
    )
    # 2 speeds x 1.5 s at 25 frames per second (every second control step)
    video = imageio.get_reader(out / "demo.mp4")
    assert video.count_frames() == 2 * 38 and video.get_data(0).shape == (96, 160, 3)
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3


def short_eval(policy_dir) -> list[str]:
    """`aerloco eval` of 2 envs x 1.5 s at each of 0.5 and 1 m/s, without --out: the demo test's
    rollout, so that all of these share its compiled program."""
    return [
        "eval",
        str(policy_dir),
        "--speeds",
        "0.5,1.0",
        "--num-envs",
        "2",
        "--duration",
        "1.5",
        "--warmup",
        "0.5",
    ]


def test_eval_tracking_check_fails_for_an_untrained_policy(policy_dir, tmp_path, capsys):
    argv = short_eval(policy_dir)
    assert main([*argv, "--out", str(tmp_path / "e"), "--check-tracking", "0.15", "--no-progress"]) == 1
    assert "evaluating" not in capsys.readouterr().err  # the bar's label; the table still prints


def test_eval_in_other_physics_records_the_change(policy_dir, tmp_path):
    out = tmp_path / "e"
    argv = short_eval(policy_dir)
    # 5: neither the Go2's 3 nor MuJoCo's 6, so only an applied override can give it.
    changes = ["env.physics.line_search_iterations=5", "env.physics.joint_limits=false"]
    assert main([*argv, "--out", str(out), "--set", changes[0], "--set", changes[1]]) == 0
    doc = json.loads((out / "results.json").read_text())
    meta = doc["meta"]
    assert meta["overrides"] == changes
    assert doc["speeds"][0]["joint_stop_fraction"] == []  # no ranges, no stops to be on
    assert meta["physics"]["line_search_iterations"] == 5 and meta["physics"]["solver_iterations"] == 4
    assert meta["physics"]["kp_nm_per_rad"] is None  # the robot's gains, not replaced
    assert meta["reward_of"] == "go2-aer:seed"  # the test policy's own task
    bad = tmp_path / "bad"
    assert main([*argv, "--out", str(bad), "--set", "env.physics.iterations=3"]) == 2  # unknown key
    assert not bad.exists()


def test_eval_scores_with_another_tasks_reward(policy_dir, tmp_path):
    argv = short_eval(policy_dir)
    assert main([*argv, "--out", str(tmp_path / "own")]) == 0
    # Another task's reward and two overrides of it in one run: each scoring reward is a new program.
    changes = ["reward.weights.energy_adaptive=0.5", "reward.energy_sigma_lin=150"]
    argv_other = [*argv, "--reward-of", "go2-aer:paper", "--out", str(tmp_path / "paper")]
    assert main([*argv_other, "--set", changes[0], "--set", changes[1]]) == 0
    own, paper = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("own", "paper"))
    stops = own["speeds"][0]["joint_stop_fraction"]
    assert len(stops) == 12 and all(0.0 <= f <= 1.0 for f in stops)
    assert paper["meta"]["reward_of"] == "go2-aer:paper" and paper["meta"]["overrides"] == changes
    # Same actions and physics, other reward: the gait statistics agree, the reward does not.
    assert own["speeds"][0]["mean_power_w"] == paper["speeds"][0]["mean_power_w"]
    assert own["speeds"][0]["reward_per_s"] != paper["speeds"][0]["reward_per_s"]
    # R_en is reported with the scoring reward's scales: 150 W per m/s instead of the seed's 1000 gives
    # a smaller R_en for the same power.
    assert paper["speeds"][0]["energy_reward_mean"] < own["speeds"][0]["energy_reward_mean"]
    # Each scoring reward reports the terms it weighs, and its energy term is its weight times R_en:
    # close, not equal, as the reward sees the step's last substep and R_en_mean its mean power.
    for doc, preset in ((own, aer_seed()), (paper, aer_paper())):
        terms = doc["speeds"][0]["reward_terms_per_s"]
        assert set(terms) == {n for n, w in preset.weights.items() if w}
    weight_en = {"own": aer_seed().weights["energy_adaptive"], "paper": 0.5}  # the override above
    for name, doc in (("own", own), ("paper", paper)):
        speed = doc["speeds"][0]
        assert speed["reward_terms_per_s"]["energy_adaptive"] == pytest.approx(
            weight_en[name] * speed["energy_reward_mean"], rel=1e-2
        )
    assert main([*argv, "--out", str(tmp_path / "x"), "--reward-of", "go1-aer"]) == 2  # another robot
    assert not (tmp_path / "x").exists()


def test_eval_with_record_publishes_each_runs_training_record_and_no_weights(policy_dir, tmp_path):
    import shutil

    run = tmp_path / "run7"  # a run folder: config.yaml and checkpoints/, no policy.npz
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(policy_dir / "config.yaml", run / "config.yaml")
    shutil.copy(policy_dir / "policy.npz", run / "checkpoints" / "ckpt_000007.npz")
    rows = [{"iteration": i, "env_steps": 96 * i, "mean_reward": 0.01 * i} for i in range(1, 601)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    info = {"argv": ["/x/bin/aerloco", "train", "--logdir", "/x/runs"], "commit": "abc1234"}
    info["resumes"] = [{"from_iteration": 300, "argv": ["/x/bin/aerloco", "train", "--resume", "/x/r"]}]
    (run / "run.json").write_text(json.dumps(info))
    out = tmp_path / "pub"
    argv = [*short_eval(run), "--compare", str(policy_dir), "--out", str(out), "--with-record"]
    assert main(argv) == 0
    pub = out / "run7"
    record = json.loads((pub / "run.json").read_text())
    assert record["argv"] == ["aerloco", "train", "--logdir", "runs"] and record["commit"] == "abc1234"
    assert record["resumes"][0]["argv"] == ["aerloco", "train", "--resume", "r"]
    # 600 rows thinned to at most 250: k = ceil(600 / 250) = 3, rows 1, 4, ..., 598 (200 rows), then 600.
    kept = [json.loads(line)["iteration"] for line in (pub / "metrics.jsonl").read_text().splitlines()]
    assert kept[:3] == [1, 4, 7] and len(kept) == 201 and kept[-1] == 600
    assert (pub / "config.yaml").read_text() == (run / "config.yaml").read_text()
    assert (pub / "training_curves.png").stat().st_size > 0
    assert not list(pub.glob("*.npz")) and (pub / "results.json").is_file()
    # A policy folder is already a published record: it gets its results only.
    assert {p.suffix for p in (out / policy_dir.name).iterdir()} == {".json", ".png"}
    assert not (out / policy_dir.name / "config.yaml").exists()


def test_one_checkpoint_of_a_run_is_evaluated_and_exported_with_its_record_cut_there(policy_dir, tmp_path):
    import jax

    from aerloco import checkpoint
    from aerloco.policy import load_policy

    run = tmp_path / "run7"  # two checkpoints: iteration 3 with halved actor weights, iteration 9
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.yaml").write_text((policy_dir / "config.yaml").read_text())
    policy = load_policy(policy_dir)
    tree = {"params": policy.params, "obs_norm": policy.obs_norm}
    halved = dict(tree, params=jax.tree.map(lambda x: 0.5 * x, policy.params))
    checkpoint.save(run / "checkpoints" / "ckpt_000003.npz", halved, {"iteration": 3})
    checkpoint.save(run / "checkpoints" / "ckpt_000009.npz", tree, {"iteration": 9})
    rows = [{"iteration": i, "env_steps": 96 * i, "mean_reward": 0.01 * i} for i in range(1, 10)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    early = run / "checkpoints" / "ckpt_000003.npz"

    out = tmp_path / "stages"
    assert main([*short_eval(early), "--compare", str(run), "--out", str(out), "--with-record"]) == 0
    assert {p.name for p in out.iterdir() if p.is_dir()} == {"run7-ckpt_000003", "run7"}
    first, last = (json.loads((out / n / "results.json").read_text()) for n in ("run7-ckpt_000003", "run7"))
    assert (first["meta"]["iteration"], last["meta"]["iteration"]) == (3, 9)
    assert first["speeds"][0]["mean_power_w"] != last["speeds"][0]["mean_power_w"]  # other weights rolled
    recorded = [json.loads(line)["iteration"] for line in (out / "run7-ckpt_000003" / "metrics.jsonl").open()]
    assert recorded == [1, 2, 3]
    assert len((out / "run7" / "metrics.jsonl").read_text().splitlines()) == 9

    assert main(["export", str(early), "--out", str(tmp_path / "export")]) == 0
    assert json.loads((tmp_path / "export" / "policy.json").read_text())["iteration"] == 3
    assert len((tmp_path / "export" / "metrics.jsonl").read_text().splitlines()) == 3


def test_fast_video_leaves_out_shadows_and_reflections(go2_visual, tmp_path):
    from aerloco.analysis.video import render_rollouts

    m = go2_visual.mj_model
    qpos = np.array(m.qpos0)
    qpos[2], qpos[go2_visual.qpos_adr] = 0.27, go2_visual.default_joint_pos_rad
    # Two control steps of 0.02 s: one frame at 25 frames per second.
    still = SimpleNamespace(
        qpos=np.tile(qpos, (1, 2, 1)), dt_s=0.02, base_vx=np.zeros((1, 2)), command_vx=0.0
    )
    frames = {}
    for quality in ("full", "fast"):
        path = render_rollouts(go2_visual, [still], tmp_path / f"{quality}.mp4", 160, 96, quality=quality)
        frames[quality] = imageio.get_reader(path).get_data(0).astype(float)
    # Measured mean pixel values 83.7 (full) and 72.4 (fast): the shadow and the floor's reflection.
    assert frames["full"].mean() - frames["fast"].mean() > 5.0
    assert m.vis.quality.offsamples == 4  # the model is left as it was


def test_joint_stops_are_the_ranges_narrowed_by_each_joints_margin():
    from aerloco.analysis.rollout import joint_stops_rad
    from aerloco.robots import GO2, PhysicsConfig, build_model

    robot = build_model(GO2)
    m, ids = robot.mj_model, robot.mj_model.actuator_trnid[:, 0]
    np.testing.assert_array_equal(joint_stops_rad(m, ids), robot.joint_range_rad)  # Menagerie: margin 0
    # A margin of 0.05 rad on the first joint: its constraint acts 0.05 inside each end; the second
    # without a range constraint is never on a stop.
    m.jnt_margin[ids[0]], m.jnt_limited[ids[1]] = 0.05, 0
    stops = joint_stops_rad(m, ids)
    np.testing.assert_allclose(stops[0], robot.joint_range_rad[0] + [0.05, -0.05])
    assert stops[1].tolist() == [-np.inf, np.inf]
    np.testing.assert_array_equal(stops[2:], robot.joint_range_rad[2:])
    free = build_model(GO2, PhysicsConfig(joint_limits=False)).mj_model
    assert joint_stops_rad(free, ids) is None


def test_eval_env_takes_the_nominal_joints_not_training_randomisation():
    from aerloco.analysis.rollout import eval_env_config
    from aerloco.envs.config import EnvConfig, RandomizationConfig
    from aerloco.robots import PhysicsConfig

    rand = RandomizationConfig(joint_damping_nm_s_per_rad=(0, 2), joint_frictionloss_nm=(0, 0.2))
    trained = EnvConfig(randomization=rand, physics=PhysicsConfig(joint_damping_nm_s_per_rad=2.0))
    env = eval_env_config(trained, num_envs=4, duration_s=5.0)
    assert env.randomization.joint_damping_nm_s_per_rad is None
    assert env.randomization.joint_frictionloss_nm is None
    assert env.physics == trained.physics  # so `--set env.physics.joint_damping_nm_s_per_rad=...` decides
