"""Training goes on when some envs' physics is corrupted: they are reset and counted in the metrics."""

import dataclasses
import math

import jax
import jax.numpy as jnp

from aerloco.rl import ppo
from aerloco.runner import summarize
from aerloco.tasks import build_env, make_task


def test_corrupted_envs_are_reset_counted_and_training_continues():
    cfg = make_task("go2-aer", "seed")
    cfg = dataclasses.replace(
        cfg,
        env=dataclasses.replace(cfg.env, num_envs=8),
        ppo=dataclasses.replace(
            cfg.ppo, num_steps_per_env=4, num_mini_batches=2, actor_hidden=(32,), critic_hidden=(32,)
        ),
    )
    env = build_env(cfg)
    state = ppo.shard_train_state(ppo.init_train_state(env, cfg.ppo, jax.random.PRNGKey(0)))
    iterate = ppo.make_train_iteration(env, cfg.ppo)
    data = state.env_state.data
    qvel = data.qvel.at[2, 0].set(jnp.nan).at[5, 7].set(1e9)  # one NaN, one diverged env
    state = state._replace(env_state=state.env_state._replace(data=data.replace(qvel=qvel)))
    rows = []
    for _ in range(2):
        state, raw = iterate(state)
        rows.append(summarize(jax.device_get(raw), cfg))
    # Both corrupted envs end their episode on the first step; their resets are counted once each.
    assert rows[0]["nonfinite_resets"] == 2.0 and rows[1]["nonfinite_resets"] == 0.0
    for row in rows:
        assert all(
            math.isfinite(row[k]) for k in ("mean_reward", "value_loss", "surrogate_loss", "action_std")
        )
    assert all(bool(jnp.isfinite(x).all()) for x in jax.tree.leaves(state.params))
