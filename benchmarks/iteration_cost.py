"""XLA's cost analysis of one training iteration, fused and in its two halves (NOTES #62).

Compiles, without running, `ppo.make_train_iteration` and the throughput benchmark's split
(`throughput.split_halves`: `ppo.collect_batch`, then `ppo.ppo_update`) for `--num-envs` envs on the
default device, and prints each program's flops and bytes accessed as XLA counts them (each loop body
once, so the figures compare programs, not runs).
On 2 CPU cores at 4,096 envs: about a minute.

    python benchmarks/iteration_cost.py --num-envs 4096
"""

from __future__ import annotations

import argparse

import jax

from aerloco.config import apply_overrides
from aerloco.rl import ppo
from aerloco.tasks import build_env, make_task
from throughput import split_halves


def cost(compiled) -> dict[str, float]:
    analysis = compiled.cost_analysis()
    analysis = analysis[0] if isinstance(analysis, list) else analysis
    return {k: analysis.get(k) for k in ("flops", "bytes accessed")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--task", default="go2-aer")
    p.add_argument("--preset", default="seed")
    args = p.parse_args()
    cfg = apply_overrides(make_task(args.task, args.preset), [f"env.num_envs={args.num_envs}"])
    env = build_env(cfg)
    device = jax.devices()[0]
    state = jax.eval_shape(lambda k: ppo.init_train_state(env, cfg.ppo, k), jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(1)
    collect, update = split_halves(env, cfg, device)
    batch = jax.eval_shape(collect, state, key)
    programs = {
        "fused": ppo.make_train_iteration(env, cfg.ppo, devices=[device]).lower(state),
        "collect": collect.lower(state, key),
        "update": update.lower(state, batch, key),
    }
    for name, lowered in programs.items():
        print(name, {k: f"{v:.4g}" for k, v in cost(lowered.compile()).items()}, flush=True)


if __name__ == "__main__":
    main()
