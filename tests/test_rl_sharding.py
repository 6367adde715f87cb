"""Data-parallel training over 2 fake CPU devices matches 1 device and really splits the env batch.

Runs in a subprocess because the device count is fixed when jax initialises its backend.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

SCRIPT = textwrap.dedent(
    """
    import json
    import jax
    from aerloco.rl.ppo import PPOConfig, init_train_state, make_train_iteration, shard_train_state
    from aerloco.rl.toy_env import PointMassEnv

    devices = jax.devices()
    assert len(devices) == 2, devices
    env = PointMassEnv(num_envs=64)
    cfg = PPOConfig(actor_hidden=(32, 32), critic_hidden=(32, 32))

    def run(devs):
        train_iteration = make_train_iteration(env, cfg, devices=devs)
        state = shard_train_state(init_train_state(env, cfg, jax.random.PRNGKey(0)), devs)
        out = []
        for _ in range(3):
            state, metrics = train_iteration(state)
            out.append({k: float(v) for k, v in metrics.items()})
        return state, out

    state2, metrics2 = run(devices)
    _, metrics1 = run(devices[:1])

    vel = state2.env_state.vel
    try:
        make_train_iteration(PointMassEnv(num_envs=63), cfg, devices=devices)
        error = None
    except ValueError as e:
        error = str(e)
    info = {
        "vel_devices": len(vel.sharding.device_set),
        "vel_shard_shapes": [list(s.data.shape) for s in vel.addressable_shards],
        "obs_shard_shapes": [list(s.data.shape) for s in state2.env_state.obs.addressable_shards],
        "episode_shard_shapes": [list(s.data.shape) for s in state2.episode.ret.addressable_shards],
        "key_replicated": state2.env_state.key.sharding.is_fully_replicated,
        "range_replicated": state2.env_state.target_range.sharding.is_fully_replicated,
        "params_replicated": all(x.sharding.is_fully_replicated for x in jax.tree.leaves(state2.params)),
        "norm_replicated": state2.obs_norm.mean.sharding.is_fully_replicated,
        "error": error,
    }
    print("RESULT" + json.dumps({"m1": metrics1, "m2": metrics2, "info": info}))
    """
)


@pytest.fixture(scope="module")
def result() -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()
    env["JAX_PLATFORMS"] = "cpu"
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    line = next(line for line in proc.stdout.splitlines() if line.startswith("RESULT"))
    return json.loads(line[len("RESULT") :])


def test_env_batch_is_sharded(result: dict) -> None:
    info = result["info"]
    assert info["vel_devices"] == 2
    assert info["vel_shard_shapes"] == [[32], [32]]  # 64 envs split in halves
    assert info["obs_shard_shapes"] == [[32, 3], [32, 3]]
    assert info["episode_shard_shapes"] == [[32], [32]]
    # Non-batched env leaves ([2] PRNG key, [2] target range), params and normalisers stay replicated.
    assert info["key_replicated"] and info["range_replicated"]
    assert info["params_replicated"] and info["norm_replicated"]


def test_bad_env_count_rejected(result: dict) -> None:
    assert result["info"]["error"] is not None and "num_envs=63" in result["info"]["error"]


def test_two_devices_match_one(result: dict) -> None:
    # Same keys give the same actions and minibatches on any device count (partitionable threefry);
    # only the order of cross-device float reductions differs.
    for it, (one, two) in enumerate(zip(result["m1"], result["m2"], strict=True)):
        assert one.keys() == two.keys()
        for key in one:
            np.testing.assert_allclose(
                two[key], one[key], rtol=1e-4, atol=1e-6, err_msg=f"iteration {it} {key}"
            )
