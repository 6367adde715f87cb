"""Our PPO pieces against rsl_rl 5.5.1 (torch, CPU) run on the same weights and the same rollout.

Everything is float32 on both sides; the nets are small so float32 rounding stays far below the 1e-5 bar.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

torch = pytest.importorskip("torch")
rsl_rl = pytest.importorskip("rsl_rl")

from rsl_rl.algorithms import PPO  # noqa: E402
from rsl_rl.models import MLPModel  # noqa: E402
from rsl_rl.modules import EmpiricalNormalization  # noqa: E402
from rsl_rl.storage import RolloutStorage  # noqa: E402
from tensordict import TensorDict  # noqa: E402

from aerloco.rl import networks  # noqa: E402
from aerloco.rl.normalizer import normalize, normalizer_init, normalizer_update  # noqa: E402
from aerloco.rl.ppo import (  # noqa: E402
    PPOBatch,
    PPOConfig,
    bootstrap_time_outs,
    compute_gae,
    make_optimizer,
    normalize_advantages,
    ppo_loss,
    ppo_update_with_permutation,
)

OBS, CRITIC_OBS, ACT = 5, 7, 3
NUM_ENVS, NUM_STEPS = 8, 4
HIDDEN = (16, 8)
TOL = 1e-5


def _t(x: np.ndarray | jax.Array) -> torch.Tensor:
    return torch.tensor(np.array(x, dtype=np.float32))


def _copy_layers(layers: list[dict], mlp: torch.nn.Module) -> None:
    linears = [m for m in mlp if isinstance(m, torch.nn.Linear)]
    assert len(linears) == len(layers)
    with torch.no_grad():
        for linear, layer in zip(linears, layers, strict=True):
            linear.weight.copy_(_t(layer["w"]).T)
            linear.bias.copy_(_t(layer["b"]))


def _td(obs: np.ndarray, critic_obs: np.ndarray) -> TensorDict:
    return TensorDict({"policy": _t(obs), "critic": _t(critic_obs)}, batch_size=[obs.shape[0]])


def _torch_models(params: dict) -> tuple[MLPModel, MLPModel]:
    example = _td(np.zeros((NUM_ENVS, OBS)), np.zeros((NUM_ENVS, CRITIC_OBS)))
    groups = {"actor": ["policy"], "critic": ["critic"]}
    actor = MLPModel(
        example,
        groups,
        "actor",
        ACT,
        hidden_dims=list(HIDDEN),
        activation="elu",
        obs_normalization=True,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar"},
    )
    critic = MLPModel(
        example, groups, "critic", 1, hidden_dims=list(HIDDEN), activation="elu", obs_normalization=True
    )
    _copy_layers(params["actor"], actor.mlp)
    _copy_layers(params["critic"], critic.mlp)
    with torch.no_grad():
        actor.distribution.std_param.copy_(_t(params["std"]))
    return actor, critic


def _our_params() -> dict:
    params = networks.init_params(jax.random.PRNGKey(3), OBS, CRITIC_OBS, ACT, HIDDEN, HIDDEN)
    # Unequal stds so per-dimension sums and the KL are really exercised.
    params["std"] = jnp.array([0.5, 0.8, 1.3], jnp.float32)
    return params


class _Fixture:
    """A rollout fed identically to rsl_rl's PPO (via process_env_step) and kept in numpy for our side."""

    def __init__(self, cfg: PPOConfig, mean_shift: float = 0.15, std_ratio: float = 1.1) -> None:
        rng = np.random.default_rng(0)
        self.cfg = cfg
        self.params = _our_params()
        self.actor, self.critic = _torch_models(self.params)
        storage = RolloutStorage(
            "rl",
            NUM_ENVS,
            NUM_STEPS,
            _td(np.zeros((NUM_ENVS, OBS)), np.zeros((NUM_ENVS, CRITIC_OBS))),
            [ACT],
        )
        self.alg = PPO(
            self.actor,
            self.critic,
            storage,
            num_learning_epochs=cfg.num_learning_epochs,
            num_mini_batches=cfg.num_mini_batches,
            clip_param=cfg.clip_param,
            gamma=cfg.gamma,
            lam=cfg.lam,
            value_loss_coef=cfg.value_loss_coef,
            entropy_coef=cfg.entropy_coef,
            learning_rate=cfg.learning_rate,
            max_grad_norm=cfg.max_grad_norm,
            use_clipped_value_loss=cfg.use_clipped_value_loss,
            schedule=cfg.schedule,
            desired_kl=cfg.desired_kl,
        )
        # Offset, scaled observations so the normalisers are far from identity.
        obs = (rng.normal(size=(NUM_STEPS + 1, NUM_ENVS, OBS)) * [1, 2, 3, 0.5, 4] + [1, -2, 0, 3, 5]).astype(
            np.float32
        )
        critic_obs = (rng.normal(size=(NUM_STEPS + 1, NUM_ENVS, CRITIC_OBS)) * 2.0 - 1.0).astype(np.float32)
        self.obs, self.critic_obs = obs[:-1], critic_obs[:-1]
        self.last_critic_obs = critic_obs[-1]

        # Prime both normalisers with the same earlier data (rsl_rl does this at the end of each update).
        prime_obs = obs.reshape(-1, OBS)[::2] * 0.5
        prime_critic = critic_obs.reshape(-1, CRITIC_OBS)[::3] + 1.0
        self.actor.update_normalization(_td(prime_obs, np.zeros((prime_obs.shape[0], CRITIC_OBS))))
        self.critic.update_normalization(_td(np.zeros((prime_critic.shape[0], OBS)), prime_critic))
        self.obs_norm = normalizer_update(normalizer_init(OBS), jnp.asarray(prime_obs))
        self.critic_norm = normalizer_update(normalizer_init(CRITIC_OBS), jnp.asarray(prime_critic))

        obs_n = normalize(self.obs_norm, jnp.asarray(self.obs))
        critic_n = normalize(self.critic_norm, jnp.asarray(self.critic_obs))
        mean = np.asarray(networks.actor_mean(self.params, obs_n))
        self.values = np.asarray(networks.critic_value(self.params, critic_n))
        self.last_values = np.asarray(
            networks.critic_value(self.params, normalize(self.critic_norm, jnp.asarray(self.last_critic_obs)))
        )
        # The "rollout policy" is a perturbed copy of the current one, as after earlier updates, so the KL
        # that drives the adaptive LR is clearly non-zero (not float noise) from the first minibatch.
        self.old_mean = (mean + mean_shift * rng.normal(size=mean.shape)).astype(np.float32)
        old_std = np.asarray(self.params["std"]) * [std_ratio, 1.0 / std_ratio, 1.0]
        self.old_std = np.broadcast_to(old_std, mean.shape).astype(np.float32)
        self.actions = (self.old_mean + self.old_std * rng.normal(size=mean.shape)).astype(np.float32)
        self.old_log_prob = np.asarray(
            networks.log_prob(
                jnp.asarray(self.old_mean), jnp.asarray(self.old_std), jnp.asarray(self.actions)
            )
        )
        self.rewards = rng.normal(size=(NUM_STEPS, NUM_ENVS)).astype(np.float32)
        self.terminated = rng.random((NUM_STEPS, NUM_ENVS)) < 0.15
        self.time_outs = (rng.random((NUM_STEPS, NUM_ENVS)) < 0.15) & ~self.terminated
        self.dones = self.terminated | self.time_outs
        self._feed_rsl_rl()

    def _feed_rsl_rl(self) -> None:
        alg = self.alg
        for t in range(NUM_STEPS):
            obs_td = _td(self.obs[t], self.critic_obs[t])
            tr = alg.transition
            tr.hidden_states = (None, None)
            tr.observations = obs_td
            tr.actions = _t(self.actions[t])
            with torch.no_grad():
                tr.values = self.critic(obs_td)
            tr.actions_log_prob = _t(self.old_log_prob[t])
            tr.distribution_params = (_t(self.old_mean[t]), _t(self.old_std[t]))
            next_td = _td(self.obs[t], self.critic_obs[t])  # only used by RND / recurrent models
            alg.process_env_step(
                next_td,
                _t(self.rewards[t]),
                torch.as_tensor(self.dones[t]),
                {"time_outs": torch.as_tensor(self.time_outs[t])},
            )
        alg.compute_returns(_td(np.zeros((NUM_ENVS, OBS)), self.last_critic_obs))

    def our_returns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rewards = bootstrap_time_outs(
            jnp.asarray(self.rewards), jnp.asarray(self.values), jnp.asarray(self.time_outs), self.cfg.gamma
        )
        returns, advantages = compute_gae(
            rewards,
            jnp.asarray(self.values),
            jnp.asarray(self.dones),
            jnp.asarray(self.last_values),
            self.cfg.gamma,
            self.cfg.lam,
        )
        return np.asarray(rewards), np.asarray(returns), np.asarray(normalize_advantages(advantages))

    def our_batch(self) -> PPOBatch:
        """Flattened time-major ([T, N] -> t * N + n) exactly as rsl_rl's ``flatten(0, 1)``."""
        _, returns, advantages = self.our_returns()

        def flat(x: np.ndarray) -> jax.Array:
            return jnp.asarray(x).reshape(NUM_STEPS * NUM_ENVS, *x.shape[2:])

        return PPOBatch(
            obs=normalize(self.obs_norm, flat(self.obs)),
            critic_obs=normalize(self.critic_norm, flat(self.critic_obs)),
            actions=flat(self.actions),
            old_log_prob=flat(self.old_log_prob),
            old_mean=flat(self.old_mean),
            old_std=flat(self.old_std),
            advantages=flat(advantages),
            returns=flat(returns),
            old_values=flat(self.values),
        )


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().numpy()


