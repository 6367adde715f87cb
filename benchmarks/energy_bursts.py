"""How bursty is the power a policy's energy term charges? (benchmarks/NOTES.md #33)

Rolls each policy at one speed, scored by the variant reward with a copper loss and no filter, and
prints the per-step exponent c = P / scale of R_en = exp(-c): its mean, spread and 10th / 90th
percentiles, the mean R_en and exp(-mean c). A mean R_en far above exp(-mean c) is power spent in bursts.

    python benchmarks/energy_bursts.py cpuruns/trot-k2 policies/go2-aer-seed-sigma150-energy2.5-slow
"""

import argparse
import dataclasses

import numpy as np

from aerloco.analysis.rollout import rollout_speeds
from aerloco.policy import load_policy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+")
    ap.add_argument("--speed", type=float, default=0.5, help="m/s")
    ap.add_argument("--joule", type=float, default=2.0, help="copper loss k, W per (N m)^2")
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=12.0, help="s, of which the first 4 are left out")
    args = ap.parse_args()
    for path in args.policies:
        policy = load_policy(path)
        weights = {**policy.cfg.reward.weights, "energy_adaptive": 2.5}
        reward = dataclasses.replace(
            policy.cfg.reward, weights=weights, energy_sigma_lin=150.0, energy_joule_w_per_nm2=args.joule
        )
        (run,), _ = rollout_speeds(policy, [args.speed], args.num_envs, args.duration, reward=reward)
        skip = round(4.0 / run.dt_s)
        r_en = run.energy_reward[:, skip:]
        c = -np.log(r_en)
        print(
            f"{path}: mean c {c.mean():.3f}, std {c.std():.3f}, p10 / p90 {np.percentile(c, 10):.2f} / "
            f"{np.percentile(c, 90):.2f}; mean R_en {r_en.mean():.4f}, exp(-mean c) {np.exp(-c.mean()):.4f}"
        )


if __name__ == "__main__":
    main()
