"""`aerloco train` end to end on the CPU: run folder, reproducibility, SIGKILL and resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import yaml

from aerloco import checkpoint
from conftest import TINY_TRAIN

TIMING = {"iteration_s", "steps_per_s"}
POLICIES = Path(__file__).resolve().parents[1] / "policies"


def train_cmd(logdir, name, iterations, *extra):
    return [sys.executable, "-m", "aerloco.cli", "train", "--logdir", str(logdir), "--run-name", name,
            "--max-iterations", str(iterations), *TINY_TRAIN, *extra]  # fmt: skip


def rows(run):
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def strip_timing(rs):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rs]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    logdir = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        subprocess.run(train_cmd(logdir, name, 3, "--seed", "7", "--set", "run.save_interval=2"), check=True)
    return logdir


def test_run_folder_contents(two_runs):
    run = two_runs / "a"
    assert (run / "config.yaml").is_file() and (run / "tb").is_dir()
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["task"] == "go2-aer" and cfg["env"]["num_envs"] == 8 and cfg["run"]["seed"] == 7
    info = json.loads((run / "run.json").read_text())
    assert {"argv", "commit", "packages", "card"} <= set(info) and info["packages"]["mujoco"] == "3.17.0"
    assert [p.name for p in checkpoint.list_checkpoints(run / "checkpoints")] == [
        "ckpt_000002.npz",
        "ckpt_000003.npz",
    ]
    assert (run / "checkpoints" / "best.npz").is_file() or rows(run)[-1]["mean_episode_return"] is None
    r = rows(run)
    assert [x["iteration"] for x in r] == [1, 2, 3] and r[-1]["env_steps"] == 3 * 8 * 4
    assert r[-1]["card"] == info["card"] and r[-1]["commit"] == info["commit"]  # per row: chunks may differ
    for key in (
        "mean_reward",
        "track_lin_vel_error",
        "mech_power_w",
        "command_vx_max",
        "learning_rate",
        "action_std",
    ):
        assert r[-1][key] is not None, key


def test_same_seed_gives_identical_metrics(two_runs):
    assert strip_timing(rows(two_runs / "a")) == strip_timing(rows(two_runs / "b"))


def test_sigkill_between_checkpoints_then_resume(tmp_path):
    cmd = train_cmd(tmp_path, "k", 40, "--set", "run.save_interval=2")
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    run = tmp_path / "k"
    deadline = time.time() + 240
    while time.time() < deadline:
        done = len(rows(run)) if (run / "metrics.jsonl").exists() else 0
        if done >= 5:
            break
        time.sleep(0.1)
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    ckpts = checkpoint.list_checkpoints(run / "checkpoints")
    assert ckpts, "no checkpoint before the kill"
    last = ckpts[-1]
    saved_iteration = int(last.stem.split("_")[1])
    with np.load(last) as z:
        saved_params = {k: z[k] for k in z.files if k.startswith("['params']")}

    from aerloco.runner import Trainer, load_config

    trainer = Trainer(load_config(run / "config.yaml"), run, resume=True)
    assert trainer.iteration == saved_iteration
    resumed = checkpoint._flatten({"params": trainer.state.params})
    for k, v in saved_params.items():
        np.testing.assert_array_equal(resumed[k], v)
    # Rows written after that checkpoint are dropped, so the log continues without gaps or repeats.
    assert [x["iteration"] for x in rows(run)] == list(range(1, saved_iteration + 1))

    limit = saved_iteration + 2
    subprocess.run(
        [
            sys.executable,
            "-m",
            "aerloco.cli",
            "train",
            "--resume",
            str(run),
            "--max-iterations",
            str(limit),
            "--no-progress",
        ],
        check=True,
    )
    assert [x["iteration"] for x in rows(run)] == list(range(1, limit + 1))
    assert not [p for p in (run / "checkpoints").iterdir() if p.name.endswith(".tmp")]
    # run.json keeps the first command line; the Trainer above and the CLI each add a resume entry.
    info = json.loads((run / "run.json").read_text())
    assert "--resume" not in info["argv"] and len(info["resumes"]) == 2
    assert (
        info["resumes"][-1]["from_iteration"] == saved_iteration and "--resume" in info["resumes"][-1]["argv"]
    )


def networks_of(trainer) -> dict:
    """The trainer's actor, critic and normalisers, flattened to a checkpoint's keys."""
    state = trainer.state
    tree = {"params": state.params, "obs_norm": state.obs_norm, "critic_obs_norm": state.critic_obs_norm}
    return checkpoint._flatten(tree)


def test_init_from_a_run_starts_from_its_networks_with_a_fresh_optimiser(two_runs, tmp_path):
    from aerloco.runner import Trainer, load_config

    source = two_runs / "a"
    with np.load(checkpoint.list_checkpoints(source / "checkpoints")[-1]) as z:
        networks = ("['params']", "['obs_norm']", "['critic_obs_norm']")
        saved = {k: z[k] for k in z.files if k.startswith(networks)}
    cfg = load_config(source / "config.yaml")
    trainer = Trainer(cfg, tmp_path / "warm", init_from=source)
    started = networks_of(trainer)
    assert started.keys() == saved.keys()
    for k, v in saved.items():
        np.testing.assert_array_equal(started[k], v, err_msg=k)
    assert trainer.iteration == 0
    moments = [x for x in jax.tree.leaves(trainer.state.opt_state) if np.ndim(x) > 0]
    assert moments and all(not np.any(np.asarray(x)) for x in moments)  # Adam's moments start at zero
    info = json.loads((tmp_path / "warm" / "run.json").read_text())
    assert info["init_from"] == {
        "folder": source.name, "file": "ckpt_000003.npz", "task": "go2-aer", "preset": "seed", "iteration": 3
    }  # fmt: skip

    # One checkpoint file of the run names that checkpoint, not the latest.
    earlier = source / "checkpoints" / "ckpt_000002.npz"
    with np.load(earlier) as z:
        saved = {k: z[k] for k in z.files if k.startswith(networks)}
    started = networks_of(Trainer(cfg, tmp_path / "warm2", init_from=earlier))
    for k, v in saved.items():
        np.testing.assert_array_equal(started[k], v, err_msg=k)
    info = json.loads((tmp_path / "warm2" / "run.json").read_text())["init_from"]
    assert (info["folder"], info["file"], info["iteration"]) == ("a", "ckpt_000002.npz", 2)

    # The command line trains on from there.
    subprocess.run(train_cmd(tmp_path, "cli", 1, "--init-from", str(source)), check=True)
    assert [x["iteration"] for x in rows(tmp_path / "cli")] == [1]
    assert json.loads((tmp_path / "cli" / "run.json").read_text())["init_from"]["iteration"] == 3


def test_init_from_a_policy_folder_keeps_a_fresh_critic_normaliser(tmp_path):
    from aerloco.config import apply_overrides
    from aerloco.rl.normalizer import normalizer_init
    from aerloco.runner import Trainer
    from aerloco.tasks import make_task

    cfg = apply_overrides(make_task("go2-aer"), ["env.num_envs=8"])
    trainer = Trainer(cfg, tmp_path / "warm", init_from=POLICIES / "go2-aer-seed")
    with np.load(POLICIES / "go2-aer-seed" / "policy.npz") as z:
        std = z["['params']['std']"]
        obs_mean = z["['obs_norm'].mean"]
    np.testing.assert_array_equal(np.asarray(trainer.state.params["std"]), std)
    np.testing.assert_array_equal(np.asarray(trainer.state.obs_norm.mean), obs_mean)
    fresh = normalizer_init(trainer.env.critic_obs_size)
    np.testing.assert_array_equal(np.asarray(trainer.state.critic_obs_norm.var), np.asarray(fresh.var))


def test_init_from_another_robot_is_one_line(tmp_path, capsys):
    from aerloco.cli import main

    code = main(["train", "--init-from", str(POLICIES / "go1-aer"), "--logdir", str(tmp_path), *TINY_TRAIN])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert err.endswith("is a go1 policy; this run trains the go2")
    assert not list(tmp_path.iterdir())


def test_run_info_commit_can_be_named(monkeypatch):
    from aerloco.runner import run_info

    monkeypatch.setenv("AERLOCO_COMMIT", "abc1234")
    assert run_info(["train"])["commit"] == "abc1234"


def test_envs_start_and_resume_at_random_points_of_their_episodes(two_runs, tmp_path):
    import shutil

    from aerloco.config import apply_overrides
    from aerloco.runner import Trainer, load_config

    cfg = load_config(two_runs / "a" / "config.yaml")
    length = round(cfg.env.episode_length_s / cfg.env.control_dt_s)  # 1000 control steps

    def steps(trainer):
        return np.asarray(trainer.state.env_state.memory.step_count)

    fresh = steps(Trainer(cfg, tmp_path / "fresh"))
    run = shutil.copytree(two_runs / "a", tmp_path / "a")  # resuming writes to the run folder
    resumed = steps(Trainer(cfg, run, resume=True))
    for s in (fresh, resumed):
        assert s.min() >= 0 and s.max() < length and len(set(s.tolist())) == 8  # 8 envs, all apart
    assert not np.array_equal(fresh, resumed)
    off = apply_overrides(cfg, ["run.random_initial_episode_progress=false"])
    np.testing.assert_array_equal(steps(Trainer(off, tmp_path / "off")), 0)
