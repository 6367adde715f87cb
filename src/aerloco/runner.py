"""The host loop of `aerloco train`: logging, checkpoints, resume and the command curriculum.

Everything numeric happens in the jitted iteration (`aerloco.rl.ppo.make_train_iteration`); this loop
only reads its scalar metrics, writes them (console, TensorBoard, metrics.jsonl), moves the curriculum
once per episode length and saves checkpoints.

Run folder:
  config.yaml      the resolved TaskConfig (what `--resume` reloads)
  run.json         command line, git commit, package versions, devices, the policy it started from
  metrics.jsonl    one JSON row per iteration
  tb/              TensorBoard scalars
  checkpoints/     ckpt_<iteration>.npz (the last `keep_last`) and best.npz (highest mean episode return)
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from aerloco import checkpoint
from aerloco.config import ConfigError, from_dict, to_dict
from aerloco.envs.commands import widen_ranges
from aerloco.rl import ppo
from aerloco.tasks import TaskConfig, build_env

log = logging.getLogger("aerloco")

TRACKING_TERM = "track_lin_vel_xy_exp"


class TrainingDivergedError(RuntimeError):
    """The network parameters became non-finite; nothing after the last checkpoint is saved."""


@dataclass
class Curriculum:
    """Host-side bookkeeping of the tutorial's curriculum: tracking sums since the last check."""

    env_steps_per_env: int = 0
    tracking_sum: float = 0.0
    episodes: float = 0.0

    def to_dict(self) -> dict:
        return {
            "env_steps_per_env": self.env_steps_per_env,
            "tracking_sum": self.tracking_sum,
            "episodes": self.episodes,
        }


def save_config(cfg: TaskConfig, path: Path) -> None:
    checkpoint.atomic_write_bytes(path, yaml.safe_dump(to_dict(cfg), sort_keys=False).encode())


def load_config(path: Path) -> TaskConfig:
    if not path.is_file():
        raise ConfigError(f"{path} does not exist: not a run or policy folder (it needs config.yaml)")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"{path} is unreadable ({err})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} does not hold a task config")
    return from_dict(TaskConfig, data)


def _saved_part(state: ppo.TrainState) -> dict:
    """What a checkpoint keeps: everything but the env batch, which a resumed run resets afresh."""
    return {
        "params": state.params,
        "opt_state": state.opt_state,
        "obs_norm": state.obs_norm,
        "critic_obs_norm": state.critic_obs_norm,
        "key": state.key,
        "learning_rate": state.learning_rate,
        "iteration": state.iteration,
        "command_ranges": state.env_state.command_ranges,
    }


def _restore(state: ppo.TrainState, saved: dict) -> ppo.TrainState:
    env_state = state.env_state._replace(command_ranges=jnp.asarray(saved["command_ranges"]))
    return state._replace(
        params=saved["params"],
        opt_state=saved["opt_state"],
        obs_norm=saved["obs_norm"],
        critic_obs_norm=saved["critic_obs_norm"],
        key=jnp.asarray(saved["key"]),
        learning_rate=jnp.asarray(saved["learning_rate"]),
        iteration=jnp.asarray(saved["iteration"]),
        env_state=env_state,
    )


