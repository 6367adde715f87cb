"""A trained policy: its task config, actor params and observation normaliser, from a run or policy folder.

A run folder (from `aerloco train`) holds `config.yaml` and `checkpoints/`; its latest checkpoint is used,
else best.npz. A policy folder (e.g. `policies/go2-aer-seed`, written by `aerloco export`) holds `config.yaml`
and `policy.npz`. One checkpoint file of a run (`RUN/checkpoints/ckpt_001250.npz`) names that checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from aerloco import checkpoint
from aerloco.rl import ppo
from aerloco.rl.networks import init_params
from aerloco.rl.normalizer import normalizer_init
from aerloco.runner import load_config
from aerloco.tasks import TaskConfig


@dataclass(frozen=True)
class Policy:
    cfg: TaskConfig
    params: dict  # actor layers only are needed; the full params pytree is kept
    obs_norm: Any  # NormalizerState or None
    source: Path
    iteration: int

    def act(self, obs: jax.Array) -> jax.Array:
        """Deterministic action [..., J] of raw observations [..., O] (O = 48 for one Go2 frame)."""
        return ppo.deterministic_action(self.params, self.obs_norm, obs)


def _template(cfg: TaskConfig, obs_size: int, critic_size: int, action_size: int) -> dict:
    params = init_params(
        jax.random.PRNGKey(0), obs_size, critic_size, action_size, cfg.ppo.actor_hidden, cfg.ppo.critic_hidden
    )
    norm = normalizer_init(obs_size) if cfg.ppo.empirical_normalization else None
    return {"params": params, "obs_norm": norm}


# A policy folder's weights: actor, std, critic and observation normaliser; no critic normaliser, which
# only a run's checkpoints keep.
POLICY_FILE = "policy.npz"


def policy_file(folder: Path) -> Path:
    """The file a policy is read from: a policy folder's policy.npz, else a run's latest checkpoint.

    The latest, not best.npz: the curriculum makes later commands harder, so the highest episode return
    often comes from a policy trained on a narrower speed range.
    """
    if (folder / POLICY_FILE).is_file():
        return folder / POLICY_FILE
    ckpts = checkpoint.list_checkpoints(folder / "checkpoints")
    if ckpts:
        return ckpts[-1]
    if (folder / "checkpoints" / "best.npz").is_file():
        return folder / "checkpoints" / "best.npz"
    raise FileNotFoundError(f"{folder} holds no policy.npz and no checkpoint: not a policy or run folder")


def source_folder(source: str | Path) -> Path:
    """The run or policy folder `source` names: `source` itself, or the folder of a weights file, a run's
    for `RUN/checkpoints/ckpt_001250.npz` or `best.npz`."""
    source = Path(source)
    if source.suffix != ".npz" or not source.is_file():
        return source
    return source.parent.parent if source.parent.name == "checkpoints" else source.parent


def checked_source_folder(source: str | Path) -> Path:
    """`source_folder(source)`, stopping with a one-line error where that folder has no config.yaml."""
    from aerloco.config import ConfigError

    folder = source_folder(source)
    if not (folder / "config.yaml").is_file():
        raise ConfigError(f"{source} is not a run or policy folder, nor a run's checkpoint (no config.yaml)")
    return folder


def source_name(source: str | Path) -> str:
    """A policy's name in tables, plots and result folders: the folder's, with the checkpoint's stem for
    one checkpoint of a run (`run7-ckpt_001250`), so that two stages of one run can be compared."""
    source, folder = Path(source), source_folder(source)
    return f"{folder.name}-{source.stem}" if source.parent.name == "checkpoints" else folder.name


def load_policy(source: str | Path) -> Policy:
    """The policy in a run or policy folder, or in one of a run's checkpoint files."""
    from aerloco.envs import observations
    from aerloco.robots import ROBOTS

    source = Path(source)
    folder = source_folder(source)
    if not folder.is_dir():
        raise FileNotFoundError(f"{source} is not a folder (expected a run or policy folder or a checkpoint)")
    cfg = load_config(folder / "config.yaml")
    path = source if source.is_file() else policy_file(folder)
    robot = ROBOTS[cfg.robot]
    joints = _num_joints(cfg)
    obs_size = observations.policy_size(joints, cfg.env.observations)
    template = _template(cfg, obs_size, observations.critic_size(joints, len(robot.foot_geoms)), joints)
    saved, meta = checkpoint.load(path, template)
    return Policy(cfg, saved["params"], saved["obs_norm"], path, int(meta.get("iteration", -1)))


def _num_joints(cfg: TaskConfig) -> int:
    from aerloco.robots import ROBOTS, build_model

    return build_model(ROBOTS[cfg.robot], cfg.env.physics).num_joints


def save_policy(folder: Path, policy: Policy) -> Path:
    """Writes `policy.npz` (actor, critic and normaliser; no optimiser) and `config.yaml` into `folder`."""
    from aerloco.runner import save_config

    folder.mkdir(parents=True, exist_ok=True)
    save_config(policy.cfg, folder / "config.yaml")
    out = folder / POLICY_FILE
    tree = {"params": policy.params, "obs_norm": policy.obs_norm}
    checkpoint.save(
        out, jax.tree.map(np.asarray, tree), {"task": policy.cfg.task, "iteration": policy.iteration}
    )
    return out
