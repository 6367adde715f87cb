"""The deployment side of the command line: export (ONNX + policy.json, and a policy folder) and sim2sim
(plain MuJoCo check)."""

from __future__ import annotations

import argparse
from pathlib import Path

from aerloco.cli_eval import POLICY_HELP
from aerloco.config import ConfigError

# Above this |onnxruntime - JAX| the export is reported as wrong rather than as float32 noise.
EXPORT_TOLERANCE = 1e-4


def cmd_export(args: argparse.Namespace) -> int:
    from aerloco.deploy.onnx_export import export_onnx, max_export_error
    from aerloco.policy import checked_source_folder, load_policy

    folder = checked_source_folder(args.policy)
    policy = load_policy(args.policy)
    onnx_path, json_path = export_onnx(policy, args.out)
    error = max_export_error(policy, onnx_path)
    print(f"exported {policy.source} (iteration {policy.iteration})")
    print(f"onnx: {onnx_path}")
    print(f"manifest: {json_path}")
    for path in _publish(policy, folder, Path(args.out), one_checkpoint=Path(args.policy).is_file()):
        print(f"wrote {path}")
    print(f"max |onnxruntime - jax| on random observations: {error:.2e}")
    if not error < EXPORT_TOLERANCE:
        print(f"export check failed: error {error:.2e} >= {EXPORT_TOLERANCE:.0e}")
        return 1
    return 0


def _publish(policy, source: Path, out: Path, one_checkpoint: bool) -> list[Path]:
    """Makes `out` a policy folder too (policy.npz + config.yaml, for eval, play and demo) and keeps a
    run's training record beside it: metrics.jsonl, run.json and the training curves, up to the
    policy's iteration where it is `one_checkpoint` of the run."""
    from aerloco.policy import save_policy
    from aerloco.record import write_training_record

    written = [save_policy(out, policy), out / "config.yaml"]
    last = policy.iteration if one_checkpoint else None
    # config.yaml is save_policy's: the policy's own, whatever file the source folder holds.
    record = write_training_record(source, out, policy.cfg.task, copy_config=False, last_iteration=last)
    return written + record


def _check_sim2sim_args(args: argparse.Namespace) -> None:
    from aerloco.cli_eval import check_rollout_window
    from aerloco.deploy.manifest import MANIFEST_FILE, ONNX_FILE, load_manifest
    from aerloco.deploy.sim2sim import sim_timing

    folder = Path(args.policy_dir)
    missing = [n for n in (ONNX_FILE, MANIFEST_FILE) if not (folder / n).is_file()]
    if missing:
        raise ConfigError(
            f"{folder} lacks {' and '.join(missing)}; pass a folder written by `aerloco export RUN --out DIR`"
        )
    check_rollout_window(args.duration, args.warmup)
    if args.physics_dt is not None:
        manifest = load_manifest(folder / MANIFEST_FILE)
        try:
            sim_timing(manifest, args.physics_dt)
        except ValueError:
            raise ConfigError(
                f"--physics-dt {args.physics_dt} must be > 0 and divide the policy's control period "
                f"{manifest.control_dt_s} s (e.g. {manifest.physics_dt_s} or {manifest.control_dt_s / 10:g})"
            ) from None


def cmd_sim2sim(args: argparse.Namespace) -> int:
    from aerloco.cli_eval import parse_speeds
    from aerloco.deploy.sim2sim import run_sim2sim

    speeds = parse_speeds(args.speeds)
    _check_sim2sim_args(args)
    result = run_sim2sim(
        args.policy_dir,
        speeds,
        args.duration,
        args.warmup,
        args.out,
        args.physics_dt,
        training_joints=args.training_joints,
    )
    solver = result.meta["solver"]
    print(
        f"mujoco {result.meta['mujoco_version']}: {solver['solver']}, {solver['cone']}, "
        f"dt {solver['timestep_s']} s x {result.meta['decimation']}"
    )
    print(f"{'cmd m/s':>8} {'v_x m/s':>8} {'survival':>8} {'power W':>8} {'CoT':>7}  gait")
    for r, t in zip(result.results, result.traces, strict=True):
        fall = "" if t.fall_reason is None else f"  (fell at {t.fall_time_s:.2f} s: {t.fall_reason})"
        print(
            f"{r.command_vx:8.2f} {r.measured_vx:8.3f} {r.survival:8.2f} {r.mean_power_w:8.1f} {r.cot:7.3f}  "
            f"{r.gait.label}{fall}"
        )
    print(f"results: {result.results_path}")
    return 0


def add_commands(sub) -> None:
    """Registers `export` and `sim2sim` on an argparse subparsers object."""
    p = sub.add_parser(
        "export", help="write policy.onnx (normaliser folded in) and policy.json for deployment"
    )
    p.add_argument("policy", metavar="RUN_OR_POLICY", help=POLICY_HELP)
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write policy.onnx and policy.json")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("sim2sim", help="run an exported policy on the full Menagerie model in plain MuJoCo")
    p.add_argument("policy_dir", metavar="DIR", help="folder holding policy.onnx and policy.json")
    p.add_argument("--speeds", default="0.5,1.0,1.5", help="comma list or start:stop:step, m/s")
    p.add_argument("--duration", type=float, default=10.0, help="seconds per speed")
    p.add_argument("--warmup", type=float, default=2.0, help="leading seconds left out of the statistics")
    p.add_argument(
        "--physics-dt",
        type=float,
        metavar="S",
        help="MuJoCo timestep (default: policy.json's); must divide the control period",
    )
    p.add_argument("--out", default="sim2sim", metavar="DIR", help="folder for results.json")
    p.add_argument(
        "--training-joints",
        action="store_true",
        help="training's joint damping and frictionloss instead of the model's (isolates their effect)",
    )
    p.set_defaults(func=cmd_sim2sim)