def warm_start(state: ppo.TrainState, cfg: TaskConfig, init_from: Path) -> tuple[ppo.TrainState, dict]:
    """`state` with the networks (actor, std, critic) and normalisers of the policy `init_from` names: a
    run or policy folder, or one checkpoint file of a run.

    Optimiser, learning rate, iteration, command ranges and curriculum stay fresh: the new run is a new
    experiment (other reward, commands or physics) that starts from a trained policy. A policy folder keeps
    no critic normaliser; a fresh one holds the first rollout's statistics from the second iteration on.
    """
    from aerloco.policy import POLICY_FILE, policy_file, source_folder

    folder = source_folder(init_from)
    if not folder.is_dir():
        raise FileNotFoundError(
            f"--init-from {init_from} is not a folder "
            "(expected a run or policy folder, or a run's checkpoint)"
        )
    source = load_config(folder / "config.yaml")
    if source.robot != cfg.robot:
        raise ConfigError(f"--init-from {folder} is a {source.robot} policy; this run trains the {cfg.robot}")
    if source.ppo.empirical_normalization != cfg.ppo.empirical_normalization:
        raise ConfigError(
            f"--init-from {folder} has ppo.empirical_normalization={source.ppo.empirical_normalization}; "
            "this run needs the same"
        )
    path = init_from if init_from.is_file() else policy_file(folder)
    template = {"params": state.params, "obs_norm": state.obs_norm}
    if path.name != POLICY_FILE:  # a run's checkpoint, which also keeps the critic normaliser
        template["critic_obs_norm"] = state.critic_obs_norm
    saved, meta = checkpoint.load(path, template)
    state = state._replace(**saved)
    opt_state = ppo.make_optimizer(cfg.ppo).init(state.params)
    record = {
        "folder": portable_argv([str(folder)])[0],
        "file": path.name,
        "task": source.task,
        "preset": source.preset,
        "iteration": meta.get("iteration"),
    }
    return ppo.unalias(state._replace(opt_state=opt_state)), record


def portable_argv(argv: list[str]) -> list[str]:
    """argv with every absolute path cut to its last component, for records that leave the machine."""
    return [Path(a).name if Path(a).is_absolute() else a for a in argv]