def test_forward_pass_and_gaussian_match() -> None:
    fx = _Fixture(PPOConfig(actor_hidden=HIDDEN, critic_hidden=HIDDEN))
    obs_td = _td(fx.obs[0], fx.critic_obs[0])
    fx.actor(obs_td, stochastic_output=True)
    mean = networks.actor_mean(fx.params, normalize(fx.obs_norm, jnp.asarray(fx.obs[0])))
    np.testing.assert_allclose(mean, _np(fx.actor.output_mean), atol=TOL)
    std = networks.action_std(fx.params)
    np.testing.assert_allclose(np.broadcast_to(std, mean.shape), _np(fx.actor.output_std), atol=TOL)
    actions = jnp.asarray(fx.actions[0])
    np.testing.assert_allclose(
        networks.log_prob(mean, std, actions), _np(fx.actor.get_output_log_prob(_t(actions))), atol=TOL
    )
    np.testing.assert_allclose(networks.entropy(std, (NUM_ENVS,)), _np(fx.actor.output_entropy), atol=TOL)
    kl = networks.kl_divergence(jnp.asarray(fx.old_mean[0]), jnp.asarray(fx.old_std[0]), mean, std)
    torch_kl = fx.actor.get_kl_divergence(
        (_t(fx.old_mean[0]), _t(fx.old_std[0])), fx.actor.output_distribution_params
    )
    np.testing.assert_allclose(kl, _np(torch_kl), atol=TOL)
    np.testing.assert_allclose(fx.values[0], _np(fx.critic(obs_td))[:, 0], atol=TOL)


