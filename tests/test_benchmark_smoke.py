"""The benchmark's rsl_rl adapter: one adapter step equals the JAX env step, and the runner trains."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("rsl_rl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from rsl_rl.runners import OnPolicyRunner  # noqa: E402

from aerloco.config import apply_overrides  # noqa: E402
from aerloco.tasks import build_env, make_task  # noqa: E402
from rsl_rl_adapter import JaxVecEnv, rsl_rl_mismatches, rsl_rl_train_cfg  # noqa: E402
from throughput import bench_ceiling, card_name, profile_train, result_path  # noqa: E402

# The tiny training config of `aerloco train`'s tests (conftest.TINY_TRAIN): the profiled iteration is
# then the same program as theirs, compiled once for both through the persistent cache.
NUM_ENVS = 8


@pytest.fixture(scope="module")
def task():
    cfg = apply_overrides(
        make_task("go2-aer", "seed"),
        [
            "ppo.num_steps_per_env=4",
            "ppo.num_mini_batches=2",
            "ppo.actor_hidden=[32]",
            "ppo.critic_hidden=[32]",
        ],
    )
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, num_envs=NUM_ENVS))


@pytest.fixture(scope="module")
def env(task):
    return build_env(task)


def test_card_name():
    assert card_name("NVIDIA H100 80GB HBM3") == "h100"
    assert card_name("NVIDIA H200") == "h200"
    assert card_name("cpu") == "cpu"


def test_a_ceiling_only_run_never_overwrites_the_full_result():
    out = Path("benchmarks/results")
    assert result_path(out, "h100", "1a2b3c4", False) == out / "h100-1a2b3c4.json"
    assert result_path(out, "h100", "1a2b3c4", True) == out / "h100-1a2b3c4-ceiling.json"
    variants = ["env.physics.joint_limits=false", "env.physics.foot_solref=[0.02, 1]"]
    assert result_path(out, "h100", "1a2b3c4", True, variants) == (
        out / "h100-1a2b3c4-ceiling-joint_limits-false-foot_solref-0.02-1.json"
    )
    # A full run with a physics variant must not replace the default's file either.
    full_variant = result_path(out, "h100", "1a2b3c4", False, variants[:1])
    assert full_variant == out / "h100-1a2b3c4-joint_limits-false.json"
    # Probes and `--tag` (an XLA_FLAGS variant, say) come after the overrides.
    tagged = result_path(out, "h100", "1a2b3c4", True, variants[:1], ["fixed-solver-loop", "cmdbuf-off"])
    assert tagged == out / "h100-1a2b3c4-ceiling-joint_limits-false-fixed-solver-loop-cmdbuf-off.json"


def test_adapter_step_matches_env_step(env):
    vec = JaxVecEnv(env, jax.random.PRNGKey(1))
    assert (vec.num_envs, vec.num_actions, vec.max_episode_length) == (NUM_ENVS, 12, env.episode_length)
    state = vec.state
    first = vec.get_observations()
    np.testing.assert_array_equal(first["policy"].numpy(), np.asarray(state.obs))
    np.testing.assert_array_equal(first["critic"].numpy(), np.asarray(state.critic_obs))

    actions = torch.linspace(-0.5, 0.5, NUM_ENVS * 12).reshape(NUM_ENVS, 12)
    with torch.inference_mode():  # as OnPolicyRunner steps the env
        obs, rewards, dones, extras = vec.step(actions)
    # The adapter's own jitted step (env.step plus the dones) on the saved state: what crosses to torch
    # must equal it; a separate jax.jit(env.step) would cost CI another ~40 s compile for the same check.
    # The action committed to the device as the adapter's is: an uncommitted one compiles again.
    ref, _ = vec._step(state, jax.device_put(jnp.asarray(actions.numpy()), vec.jax_device))
    assert obs["policy"].shape == (NUM_ENVS, 48) and obs["critic"].shape == (NUM_ENVS, 56)
    np.testing.assert_allclose(obs["policy"].numpy(), np.asarray(ref.obs), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(obs["critic"].numpy(), np.asarray(ref.critic_obs), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(rewards.numpy(), np.asarray(ref.reward), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(dones.numpy(), np.asarray(ref.terminated | ref.time_out))
    np.testing.assert_array_equal(extras["time_outs"].numpy(), np.asarray(ref.time_out))
    np.testing.assert_array_equal(vec.episode_length_buf.numpy(), np.ones(NUM_ENVS))


def test_runner_learns_on_adapter(env, task):
    assert rsl_rl_mismatches(task.ppo) == []
    vec = JaxVecEnv(env, jax.random.PRNGKey(2))
    assert vec.compile() > 0  # the benchmark steps the ahead-of-time compiled step
    runner = OnPolicyRunner(vec, rsl_rl_train_cfg(task.ppo), log_dir=None, device=vec.device)
    assert runner.logger.writer is None
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    torch.manual_seed(0)
    start = torch.randint(0, env.episode_length - 10, (NUM_ENVS,), dtype=torch.int32)
    vec.episode_length_buf = start  # what learn(init_at_random_ep_len=True) does
    runner.learn(num_learning_iterations=1)
    assert runner.logger.writer is None
    after = list(runner.alg.actor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    # Four env steps (ppo.num_steps_per_env) from the set episode lengths (the envs with fewer could
    # only have terminated and restarted).
    steps = vec.episode_length_buf.numpy()
    assert np.all((steps == start.numpy() + 4) | (steps <= 4)) and np.any(steps == start.numpy() + 4)


def test_ceiling_prices_standing_and_moving_apart(env):
    device = jax.devices()[0]
    row = bench_ceiling(env, device, steps=2, repeats=1, seed=0)
    assert row["ceiling_steps_per_s"] > 0 and len(row["ceiling_call_s"]) == 1
    assert row["ceiling_noise_steps_per_s"] > 0 and len(row["ceiling_noise_call_s"]) == 1
    assert row["ceiling_compile_s"] > 0  # one program for both: the action scale is an input


def test_profile_comes_as_one_archive(env, task, tmp_path):
    import tarfile

    row = profile_train(env, task, jax.devices()[0], tmp_path / "cpu-4", seed=0)
    archive = tmp_path / row["profile_archive"]
    with tarfile.open(archive) as tar:
        assert any(name.endswith(".xplane.pb") for name in tar.getnames())
