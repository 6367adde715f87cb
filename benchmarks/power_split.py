"""Where does a gait spend its power? Joint power split by joint kind and by its leg's phase (NOTES #45).

Rolls each policy at each speed (deterministic, in its trained physics) and prints the mean of
``|tau_j qdot_j|`` sampled at the end of each control step, in W summed over the four legs, for the hip,
thigh and calf joints while their foot is on the ground (stance) and while it is up (swing), and the
mean number of feet down. The samples' total differs from results.json's ``mean_power_w``, which
averages the four physics substeps.

    python benchmarks/power_split.py cpuruns/trot-kp25 cpuruns/fourbeat-w2.0 --speeds 0.5,1.0
"""

import argparse

import numpy as np

from aerloco.analysis._arrays import surviving_envs
from aerloco.analysis.rollout import rollout_speeds
from aerloco.policy import load_policy

# The joints of each leg from the body out, as every robot here lists them (ANYmal: HAA, HFE, KFE).
KINDS = ("hip", "thigh", "calf")


def split(run, warmup_s: float) -> dict[str, float]:
    """{'<kind> <phase>': W} of a `SpeedRollout` over the envs results.json keeps, and 'feet down'."""
    skip = round(warmup_s / run.dt_s)
    keep = surviving_envs(run.fell, run.fell.shape[0])
    joint_leg = run.joint_leg
    power = np.abs(run.joint_vel * run.joint_torque)[keep, skip:]  # [E, T, J]
    down = run.contacts[keep, skip:]  # [E, T, 4]
    own = down[..., joint_leg]  # [E, T, J]
    out = {}
    rank = np.array([np.sum(joint_leg[:j] == joint_leg[j]) for j in range(len(joint_leg))])
    for i, kind in enumerate(KINDS):
        joints = rank == i
        for phase, mask in (("stance", own), ("swing", ~own)):
            out[f"{kind} {phase}"] = float((power * mask)[..., joints].sum(-1).mean())
    out["feet down"] = float(down.sum(-1).mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+")
    ap.add_argument("--speeds", default="0.5", help="comma list, m/s")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--duration", type=float, default=20.0, help="s, of which the first 4 are left out")
    args = ap.parse_args()
    speeds = [float(v) for v in args.speeds.split(",")]
    for path in args.policies:
        policy = load_policy(path)
        runs, _ = rollout_speeds(policy, speeds, args.num_envs, args.duration)
        for run in runs:
            parts = split(run, 4.0)
            watts = "  ".join(f"{k} {v:.2f}" for k, v in parts.items() if k != "feet down")
            total = sum(v for k, v in parts.items() if k != "feet down")
            feet = parts["feet down"]
            print(f"{path} {run.command_vx} m/s: {watts}  total {total:.2f} W  feet down {feet:.2f}")


if __name__ == "__main__":
    main()