def test_returns_and_advantages_match_storage() -> None:
    fx = _Fixture(PPOConfig(actor_hidden=HIDDEN, critic_hidden=HIDDEN))
    assert fx.dones.any() and fx.time_outs.any()  # both branches really present in this rollout
    rewards, returns, advantages = fx.our_returns()
    st = fx.alg.storage
    np.testing.assert_allclose(rewards, _np(st.rewards)[..., 0], atol=TOL)
    np.testing.assert_allclose(returns, _np(st.returns)[..., 0], atol=TOL)
    np.testing.assert_allclose(advantages, _np(st.advantages)[..., 0], atol=TOL)


def test_losses_match_single_minibatch() -> None:
    cfg = PPOConfig(num_learning_epochs=1, num_mini_batches=1, actor_hidden=HIDDEN, critic_hidden=HIDDEN)
    fx = _Fixture(cfg)
    loss_dict = fx.alg.update()  # one minibatch = whole batch: losses are those at the initial params
    _, aux = ppo_loss(
        fx.params,
        fx.our_batch(),
        clip_param=cfg.clip_param,
        value_loss_coef=cfg.value_loss_coef,
        entropy_coef=cfg.entropy_coef,
        use_clipped_value_loss=cfg.use_clipped_value_loss,
    )
    assert abs(float(aux["surrogate_loss"]) - loss_dict["surrogate"]) < TOL
    assert abs(float(aux["value_loss"]) - loss_dict["value"]) < TOL
    assert abs(float(aux["entropy"]) - loss_dict["entropy"]) < TOL
    # Guard against a vacuous pass: these are far from zero for this rollout.
    assert abs(loss_dict["value"]) > 0.1 and abs(loss_dict["entropy"]) > 0.1


