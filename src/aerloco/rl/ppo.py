"""PPO with rsl_rl 5.5.1 semantics, as pure JAX functions; one jitted call runs a whole training iteration.

Semantics matched (see ``tests/test_rl_reference.py``):

* rollout: actions ~ N(mean, std) unsquashed; time-outs bootstrapped by adding ``gamma * V(s_t) * time_out``
  to the reward (``V`` of the state the action was taken in, as rsl_rl does); ``done = terminated | time_out``
  cuts the GAE bootstrap.
* advantages normalised over the whole rollout with the unbiased std (+1e-8) unless
  ``normalize_advantage_per_mini_batch``.
* one random permutation of the batch per update, reused by every epoch (rsl_rl draws ``randperm`` once).
* adaptive LR per minibatch from the mean KL(rollout policy || current policy), applied before that
  minibatch's step; torch-style grad-norm clipping applied separately to the actor (incl. std) and the critic.
* observation normalisers frozen during the rollout and update, then updated once with all raw rollout
  observations ``[T * N, D]`` at the end of the iteration.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from aerloco.rl import sharding
from aerloco.rl.env_protocol import VecEnv
from aerloco.rl.networks import (
    Params,
    action_std,
    actor_mean,
    critic_value,
    entropy,
    init_params,
    kl_divergence,
    log_prob,
)
from aerloco.rl.normalizer import NormalizerState, normalize, normalizer_init, normalizer_update


@dataclass(kw_only=True, frozen=True)
class PPOConfig:
    """Defaults reproduce the rsl_rl PPO config the project starts from."""

    num_steps_per_env: int = 24  # rollout length T, env steps per env per iteration
    num_learning_epochs: int = 5  # passes over the rollout per iteration
    num_mini_batches: int = 4  # minibatches per epoch; batch T * N must divide evenly
    learning_rate: float = 1e-3  # initial Adam step size
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    desired_kl: float = 0.01  # target mean KL(rollout || current policy) per minibatch, nats
    lr_adapt_factor: float = 1.5  # lr is divided/multiplied by this when KL is above 2x / below 0.5x target
    min_learning_rate: float = 1e-5
    max_learning_rate: float = 1e-2
    clip_param: float = 0.2  # PPO ratio clip, also the value-clip range (in value units)
    entropy_coef: float = 0.01
    value_loss_coef: float = 1.0
    use_clipped_value_loss: bool = True
    normalize_advantage_per_mini_batch: bool = False  # rsl_rl default: normalise over the whole rollout
    gamma: float = 0.99  # discount per env step
    lam: float = 0.95  # GAE lambda
    max_grad_norm: float = 1.0  # L2 bound, applied separately to actor (incl. std) and critic gradients
    actor_hidden: tuple[int, ...] = (512, 256, 128)
    critic_hidden: tuple[int, ...] = (512, 256, 128)
    init_noise_std: float = 1.0  # initial action std, in action units
    empirical_normalization: bool = True  # running mean/std normalisation of policy and critic obs

    def __post_init__(self) -> None:
        if self.schedule not in ("adaptive", "fixed"):
            raise ValueError(f"schedule must be 'adaptive' or 'fixed', got {self.schedule!r}")
        for name, ok, allowed in _PPO_BOUNDS:
            if not ok(getattr(self, name)):
                raise ValueError(f"{name} must be {allowed}, got {getattr(self, name)}")
        for name in ("actor_hidden", "critic_hidden"):
            if not all(width >= 1 for width in getattr(self, name)):
                raise ValueError(f"{name} widths must be >= 1, got {list(getattr(self, name))}")
        if not self.min_learning_rate <= self.max_learning_rate:
            lo, hi = self.min_learning_rate, self.max_learning_rate
            raise ValueError(f"min_learning_rate {lo} must be <= max_learning_rate {hi}")


# (field, test, what is allowed): values the update would take without an error and learn nothing from,
# or fail on deep inside the jitted iteration.
_PPO_BOUNDS = (
    *(
        (n, lambda v: v >= 1, ">= 1")
        for n in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches")
    ),
    *(
        (n, lambda v: v > 0, "> 0")
        for n in ("learning_rate", "min_learning_rate", "desired_kl", "clip_param", "max_grad_norm")
    ),
    ("init_noise_std", lambda v: v > 0, "> 0"),
    ("lr_adapt_factor", lambda v: v > 1, "> 1"),
    ("entropy_coef", lambda v: v >= 0, ">= 0"),
    ("value_loss_coef", lambda v: v >= 0, ">= 0"),
    ("gamma", lambda v: 0 < v <= 1, "in (0, 1]"),
    ("lam", lambda v: 0 <= v <= 1, "in [0, 1]"),
)


class PPOBatch(NamedTuple):
    """One flat batch of transitions, every field ``[B, ...]``; observations already normalised."""

    obs: jax.Array  # [B, obs_size]
    critic_obs: jax.Array  # [B, critic_obs_size]
    actions: jax.Array  # [B, A]
    old_log_prob: jax.Array  # [B]
    old_mean: jax.Array  # [B, A]
    old_std: jax.Array  # [B, A]
    advantages: jax.Array  # [B]
    returns: jax.Array  # [B]
    old_values: jax.Array  # [B]


class EpisodeStats(NamedTuple):
    """Running sums of each env's episode in progress, every field ``[N]``."""

    ret: jax.Array  # sum of raw env reward (no time-out bootstrap)
    length: jax.Array  # env steps so far, float32 so it sums without casts
    metrics: dict[str, jax.Array]  # per-key sums of ``env_state.metrics``