def _git_commit() -> str:
    """Short HEAD commit of the checkout this module lives in; "" outside git."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=False,
            cwd=Path(__file__).parent,
        ).stdout.strip()
    except OSError:
        return ""


def run_info(argv: list[str] | None) -> dict:
    def version(pkg: str) -> str | None:
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return None

    # AERLOCO_COMMIT names the code where the copy being run is not its own git checkout.
    commit = os.environ.get("AERLOCO_COMMIT") or _git_commit()
    return {
        "argv": argv if argv is not None else sys.argv,
        "commit": commit or None,
        "python": platform.python_version(),
        "packages": {
            p: version(p) for p in ("aerloco", "jax", "jaxlib", "mujoco", "mujoco-mjx", "optax", "numpy")
        },
        "devices": [str(d) for d in jax.devices()],
        "card": jax.devices()[0].device_kind,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


class Trainer:
    """Builds the env, the train state and the jitted iteration of one run folder."""

    def __init__(
        self,
        cfg: TaskConfig,
        run_dir: Path,
        resume: bool = False,
        argv: list[str] | None = None,
        init_from: Path | None = None,
    ):
        self.cfg, self.run_dir = cfg, run_dir
        self.ckpt_dir = run_dir / "checkpoints"
        self.env = build_env(cfg)
        ppo.validate_config(cfg.env.num_envs, cfg.ppo, len(jax.devices()))
        key = jax.random.PRNGKey(cfg.run.seed)
        state = ppo.init_train_state(self.env, cfg.ppo, key)
        self.curriculum = Curriculum()
        self.best_return = -math.inf
        info = run_info(argv)
        # In every metrics row: a resumed chunk may run on another card or commit than the first.
        self.provenance = {"card": info["card"], "commit": info["commit"]}
        if resume:
            state = self._resume(state)
            self._record_resume(info, int(state.iteration))
        else:
            if init_from is not None:
                state, info["init_from"] = warm_start(state, cfg, init_from)
            run_dir.mkdir(parents=True, exist_ok=True)
            self.ckpt_dir.mkdir(exist_ok=True)
            save_config(cfg, run_dir / "config.yaml")
            checkpoint.atomic_write_bytes(run_dir / "run.json", json.dumps(info, indent=1).encode())
        if cfg.run.random_initial_episode_progress:
            # Its own stream, reproducible per starting iteration (a resume draws afresh).
            key = jax.random.fold_in(jax.random.fold_in(key, int(state.iteration)), 1)
            state = state._replace(env_state=self.env.with_random_episode_progress(state.env_state, key))
        self.state = ppo.shard_train_state(state)
        self.iteration_fn = ppo.make_train_iteration(self.env, cfg.ppo)

    def _resume(self, state: ppo.TrainState) -> ppo.TrainState:
        ckpts = checkpoint.list_checkpoints(self.ckpt_dir)
        if not ckpts:
            raise checkpoint.CheckpointError(f"run {self.run_dir} has no checkpoint to resume from")
        saved, meta = checkpoint.load(ckpts[-1], _saved_part(state))
        if meta.get("task") != self.cfg.task:
            raise checkpoint.CheckpointError(
                f"checkpoint {ckpts[-1]} is of task {meta.get('task')!r}, not {self.cfg.task!r}"
            )
        self.curriculum = Curriculum(**meta.get("curriculum", {}))
        self.best_return = meta.get("best_return", -math.inf)
        # A fresh env batch: derive its key from the iteration so that resumes are reproducible.
        env_key = jax.random.fold_in(jax.random.PRNGKey(self.cfg.run.seed), int(saved["iteration"]))
        state = state._replace(env_state=self.env.reset(env_key))
        _truncate_metrics(self.run_dir / "metrics.jsonl", int(saved["iteration"]))
        return _restore(state, saved)

    def _record_resume(self, info: dict, iteration: int) -> None:
        """run.json keeps the first chunk's record; each resume adds who continued it, where and from when."""
        path = self.run_dir / "run.json"
        record = json.loads(path.read_text()) if path.is_file() else {}
        entry = {k: info[k] for k in ("argv", "commit", "card", "started")}
        record.setdefault("resumes", []).append({"from_iteration": iteration} | entry)
        checkpoint.atomic_write_bytes(path, json.dumps(record, indent=1).encode())

    @property
    def iteration(self) -> int:
        return int(self.state.iteration)

    def save(self) -> None:
        it = self.iteration
        meta = {
            "task": self.cfg.task,
            "iteration": it,
            "curriculum": self.curriculum.to_dict(),
            "best_return": self.best_return,
        }
        checkpoint.save(checkpoint.checkpoint_path(self.ckpt_dir, it), _saved_part(self.state), meta)
        checkpoint.prune(self.ckpt_dir, self.cfg.run.keep_last)

    def save_best(self, mean_return: float) -> None:
        if np.isfinite(mean_return) and mean_return > self.best_return:
            self.best_return = mean_return
            meta = {"task": self.cfg.task, "iteration": self.iteration, "best_return": mean_return}
            checkpoint.save(self.ckpt_dir / "best.npz", _saved_part(self.state), meta)

    def step_curriculum(self, metrics: dict[str, float]) -> dict[str, float]:
        """Accumulates tracking sums; once per episode length applies the widening rule."""
        cfg = self.cfg
        c = self.curriculum
        c.env_steps_per_env += cfg.ppo.num_steps_per_env
        c.tracking_sum += metrics.get(f"episode/reward/{TRACKING_TERM}", 0.0)
        c.episodes += metrics["num_episodes"]
        ranges = self.state.env_state.command_ranges
        if c.env_steps_per_env >= self.env.episode_length:
            weight = cfg.reward.weights.get(TRACKING_TERM, 0.0)
            per_s = c.tracking_sum / max(c.episodes, 1.0) / cfg.env.episode_length_s
            if c.episodes > 0 and weight > 0:
                new = widen_ranges(np.asarray(ranges), per_s, weight, cfg.env.curriculum)
                if not np.array_equal(np.asarray(new), np.asarray(ranges)):
                    ranges = jax.device_put(jnp.asarray(new, jnp.float32), ranges.sharding)
                    self.state = self.state._replace(
                        env_state=self.state.env_state._replace(command_ranges=ranges)
                    )
            self.curriculum = Curriculum()
        r = np.asarray(ranges)
        return {
            "command_vx_min": float(r[0, 0]),
            "command_vx_max": float(r[0, 1]),
            "command_vy_max": float(r[1, 1]),
        }


