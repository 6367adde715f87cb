"""Bad input: one line naming the value and what is allowed, exit code 2, no traceback, nothing written."""

from pathlib import Path

import pytest

from aerloco.cli import main

SHIPPED = Path(__file__).resolve().parents[1] / "policies" / "go2-aer-seed"

CASES = [
    (
        ["train", "--task", "go2-fly"],
        "unknown task 'go2-fly'; allowed: ['anymal-c-aer', 'anymal-c-velocity', 'go1-aer', 'go1-velocity', "
        "'go2-aer', 'go2-velocity']",
    ),
    (
        ["train", "--preset", "fast"],
        "unknown preset 'fast' for the aer tasks; allowed: ['paper', 'seed', 'variant']",
    ),
    (["train", "--task", "go2-velocity", "--preset", "energy-x"], "allowed: plain, energy-<w>"),
    (["train", "--set", "ppo.learnin_rate=1e-3"], "unknown config key 'ppo.learnin_rate'; valid keys:"),
    (["train", "--set", "ppo.learning_rate=fast"], "ppo.learning_rate must be float, got 'fast'"),
    (["train", "--set", "reward.weights.flying=1.0"], "unknown reward term(s) ['flying']"),
    (["train", "--set", "env.commands.lin_vel_x_mps=[2, 1]"], "low <= high"),
    (
        ["train", "--set", "env.commands.slow_forward_fraction=1.5"],
        "commands.slow_forward_fraction must be in [0, 1], got 1.5",
    ),
    (
        ["train", "--set", "env.commands.slow_forward_min_mps=1.5"],
        "commands.slow_forward_min_mps and slow_forward_max_mps must satisfy 0 <= min < max, got 1.5 and 1.0",
    ),
    (
        ["train", "--set", "env.randomization.joint_damping_nm_s_per_rad=[2, 1]"],
        "randomization.joint_damping_nm_s_per_rad must be (low, high) with 0 <= low <= high, got (2.0, 1.0)",
    ),
    (
        ["train", "--set", "env.randomization.gravity_offset_mps2=-1"],
        "randomization.gravity_offset_mps2 must be >= 0 m/s^2 (0: off), got -1.0",
    ),
    (
        ["train", "--set", "env.observations.history_steps=0"],
        "observations.history_steps must be an integer >= 1, got 0",
    ),
    (
        ["train", "--set", "env.physics.actuator_lag_s=-0.02"],
        "physics.actuator_lag_s must be >= 0 s, got -0.02",
    ),
    (
        ["train", "--set", "env.physics.joint_armature_kg_m2=-0.01"],
        "physics.joint_armature_kg_m2 must be >= 0, got -0.01",
    ),
    (
        ["train", "--set", "env.physics.solver_tolerance=-1e-4"],
        "physics.solver_tolerance must be >= 0, got -0.0001",
    ),
    (
        ["train", "--set", "env.physics.cone=round"],
        "physics.cone 'round' is not allowed; allowed: ['pyramidal', 'elliptic']",
    ),
    (
        ["train", "--set", "env.physics.solver=pgs"],
        "physics.solver 'pgs' is not allowed; allowed: ['newton', 'cg']",
    ),
    (
        ["train", "--set", "env.physics.solver_iterations=0"],
        "physics.solver_iterations must be >= 1, got 0",
    ),
    (
        ["train", "--set", "env.physics.line_search_iterations=-1"],
        "physics.line_search_iterations must be >= 1, got -1",
    ),
    (
        ["train", "--set", "env.physics.foot_condim=2"],
        "physics.foot_condim must be one of [1, 3, 4, 6], got 2",
    ),
    (["train", "--set", "env.physics.timestep_s=0"], "physics.timestep_s must be > 0 s, got 0.0"),
    (
        ["train", "--set", "env.physics.foot_solref=[0, 1]"],
        "physics.foot_solref must be (time constant > 0 s, ratio > 0), got (0.0, 1.0)",
    ),
    (
        ["train", "--task", "go1-aer", "--set", "env.hip_action_scale_factor=0"],
        "hip_action_scale_factor must be > 0, got 0.0",
    ),
    (["train", "--set", "ppo.num_mini_batches=0"], "num_mini_batches must be >= 1, got 0"),
    (["train", "--set", "ppo.num_steps_per_env=0"], "num_steps_per_env must be >= 1, got 0"),
    (["train", "--set", "ppo.gamma=2"], "gamma must be in (0, 1], got 2.0"),
    (["train", "--set", "ppo.learning_rate=-1"], "learning_rate must be > 0, got -1.0"),
    (["train", "--set", "ppo.init_noise_std=0"], "init_noise_std must be > 0, got 0.0"),
    (["train", "--set", "ppo.actor_hidden=[256, 0]"], "actor_hidden widths must be >= 1, got [256, 0]"),
    (
        ["train", "--set", "ppo.min_learning_rate=0.1"],
        "min_learning_rate 0.1 must be <= max_learning_rate 0.01",
    ),
    (["train", "--set", "run.time_limit_s=-1"], "time_limit_s must be >= 0 s (0: no limit), got -1.0"),
    (["train", "--set", "reward.tracking_std_mps=0"], "tracking_std_mps must be > 0, got 0.0"),
    (
        ["train", "--set", "reward.energy_sigma_lin=0", "--set", "reward.energy_sigma_ang=0"],
        "energy_sigma_lin and energy_sigma_ang are both 0",
    ),
    (["train", "--set", "env.commands.resample_time_s=0"], "commands.resample_time_s must be > 0, got 0.0"),
    (["train", "--set", "env.curriculum.step_mps=-1"], "curriculum.step_mps must be >= 0, got -1.0"),
    (
        ["train", "--set", "env.randomization.friction=[1, 0.5]"],
        "randomization.friction must be (low, high) with low <= high, got (1.0, 0.5)",
    ),
    (["train", "--set", "seed"], "override 'seed' is not key=value"),
    (["train", "--num-envs", "-4"], "num_envs must be >= 1, got -4"),
    (["train", "--max-iterations", "0"], "max_iterations must be >= 1, got 0"),
    (["train", "--resume", "does/not/exist"], "does/not/exist/config.yaml does not exist"),
    (["train", "--resume", "a", "--init-from", "b"], "--init-from starts a new run; --resume continues one"),
    (["train", "--init-from", "does/not/exist"], "--init-from does/not/exist is not a folder"),
    (["eval", "does/not/exist", "--speeds", "0.5"], "does/not/exist is not a run or policy folder"),
    (["play", "r/checkpoints/ckpt_000001.npz"], "ckpt_000001.npz is not a run or policy folder, nor a run"),
    (["eval", "x", "--speeds", "0.5,9"], "--speeds [9.0] outside the allowed range [-5.0, 5.0] m/s"),
    (["eval", "x", "--speeds", "1:0.5:-1"], "is not a comma list (0.5,1.0) or start:stop:step"),
    (["eval", "x", "--num-envs", "0"], "--num-envs must be > 0 and finite, got 0"),
    (["eval", "x", "--warmup", "-1"], "--warmup must be >= 0 s and finite, got -1.0"),
    (["eval", "x", "--warmup", "nan"], "--warmup must be >= 0 s and finite, got nan"),
    (["eval", "x", "--duration", "inf"], "--duration must be > 0 and finite, got inf"),
    (["eval", "x", "--check-tracking", "0"], "--check-tracking must be > 0 and finite, got 0.0"),
    (["eval", "x", "--check-tracking", "nan"], "--check-tracking must be > 0 and finite, got nan"),
    (["eval", "x", "--bogus", "1"], "aerloco: error: unrecognized arguments: --bogus 1"),
    (["eval", "x", "--num-envs", "abc"], "eval: argument --num-envs: invalid int value: 'abc'"),
    (["play", "x", "--video-quality", "best"], "argument --video-quality: invalid choice: 'best'"),
    (["fly"], "argument command: invalid choice: 'fly'"),
    (["eval", "x", "--video-size", "big"], "--video-size 'big' is not WIDTHxHEIGHT in pixels"),
    (["play", "x", "--video-size", "8x8"], "--video-size '8x8': width and height must be 16 to 4096"),
    (
        ["eval", "x", "--set", "ppo.learning_rate=1"],
        "only env.physics.KEY=VALUE (the physics) and reward.KEY=VALUE",
    ),
    (
        ["compare", "does/not/exist", "x"],
        "no results file at does/not/exist (give a results.json or a folder",
    ),
    (["compare", "x", "y", "--range", "fast"], "--range 'fast' is not LOW:HIGH in m/s, e.g. 0.5:2.5"),
    (["compare", "x", "y", "--range", "2:1"], "--range '2:1': LOW and HIGH must be finite with LOW <= HIGH"),
    (["compare", "x", "y", "--max-error", "0"], "--max-error must be > 0 and finite, got 0.0"),
]


@pytest.mark.parametrize("argv,expected", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_bad_input_gives_one_line(argv, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main([*argv, "--logdir", str(tmp_path / "runs")] if argv[0] == "train" else argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("aerloco: error: ") and "\n" not in err and "Traceback" not in err
    assert expected in err
    assert not (tmp_path / "runs").exists()


def test_env_count_must_split_into_minibatches(tmp_path, capsys):
    argv = [
        "train",
        "--num-envs",
        "3",
        "--set",
        "ppo.num_steps_per_env=1",
        "--logdir",
        str(tmp_path / "runs"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "must be divisible by num_mini_batches=4" in err and "\n" not in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--logdir", "{blocked}/runs"],
        ["eval", str(SHIPPED), "--speeds", "1", "--out", "{blocked}/eval"],
        ["export", str(SHIPPED), "--out", "{blocked}/export"],
    ],
    ids=["train", "eval", "export"],
)
def test_output_folder_under_a_file_gives_one_line(argv, tmp_path, capsys):
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert main([a.format(blocked=blocked) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aerloco: error: Not a directory: ") and "\n" not in err
    assert str(blocked) in err
