"""How many Newton iterations does a batch's physics really need? (benchmarks/NOTES.md #47, #55)

MJX solves the contacts of a vmapped batch in one while loop, which ends when its slowest env has
converged or at the iteration cap, so every env pays for the slowest. This rolls a policy with training's
commands and resets (its deterministic actions plus N(0, std^2) noise, as a training rollout explores)
and replays each sampled control step under every lower cap. An env's need is the smallest cap whose
step matches the cap's bit for bit (a loop that stopped before the cap stops at the same trip under any
cap above it). Prints, per control step of 4 physics steps, the mean need, the share of envs needing
the cap, and the share of steps whose slowest env needs the cap (such a batch's loop runs to the cap).
`--cap line_search_iterations` asks the same of the line search inside each Newton iteration.

    python benchmarks/solver_trips.py --num-envs 1024 --noise-std 0.3
    python benchmarks/solver_trips.py --num-envs 4096 --actions zero --steps 40 --fresh
    python benchmarks/solver_trips.py --actions zero --noise-std 1 --cap line_search_iterations
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from aerloco.config import ConfigError, apply_overrides
from aerloco.policy import load_policy
from aerloco.rl.ppo import deterministic_action
from aerloco.tasks import TaskConfig, build_env

CAPS = ("solver_iterations", "line_search_iterations")


def needs(
    cfg: TaskConfig,
    policy,
    actions: str,
    noise_std: float,
    steps: int,
    seed: int,
    spread: bool = True,
    field: str = "solver_iterations",
) -> np.ndarray:
    """Iterations each env's control step needs, [steps // 2, N], sampled over the rollout's second half.

    `spread`: episode progress drawn at random, as training starts (some envs time out and reset during
    the rollout); False starts every env fresh, as the throughput benchmark's ceiling does. `field`:
    which of `CAPS` (env.physics) is lowered; the other keeps its configured value."""
    cap = getattr(cfg.env.physics, field)
    envs = [build_env(apply_overrides(cfg, [f"env.physics.{field}={k}"])) for k in range(1, cap + 1)]
    step = [jax.jit(e.step) for e in envs]
    env = envs[-1]
    state = jax.jit(env.reset)(jax.random.PRNGKey(seed))
    if spread:
        state = env.with_random_episode_progress(state, jax.random.PRNGKey(seed + 1))

    @jax.jit
    def act(obs: jax.Array, key: jax.Array) -> jax.Array:
        if actions == "policy":
            mean = deterministic_action(policy.params, policy.obs_norm, obs)
        else:
            mean = jnp.zeros((env.num_envs, env.action_size))
        return mean + noise_std * jax.random.normal(key, mean.shape)

    out = []
    for t in range(steps):
        action = act(state.obs, jax.random.PRNGKey(seed + 2 + t))
        after = step[-1](state, action)
        if t >= steps // 2:
            out.append(replayed_need(step, state, action, after))
        state = after
    return np.stack(out)


def _same(a, b) -> np.ndarray:
    """[N] whether each env's state is bit-identical in `a` and `b`."""
    return np.asarray(jnp.all(a.data.qpos == b.data.qpos, -1) & jnp.all(a.data.qvel == b.data.qvel, -1))


def replayed_need(step: list, state, action: jax.Array, reference) -> np.ndarray:
    """[N] the smallest cap whose step (`step[k - 1]`) reproduces `reference`, the top cap's.

    XLA's CPU backend now and then returns a call of the top cap whose result differs in its last bits
    for most of the batch (NOTES #55): no lower cap matches such a reference, so its envs would read as
    needing the cap. Envs at the cap are therefore replayed against a second call and keep the lower
    reading; a real need of the cap reads the cap in both."""

    def need_against(ref) -> np.ndarray:
        need = np.full(np.shape(ref.data.qpos)[0], len(step))
        for k in range(len(step) - 1, 0, -1):  # from the top: an env matches every cap at or above its need
            need = np.where(_same(step[k - 1](state, action), ref), k, need)
        return need

    need = need_against(reference)
    if (need == len(step)).any():
        need = np.minimum(need, need_against(step[-1](state, action)))
    return need


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="policies/go2-aer-seed", help="its task, physics and networks")
    ap.add_argument("--actions", choices=("policy", "zero"), default="policy", help="the noise's mean")
    ap.add_argument("--noise-std", type=float, default=0.0, help="std of the action noise")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=20, help="control steps; the second half is sampled")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fresh", action="store_true", help="no env resets mid-rollout, as the ceiling's")
    ap.add_argument("--cap", choices=CAPS, default=CAPS[0], help="the loop whose need is measured")
    args = ap.parse_args()
    for name, low in (("steps", 2), ("num_envs", 1), ("noise_std", 0)):
        if getattr(args, name) < low:
            ap.error(f"--{name.replace('_', '-')} must be >= {low}, got {getattr(args, name)}")
    try:
        policy = load_policy(args.policy)
        cfg = apply_overrides(policy.cfg, [*args.set, f"env.num_envs={args.num_envs}"])
    except (OSError, ConfigError) as err:
        ap.error(str(err))
    cap = getattr(cfg.env.physics, args.cap)
    need = needs(cfg, policy, args.actions, args.noise_std, args.steps, args.seed, not args.fresh, args.cap)
    print(
        f"{args.cap}: {args.actions} + N(0, {args.noise_std}^2), {args.num_envs} envs, "
        f"{' '.join(args.set) or 'defaults'}{', fresh' if args.fresh else ''}: "
        f"mean need {need.mean():.2f} of cap {cap}, envs at the cap {(need == cap).mean():.3f}, "
        f"steps whose slowest env is at the cap {(need.max(1) == cap).mean():.2f}, "
        f"need histogram 1..{cap} {np.bincount(need.ravel(), minlength=cap + 1)[1:].tolist()}"
    )


if __name__ == "__main__":
    main()