def _truncate_metrics(path: Path, iteration: int) -> None:
    """Drops rows past `iteration` (written after the checkpoint a resume starts from)."""
    if not path.is_file():
        return
    rows = [line for line in path.read_text().splitlines() if line.strip()]
    kept = []
    for line in rows:
        try:
            if json.loads(line)["iteration"] <= iteration:
                kept.append(line)
        except (json.JSONDecodeError, KeyError):
            break  # a torn last line from a crash
    checkpoint.atomic_write_bytes(path, ("\n".join(kept) + "\n" if kept else "").encode())


def summarize(raw: dict[str, Any], cfg: TaskConfig) -> dict[str, float]:
    """Scalar metrics of one iteration: `rollout/<k>` become per-step means `<k>`, the episode sums of
    reward terms become per-episode means `reward/<term>`, and non-finite resets are counted."""
    m = {k: float(v) for k, v in raw.items()}
    episodes = m.get("num_episodes", 0.0)
    out = {k: v for k, v in m.items() if not k.startswith(("episode/", "rollout/"))}
    out["mean_episode_length_s"] = out.pop("mean_episode_length", math.nan) * cfg.env.control_dt_s
    for k, v in m.items():
        if k.startswith("rollout/") and not k.startswith("rollout/reward/"):
            out[k.removeprefix("rollout/")] = v
        elif k.startswith("episode/reward/") and cfg.reward.weights.get(k.removeprefix("episode/reward/")):
            out[k.removeprefix("episode/")] = v / episodes if episodes else math.nan  # sum of dt * w * r
        elif k == "episode/nonfinite":
            out["nonfinite_resets"] = v
    return out


def train(
    cfg: TaskConfig,
    run_dir: Path,
    resume: bool = False,
    argv: list[str] | None = None,
    progress: bool = True,
    init_from: Path | None = None,
) -> Path:
    """Trains until `cfg.run.max_iterations`; returns the run folder. `init_from`: see `warm_start`."""
    from aerloco.logs import RunLogger

    trainer = Trainer(cfg, run_dir, resume=resume, argv=argv, init_from=init_from)
    steps_per_iteration = cfg.env.num_envs * cfg.ppo.num_steps_per_env
    with RunLogger(run_dir, cfg, start=trainer.iteration, show_progress=progress) as logger:
        t0 = start = time.perf_counter()
        while trainer.iteration < cfg.run.max_iterations:
            trainer.state, raw = trainer.iteration_fn(trainer.state)
            raw = jax.device_get(raw)
            it = trainer.iteration
            dt = time.perf_counter() - t0
            t0 = time.perf_counter()
            scalars = {k: float(v) for k, v in raw.items()}
            row = summarize(scalars, cfg) | trainer.step_curriculum(scalars)
            row |= {
                "iteration": it,
                "env_steps": it * steps_per_iteration,
                "iteration_s": dt,
                "steps_per_s": steps_per_iteration / dt,
            } | trainer.provenance
            logger.log(row)
            if not math.isfinite(row.get("action_std", 0.0)):
                raise TrainingDivergedError(
                    f"the policy became non-finite at iteration {it}; the last good checkpoint is kept in "
                    f"{trainer.ckpt_dir} (lower ppo.learning_rate or check the env's nonfinite_resets)"
                )
            trainer.save_best(row.get("mean_episode_return", math.nan))
            out_of_time = 0 < cfg.run.time_limit_s <= time.perf_counter() - start
            if it % cfg.run.save_interval == 0 or it == cfg.run.max_iterations or out_of_time:
                trainer.save()
            if out_of_time:
                log.info(
                    "time limit of %.0f s reached at iteration %d; resume with --resume %s",
                    cfg.run.time_limit_s,
                    it,
                    run_dir,
                )
                break
    return run_dir