# KL(rollout || current) at the first minibatch, with stds (0.5, 0.8, 1.3):
#   mean_shift 0.02, std_ratio 1.02 -> ~0.0004 (std part) + ~0.0012 (mean part) < desired_kl / 2: raise;
#   mean_shift 0.3,  std_ratio 1.0  -> ~0.09 * sum(1 / std^2) / 2 ~ 0.28 > 2 * desired_kl = 0.02: lower.
@pytest.mark.parametrize(
    ("max_grad_norm", "mean_shift", "std_ratio", "lr_direction"),
    [(1.0, 0.02, 1.02, +1), (0.05, 0.3, 1.0, -1)],
)
def test_full_update_matches(
    monkeypatch: pytest.MonkeyPatch,
    max_grad_norm: float,
    mean_shift: float,
    std_ratio: float,
    lr_direction: int,
) -> None:
    """2 epochs x 4 minibatches, adaptive LR; max_grad_norm 0.05 makes the per-network clipping bind."""
    cfg = PPOConfig(
        num_learning_epochs=2,
        num_mini_batches=4,
        max_grad_norm=max_grad_norm,
        actor_hidden=HIDDEN,
        critic_hidden=HIDDEN,
    )
    fx = _Fixture(cfg, mean_shift=mean_shift, std_ratio=std_ratio)
    num_samples = NUM_ENVS * NUM_STEPS
    permutation = np.random.default_rng(1).permutation(num_samples)
    monkeypatch.setattr(torch, "randperm", lambda n, **_: torch.as_tensor(permutation[:n]))
    loss_dict = fx.alg.update()

    params, _, lr, losses = ppo_update_with_permutation(
        fx.params,
        make_optimizer(cfg).init(fx.params),
        jnp.asarray(cfg.learning_rate, jnp.float32),
        fx.our_batch(),
        jnp.asarray(permutation),
        cfg,
    )
    assert float(lr) == pytest.approx(fx.alg.learning_rate, rel=1e-5)
    assert np.sign(fx.alg.learning_rate - cfg.learning_rate) == lr_direction  # the schedule really moved
    for ours, theirs in (("surrogate_loss", "surrogate"), ("value_loss", "value"), ("entropy", "entropy")):
        assert abs(float(losses[ours]) - loss_dict[theirs]) < TOL, ours
    _assert_params_match(params, fx.actor, fx.critic)

    # rsl_rl updates its normalisers with all raw rollout observations after the epochs.
    obs_norm = normalizer_update(fx.obs_norm, jnp.asarray(fx.obs.reshape(-1, OBS)))
    critic_norm = normalizer_update(fx.critic_norm, jnp.asarray(fx.critic_obs.reshape(-1, CRITIC_OBS)))
    np.testing.assert_allclose(obs_norm.mean, _np(fx.actor.obs_normalizer.mean), rtol=TOL, atol=TOL)
    np.testing.assert_allclose(np.sqrt(obs_norm.var), _np(fx.actor.obs_normalizer.std), rtol=TOL, atol=TOL)
    np.testing.assert_allclose(critic_norm.mean, _np(fx.critic.obs_normalizer.mean), rtol=TOL, atol=TOL)
    assert float(obs_norm.count) == int(fx.actor.obs_normalizer.count)


def _assert_params_match(params: dict, actor: MLPModel, critic: MLPModel) -> None:
    for layers, mlp in ((params["actor"], actor.mlp), (params["critic"], critic.mlp)):
        linears = [m for m in mlp if isinstance(m, torch.nn.Linear)]
        for layer, linear in zip(layers, linears, strict=True):
            np.testing.assert_allclose(layer["w"], _np(linear.weight).T, atol=TOL)
            np.testing.assert_allclose(layer["b"], _np(linear.bias), atol=TOL)
    np.testing.assert_allclose(params["std"], _np(actor.distribution.std_param), atol=TOL)


def test_params_moved_in_update(monkeypatch: pytest.MonkeyPatch) -> None:
    """The param comparison above is only meaningful if an update moves params by much more than TOL."""
    cfg = PPOConfig(num_learning_epochs=2, num_mini_batches=4, actor_hidden=HIDDEN, critic_hidden=HIDDEN)
    fx = _Fixture(cfg)
    params, _, _, _ = ppo_update_with_permutation(
        fx.params,
        make_optimizer(cfg).init(fx.params),
        jnp.asarray(cfg.learning_rate, jnp.float32),
        fx.our_batch(),
        jnp.arange(NUM_ENVS * NUM_STEPS),
        cfg,
    )
    moved = max(
        float(jnp.max(jnp.abs(a - b)))
        for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(fx.params), strict=True)
    )
    assert moved > 100 * TOL


def test_normalizer_matches_empirical_normalization() -> None:
    rng = np.random.default_rng(7)
    theirs = EmpiricalNormalization(4)
    ours = normalizer_init(4)
    for size, scale, offset in ((50, 2.0, 3.0), (13, 0.5, -1.0), (200, 5.0, 0.0)):
        x = (rng.normal(size=(size, 4)) * scale + offset).astype(np.float32)
        theirs.update(_t(x))
        ours = normalizer_update(ours, jnp.asarray(x))
    np.testing.assert_allclose(ours.mean, _np(theirs.mean), rtol=TOL, atol=TOL)
    np.testing.assert_allclose(np.sqrt(ours.var), _np(theirs.std), rtol=TOL, atol=TOL)
    assert float(ours.count) == int(theirs.count) == 263
    probe = rng.normal(size=(6, 4)).astype(np.float32) * 3.0
    np.testing.assert_allclose(
        normalize(ours, jnp.asarray(probe)), _np(theirs(_t(probe))), rtol=TOL, atol=TOL
    )