class TrainState(NamedTuple):
    """Everything that changes between iterations; a pytree.

    ``learning_rate`` is the source of truth for the adaptive LR; it is written into ``opt_state``'s injected
    hyperparameter before every step. A normaliser is ``None`` when ``empirical_normalization`` is off.
    """

    params: Params
    opt_state: optax.OptState
    obs_norm: NormalizerState | None
    critic_obs_norm: NormalizerState | None
    env_state: Any
    episode: EpisodeStats
    key: jax.Array
    learning_rate: jax.Array  # [] float32
    iteration: jax.Array  # [] int32, completed iterations


# --------------------------------------------------------------------------------------------- returns


def compute_gae(
    rewards: jax.Array,
    values: jax.Array,
    dones: jax.Array,
    last_values: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimation as rsl_rl's ``compute_returns``.

    Args:
        rewards: [T, N], already including the time-out bootstrap term.
        values: [T, N], V(s_t).
        dones: [T, N], episode ended at step t (cuts the bootstrap from s_{t+1}).
        last_values: [N], V(s_T) of the state after the rollout.

    Returns:
        (returns, advantages), both [T, N]; advantages are ``returns - values`` (not normalised).
    """
    not_done = 1.0 - dones.astype(values.dtype)
    next_values = jnp.concatenate([values[1:], last_values[None]], axis=0)
    deltas = rewards + not_done * gamma * next_values - values

    def backward(next_advantage: jax.Array, step: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        delta, step_not_done = step
        advantage = delta + step_not_done * gamma * lam * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(last_values), (deltas, not_done), reverse=True)
    returns = advantages + values
    return returns, returns - values


def bootstrap_time_outs(
    rewards: jax.Array, values: jax.Array, time_outs: jax.Array, gamma: float
) -> jax.Array:
    """rsl_rl's time-out handling: ``r + gamma * V(s_t) * time_out``. All [...] of the same shape."""
    return rewards + gamma * values * time_outs.astype(values.dtype)


def normalize_advantages(advantages: jax.Array) -> jax.Array:
    """Zero mean, unit (unbiased, as ``torch.std``) std over all elements."""
    return (advantages - jnp.mean(advantages)) / (jnp.std(advantages, ddof=1) + 1e-8)


# --------------------------------------------------------------------------------------------- loss


def ppo_loss(
    params: Params,
    batch: PPOBatch,
    clip_param: float,
    value_loss_coef: float,
    entropy_coef: float,
    use_clipped_value_loss: bool,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Clipped-surrogate PPO loss on a batch ``[B, ...]``.

    Returns:
        (loss, aux) with aux scalars ``surrogate_loss``, ``value_loss``, ``entropy`` (batch mean) and ``kl``
        (batch mean of KL(old || current)).
    """
    mean = actor_mean(params, batch.obs)
    std = action_std(params)
    values = critic_value(params, batch.critic_obs)

    ratio = jnp.exp(log_prob(mean, std, batch.actions) - batch.old_log_prob)
    clipped_ratio = jnp.clip(ratio, 1.0 - clip_param, 1.0 + clip_param)
    surrogate_loss = jnp.mean(jnp.maximum(-batch.advantages * ratio, -batch.advantages * clipped_ratio))

    if use_clipped_value_loss:
        clipped_values = batch.old_values + jnp.clip(values - batch.old_values, -clip_param, clip_param)
        value_loss = jnp.mean(
            jnp.maximum((values - batch.returns) ** 2, (clipped_values - batch.returns) ** 2)
        )
    else:
        value_loss = jnp.mean((batch.returns - values) ** 2)

    mean_entropy = jnp.mean(entropy(std, batch.old_log_prob.shape))
    loss = surrogate_loss + value_loss_coef * value_loss - entropy_coef * mean_entropy
    kl = jnp.mean(kl_divergence(batch.old_mean, batch.old_std, mean, std))
    aux = {"surrogate_loss": surrogate_loss, "value_loss": value_loss, "entropy": mean_entropy, "kl": kl}
    return loss, aux


# --------------------------------------------------------------------------------------------- update


def make_optimizer(cfg: PPOConfig) -> optax.GradientTransformation:
    """Adam (torch defaults match optax's) with the LR as an injected, state-held hyperparameter."""
    return optax.inject_hyperparams(optax.adam)(learning_rate=cfg.learning_rate)


def set_learning_rate(opt_state: Any, learning_rate: jax.Array) -> Any:
    """Copy of ``opt_state`` whose injected ``learning_rate`` is replaced."""
    return opt_state._replace(hyperparams={**opt_state.hyperparams, "learning_rate": learning_rate})


def adapt_learning_rate(learning_rate: jax.Array, kl: jax.Array, cfg: PPOConfig) -> jax.Array:
    """rsl_rl's KL-adaptive rule; identity for the fixed schedule."""
    if cfg.schedule != "adaptive":
        return learning_rate
    lowered = jnp.maximum(cfg.min_learning_rate, learning_rate / cfg.lr_adapt_factor)
    raised = jnp.minimum(cfg.max_learning_rate, learning_rate * cfg.lr_adapt_factor)
    too_far = kl > 2.0 * cfg.desired_kl
    too_close = (kl < 0.5 * cfg.desired_kl) & (kl > 0.0)
    return jnp.where(too_far, lowered, jnp.where(too_close, raised, learning_rate))


def _clip_like_torch(tree: Any, max_norm: float) -> Any:
    # torch.nn.utils.clip_grad_norm_ always scales by min(max_norm / (norm + 1e-6), 1).
    scale = jnp.minimum(max_norm / (optax.tree.norm(tree) + 1e-6), 1.0)
    return jax.tree.map(lambda g: g * scale, tree)


def clip_grads_per_network(grads: Params, max_norm: float) -> Params:
    """rsl_rl clips the actor module (MLP + std) and the critic module with separate global norms."""
    actor = _clip_like_torch({"actor": grads["actor"], "std": grads["std"]}, max_norm)
    return {
        "actor": actor["actor"],
        "std": actor["std"],
        "critic": _clip_like_torch(grads["critic"], max_norm),
    }


def _minibatch_step(
    carry: tuple[Params, Any, jax.Array], minibatch: PPOBatch, cfg: PPOConfig
) -> tuple[tuple[Params, Any, jax.Array], dict[str, jax.Array]]:
    params, opt_state, learning_rate = carry
    if cfg.normalize_advantage_per_mini_batch:
        minibatch = minibatch._replace(advantages=normalize_advantages(minibatch.advantages))
    loss_fn = partial(
        ppo_loss,
        clip_param=cfg.clip_param,
        value_loss_coef=cfg.value_loss_coef,
        entropy_coef=cfg.entropy_coef,
        use_clipped_value_loss=cfg.use_clipped_value_loss,
    )
    (_, aux), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, minibatch)
    # The KL comes from the pre-step params, so adapting here equals rsl_rl's "adapt, then step".
    learning_rate = adapt_learning_rate(learning_rate, aux["kl"], cfg)
    grads = clip_grads_per_network(grads, cfg.max_grad_norm)
    updates, opt_state = make_optimizer(cfg).update(
        grads, set_learning_rate(opt_state, learning_rate), params
    )
    return (optax.apply_updates(params, updates), opt_state, learning_rate), aux


def ppo_update_with_permutation(
    params: Params,
    opt_state: Any,
    learning_rate: jax.Array,
    batch: PPOBatch,
    permutation: jax.Array,
    cfg: PPOConfig,
    mesh: Mesh | None = None,
) -> tuple[Params, Any, jax.Array, dict[str, jax.Array]]:
    """Epochs x minibatches of PPO steps; minibatch i of every epoch is ``permutation[i*b:(i+1)*b]``.

    Args:
        batch: flat transitions ``[B, ...]``.
        permutation: [B] int, a permutation of ``arange(B)``.
        mesh: if given, each minibatch is kept sharded over the env axis of ``mesh``.

    Returns:
        (params, opt_state, learning_rate, losses) with losses the means over all epochs x minibatches.
    """
    num_samples = batch.obs.shape[0]
    check_minibatch_divisible(num_samples, cfg.num_mini_batches)
    minibatch_size = num_samples // cfg.num_mini_batches
    shuffled = jax.tree.map(
        lambda x: x[permutation].reshape(cfg.num_mini_batches, minibatch_size, *x.shape[1:]), batch
    )
    if mesh is not None and minibatch_size % mesh.size == 0:
        shuffled = sharding.constrain(
            shuffled, mesh, jax.tree.map(lambda _: PartitionSpec(None, sharding.ENV_AXIS), shuffled)
        )

    def epoch(carry: tuple[Params, Any, jax.Array], _: None) -> tuple[tuple[Params, Any, jax.Array], Any]:
        return jax.lax.scan(partial(_minibatch_step, cfg=cfg), carry, shuffled)

    (params, opt_state, learning_rate), aux = jax.lax.scan(
        epoch, (params, opt_state, learning_rate), None, length=cfg.num_learning_epochs
    )
    return params, opt_state, learning_rate, jax.tree.map(jnp.mean, aux)


def ppo_update(
    params: Params,
    opt_state: Any,
    learning_rate: jax.Array,
    batch: PPOBatch,
    key: jax.Array,
    cfg: PPOConfig,
    mesh: Mesh | None = None,
) -> tuple[Params, Any, jax.Array, dict[str, jax.Array]]:
    """``ppo_update_with_permutation`` with one random permutation drawn from ``key``."""
    permutation = jax.random.permutation(key, batch.obs.shape[0])
    return ppo_update_with_permutation(params, opt_state, learning_rate, batch, permutation, cfg, mesh)


# --------------------------------------------------------------------------------------------- rollout


class Rollout(NamedTuple):
    """Stacked rollout, every field ``[T, N, ...]``; observations raw (un-normalised)."""

    obs: jax.Array  # [T, N, obs_size]
    critic_obs: jax.Array  # [T, N, critic_obs_size]
    actions: jax.Array  # [T, N, A]
    rewards: jax.Array  # [T, N], with time-out bootstrap
    dones: jax.Array  # [T, N] bool
    values: jax.Array  # [T, N]
    log_probs: jax.Array  # [T, N]
    means: jax.Array  # [T, N, A]


class _RolloutSums(NamedTuple):
    """Per-env sums accumulated over one rollout, every field ``[N]``; reduced over envs only at the end
    so the scan carries no cross-device reductions."""

    finished_count: jax.Array  # episodes that ended during the rollout
    finished_return: jax.Array  # summed returns of those episodes
    finished_length: jax.Array  # summed lengths of those episodes, env steps
    finished_metrics: dict[str, jax.Array]  # summed per-episode metric sums of those episodes
    reward: jax.Array  # raw env reward summed over every rollout step
    step_metrics: dict[str, jax.Array]  # each env metric summed over every rollout step


def _maybe_normalize(state: NormalizerState | None, x: jax.Array) -> jax.Array:
    return x if state is None else normalize(state, x)


def _track_episodes(
    episode: EpisodeStats, sums: _RolloutSums, env_state: Any
) -> tuple[EpisodeStats, _RolloutSums]:
    """Add this step to the running episode sums; move the sums of episodes that just ended into ``sums``.

    The finishing step's reward and metrics belong to the episode that ended (the env reports them with the
    post-reset observation).
    """
    reward = env_state.reward.astype(jnp.float32)
    done = (env_state.terminated | env_state.time_out).astype(jnp.float32)
    ret = episode.ret + reward
    length = episode.length + 1.0
    metrics = {k: episode.metrics[k] + v.astype(jnp.float32) for k, v in env_state.metrics.items()}
    sums = _RolloutSums(
        finished_count=sums.finished_count + done,
        finished_return=sums.finished_return + done * ret,
        finished_length=sums.finished_length + done * length,
        finished_metrics={k: sums.finished_metrics[k] + done * v for k, v in metrics.items()},
        reward=sums.reward + reward,
        step_metrics={k: sums.step_metrics[k] + v.astype(jnp.float32) for k, v in env_state.metrics.items()},
    )
    keep = 1.0 - done
    episode = EpisodeStats(
        ret=ret * keep, length=length * keep, metrics={k: v * keep for k, v in metrics.items()}
    )
    return episode, sums


def _rollout(
    env: VecEnv, cfg: PPOConfig, state: TrainState, key: jax.Array
) -> tuple[Any, EpisodeStats, Rollout, _RolloutSums]:
    """``num_steps_per_env`` env steps with the current (frozen) policy and normalisers."""
    params = state.params
    std = action_std(params)

    def step(
        carry: tuple[Any, EpisodeStats, _RolloutSums], step_key: jax.Array
    ) -> tuple[tuple[Any, EpisodeStats, _RolloutSums], Rollout]:
        env_state, episode, sums = carry
        mean = actor_mean(params, _maybe_normalize(state.obs_norm, env_state.obs))
        value = critic_value(params, _maybe_normalize(state.critic_obs_norm, env_state.critic_obs))
        action = mean + std * jax.random.normal(step_key, mean.shape, mean.dtype)
        next_state = env.step(env_state, action)
        episode, sums = _track_episodes(episode, sums, next_state)
        transition = Rollout(
            obs=env_state.obs,
            critic_obs=env_state.critic_obs,
            actions=action,
            rewards=bootstrap_time_outs(next_state.reward, value, next_state.time_out, cfg.gamma),
            dones=next_state.terminated | next_state.time_out,
            values=value,
            log_probs=log_prob(mean, std, action),
            means=mean,
        )
        return (next_state, episode, sums), transition

    zeros = jnp.zeros_like(state.episode.ret)
    per_metric = {k: zeros for k in state.episode.metrics}
    sums = _RolloutSums(zeros, zeros, zeros, per_metric, zeros, per_metric)
    step_keys = jax.random.split(key, cfg.num_steps_per_env)
    (env_state, episode, sums), rollout = jax.lax.scan(
        step, (state.env_state, state.episode, sums), step_keys
    )
    return env_state, episode, rollout, sums


def _env_major(x: jax.Array) -> jax.Array:
    """[T, N, ...] -> [N * T, ...]; env-major so each device's envs stay a contiguous block."""
    return jnp.swapaxes(x, 0, 1).reshape(-1, *x.shape[2:])


def _make_batch(state: TrainState, rollout: Rollout, last_values: jax.Array, cfg: PPOConfig) -> PPOBatch:
    returns, advantages = compute_gae(
        rollout.rewards, rollout.values, rollout.dones, last_values, cfg.gamma, cfg.lam
    )
    if not cfg.normalize_advantage_per_mini_batch:
        advantages = normalize_advantages(advantages)
    std = action_std(state.params)
    return PPOBatch(
        obs=_maybe_normalize(state.obs_norm, _env_major(rollout.obs)),
        critic_obs=_maybe_normalize(state.critic_obs_norm, _env_major(rollout.critic_obs)),
        actions=_env_major(rollout.actions),
        old_log_prob=_env_major(rollout.log_probs),
        old_mean=_env_major(rollout.means),
        old_std=jnp.broadcast_to(std, _env_major(rollout.means).shape),
        advantages=_env_major(advantages),
        returns=_env_major(returns),
        old_values=_env_major(rollout.values),
    )


def _iteration_metrics(
    sums: _RolloutSums,
    losses: dict[str, jax.Array],
    params: Params,
    learning_rate: jax.Array,
    num_steps: int,
) -> dict[str, jax.Array]:
    num_episodes = jnp.sum(sums.finished_count)
    return_sum = jnp.sum(sums.finished_return)
    length_sum = jnp.sum(sums.finished_length)
    # NaN (not 0) when no episode finished, so a plot never shows a fake value; use the sums for windows.
    per_episode = jnp.where(num_episodes > 0, 1.0 / jnp.maximum(num_episodes, 1.0), jnp.nan)
    metrics = {
        "mean_reward": jnp.sum(sums.reward) / (num_steps * sums.reward.shape[0]),
        **losses,
        "action_std": jnp.mean(action_std(params)),
        "learning_rate": learning_rate,
        "num_episodes": num_episodes,
        "episode_return_sum": return_sum,
        "episode_length_sum": length_sum,
        "mean_episode_return": return_sum * per_episode,
        "mean_episode_length": length_sum * per_episode,
    }
    metrics.update({f"episode/{k}": jnp.sum(v) for k, v in sums.finished_metrics.items()})
    # Means over every rollout step: defined from the first iteration, unlike the episode statistics.
    steps = num_steps * sums.reward.shape[0]
    metrics.update({f"rollout/{k}": jnp.sum(v) / steps for k, v in sums.step_metrics.items()})
    return metrics


# --------------------------------------------------------------------------------------------- train state


def check_minibatch_divisible(num_samples: int, num_mini_batches: int) -> None:
    if num_samples % num_mini_batches != 0:
        raise ValueError(
            f"batch size {num_samples} (num_envs * num_steps_per_env) must be divisible by "
            f"num_mini_batches={num_mini_batches}."
        )


def validate_config(num_envs: int, cfg: PPOConfig, num_devices: int) -> None:
    """Raise ``ValueError`` naming the values if the env batch cannot be split evenly."""
    sharding.check_divisible(num_envs, num_devices)
    check_minibatch_divisible(num_envs * cfg.num_steps_per_env, cfg.num_mini_batches)


def init_train_state(env: VecEnv, cfg: PPOConfig, key: jax.Array) -> TrainState:
    """Fresh params, optimiser, normalisers and env state (unsharded; see ``shard_train_state``)."""
    validate_config(env.num_envs, cfg, 1)
    param_key, env_key, train_key = jax.random.split(key, 3)
    params = init_params(
        param_key,
        env.obs_size,
        env.critic_obs_size,
        env.action_size,
        cfg.actor_hidden,
        cfg.critic_hidden,
        cfg.init_noise_std,
    )
    env_state = env.reset(env_key)
    zeros = jnp.zeros((env.num_envs,), jnp.float32)
    norms = (normalizer_init(env.obs_size), normalizer_init(env.critic_obs_size))
    obs_norm, critic_obs_norm = norms if cfg.empirical_normalization else (None, None)
    state = TrainState(
        params=params,
        opt_state=make_optimizer(cfg).init(params),
        obs_norm=obs_norm,
        critic_obs_norm=critic_obs_norm,
        env_state=env_state,
        episode=EpisodeStats(ret=zeros, length=zeros, metrics={k: zeros for k in env_state.metrics}),
        key=train_key,
        learning_rate=jnp.asarray(cfg.learning_rate, jnp.float32),
        iteration=jnp.zeros((), jnp.int32),
    )
    return unalias(state)


def unalias(tree: Any) -> Any:
    """Copy every leaf that is the same array object as an earlier leaf.

    Buffer donation rejects a buffer passed twice, which happens whenever an env's ``reset`` reuses one zeros
    array for several fields (``reward``, ``metrics``, ...).
    """
    seen: set[int] = set()

    def fresh(x: Any) -> Any:
        if id(x) in seen:
            return jnp.array(x, copy=True)
        seen.add(id(x))
        return x

    return jax.tree.map(fresh, tree)


def train_state_specs(state: TrainState, env_state_spec: Any | None = None) -> TrainState:
    """``PartitionSpec`` per leaf: env state by the rule in ``aerloco.rl.sharding`` (or ``env_state_spec``),
    episode sums sharded, everything else (params, optimiser, normalisers, key, counters) replicated."""
    num_envs = state.episode.ret.shape[0]
    replicated = sharding.replicated_specs(state)
    return replicated._replace(
        env_state=sharding.batch_specs(state.env_state, num_envs)
        if env_state_spec is None
        else env_state_spec,
        episode=jax.tree.map(lambda _: sharding.ENV_SHARDED, state.episode),
    )


def shard_train_state(
    state: TrainState, devices: Sequence[jax.Device] | None = None, env_state_spec: Any | None = None
) -> TrainState:
    """Place ``state`` on ``devices`` (default all): env batch split on its leading axis, rest replicated."""
    mesh = sharding.env_mesh(devices)
    sharding.check_divisible(state.episode.ret.shape[0], mesh.size)
    # device_put passes through arrays already in place, so aliased leaves would stay aliased.
    state = unalias(state)
    return jax.device_put(state, sharding.to_shardings(mesh, train_state_specs(state, env_state_spec)))


def collect_batch(
    env: VecEnv, cfg: PPOConfig, state: TrainState, key: jax.Array, mesh: Mesh
) -> tuple[Any, EpisodeStats, Rollout, dict[str, jax.Array], PPOBatch]:
    """The first half of an iteration: rollout of ``num_steps_per_env`` steps, then GAE into a flat batch.

    Returns (env_state, episode, rollout, sums, batch); the update (``ppo_update``) is the second half.
    Public so that the benchmark can time the halves apart.
    """
    env_state, episode, rollout, sums = _rollout(env, cfg, state, key)
    last_values = critic_value(state.params, _maybe_normalize(state.critic_obs_norm, env_state.critic_obs))
    batch = _make_batch(state, rollout, last_values, cfg)
    batch = sharding.constrain(batch, mesh, jax.tree.map(lambda _: sharding.ENV_SHARDED, batch))
    return env_state, episode, rollout, sums, batch


def make_train_iteration(
    env: VecEnv,
    cfg: PPOConfig,
    devices: Sequence[jax.Device] | None = None,
    env_state_spec: Any | None = None,
) -> Callable[[TrainState], tuple[TrainState, dict[str, jax.Array]]]:
    """Jitted ``(TrainState) -> (TrainState, metrics)``: rollout + GAE + PPO update + normaliser update.

    The input state is donated (do not reuse it). ``devices``/``env_state_spec`` must match those given to
    ``shard_train_state`` (defaults: all of ``jax.devices()``, the default rule in ``aerloco.rl.sharding``).
    An unsharded state also works (the output comes back sharded) at the cost of one extra compilation.

    ``metrics`` is a flat dict of scalar arrays for this iteration:
        ``mean_reward``: raw env reward per env step (no time-out bootstrap), averaged over T x N;
        ``surrogate_loss``, ``value_loss``, ``entropy``, ``kl``: means over the epochs x minibatches;
        ``action_std``: mean policy std after the update; ``learning_rate``: LR after the update;
        ``num_episodes``: episodes that ended during the rollout (terminated or timed out);
        ``episode_return_sum`` / ``episode_length_sum``: summed raw returns / lengths (env steps) of those;
        ``episode/<key>``: for each key of ``env_state.metrics``, the per-episode sums added over those
        episodes (divide by ``num_episodes`` for a per-episode mean, over any window of iterations);
        ``mean_episode_return`` / ``mean_episode_length``: the sums / ``num_episodes``, NaN if none ended.
    """
    mesh = sharding.env_mesh(devices)
    validate_config(env.num_envs, cfg, mesh.size)

    def train_iteration(state: TrainState) -> tuple[TrainState, dict[str, jax.Array]]:
        key, rollout_key, perm_key = jax.random.split(state.key, 3)
        env_state, episode, rollout, sums, batch = collect_batch(env, cfg, state, rollout_key, mesh)
        params, opt_state, learning_rate, losses = ppo_update(
            state.params, state.opt_state, state.learning_rate, batch, perm_key, cfg, mesh
        )
        new_state = TrainState(
            params=params,
            opt_state=opt_state,
            obs_norm=_maybe_update(state.obs_norm, rollout.obs),
            critic_obs_norm=_maybe_update(state.critic_obs_norm, rollout.critic_obs),
            env_state=env_state,
            episode=episode,
            key=key,
            learning_rate=learning_rate,
            iteration=state.iteration + 1,
        )
        new_state = sharding.constrain(new_state, mesh, train_state_specs(new_state, env_state_spec))
        metrics = _iteration_metrics(sums, losses, params, learning_rate, cfg.num_steps_per_env)
        return new_state, metrics

    # Explicit output shardings: with_sharding_constraint alone let XLA return the metric sums replicated,
    # so the second call saw new input shardings and compiled the whole iteration again.
    abstract = jax.eval_shape(lambda k: init_train_state(env, cfg, k), jax.random.PRNGKey(0))
    state_shardings = sharding.to_shardings(mesh, train_state_specs(abstract, env_state_spec))
    replicated = NamedSharding(mesh, sharding.REPLICATED)
    return jax.jit(train_iteration, donate_argnums=0, out_shardings=(state_shardings, replicated))


def _maybe_update(state: NormalizerState | None, raw_obs: jax.Array) -> NormalizerState | None:
    """rsl_rl updates once per iteration with all raw rollout observations [T * N, D]."""
    return None if state is None else normalizer_update(state, raw_obs.reshape(-1, raw_obs.shape[-1]))


def deterministic_action(params: Params, obs_norm: NormalizerState | None, obs: jax.Array) -> jax.Array:
    """Deployment policy: action mean of raw ``obs`` [..., obs_size] -> [..., A]."""
    return actor_mean(params, _maybe_normalize(obs_norm, obs))
