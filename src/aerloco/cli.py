"""`aerloco` command line: train, eval, compare, play, export, sim2sim, demo.

Bad input ends with one line `aerloco: error: ...` and exit code 2, before anything is written.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from aerloco import cli_compare, cli_eval
from aerloco.config import ConfigError, apply_overrides
from aerloco.deploy import cli as deploy_cli

# An output path under a file, or one the user may not write: the path is the bad value.
_PATH_ERRORS = (NotADirectoryError, IsADirectoryError, FileExistsError, PermissionError)
USER_ERRORS: tuple[type[Exception], ...] = (ConfigError, ValueError, FileNotFoundError, *_PATH_ERRORS)


def _user_errors() -> tuple[type[Exception], ...]:
    from aerloco.checkpoint import CheckpointError
    from aerloco.robots import RobotModelError
    from aerloco.runner import TrainingDivergedError

    return USER_ERRORS + (CheckpointError, RobotModelError, TrainingDivergedError)


def _train_config(args: argparse.Namespace):
    from aerloco.runner import load_config
    from aerloco.tasks import make_task

    if args.resume and args.init_from:
        raise ConfigError("--init-from starts a new run; --resume continues one: give one of them")
    if args.resume:
        cfg = load_config(Path(args.resume) / "config.yaml")
        for flag in ("task", "preset", "num_envs", "seed"):
            if getattr(args, flag) is not None:
                raise ConfigError(
                    f"--{flag.replace('_', '-')} cannot change on --resume (the run's config.yaml fixes it)"
                )
    else:
        cfg = make_task(args.task or "go2-aer", args.preset)
    overrides = list(args.set)
    if args.num_envs is not None:
        overrides.insert(0, f"env.num_envs={args.num_envs}")
    if args.max_iterations is not None:
        overrides.insert(0, f"run.max_iterations={args.max_iterations}")
    if args.seed is not None:
        overrides.insert(0, f"run.seed={args.seed}")
    return apply_overrides(cfg, overrides)


def cmd_train(args: argparse.Namespace) -> int:
    from aerloco.runner import train

    cfg = _train_config(args)
    if args.resume:
        run_dir = Path(args.resume)
    else:
        name = args.run_name or f"{cfg.task}-{cfg.preset}-{time.strftime('%Y%m%d-%H%M%S')}"
        run_dir = Path(args.logdir) / name
        if (run_dir / "config.yaml").exists():
            raise ConfigError(
                f"run folder {run_dir} already exists; use --resume {run_dir} or another --run-name"
            )
    train(
        cfg,
        run_dir,
        resume=bool(args.resume),
        argv=sys.argv,
        progress=not args.no_progress,
        init_from=Path(args.init_from) if args.init_from else None,
    )
    print(f"run folder: {run_dir}")
    return 0


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train a policy (the main job)")
    p.add_argument(
        "--task",
        help="<robot>-aer or <robot>-velocity (default go2-aer); an unknown name lists them all",
    )
    p.add_argument("--preset", help="*-aer: seed (default) | paper | variant; *-velocity: plain | energy-<w>")
    p.add_argument("--num-envs", type=int)
    p.add_argument("--max-iterations", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--logdir", default="runs", help="parent folder of new runs (default: runs)")
    p.add_argument("--run-name", help="run folder name (default: task-preset-time)")
    p.add_argument("--resume", metavar="RUN", help="continue RUN from its last checkpoint")
    p.add_argument(
        "--init-from",
        metavar="POLICY",
        help="start a new run from the networks of a run or policy folder (fresh optimiser and curriculum)",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override any config field"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")
    p.set_defaults(func=cmd_train)


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse's own errors as one line too: it would print the whole usage block before them."""

    def error(self, message: str):
        command = self.prog.removeprefix("aerloco").strip()  # empty for the top-level parser
        raise _UsageError(f"{command}: {message}" if command else message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="aerloco", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    _add_train(sub)
    cli_eval.add_commands(sub)
    cli_compare.add_commands(sub)
    deploy_cli.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logging.getLogger("aerloco").setLevel(logging.INFO)
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as err:
        print(f"aerloco: error: {err}", file=sys.stderr)
        return 2
    if args.command in ("play", "demo"):
        from aerloco.analysis.video import choose_gl_backend

        choose_gl_backend()  # must precede the first import of mujoco
    try:
        return args.func(args)
    except _user_errors() as err:
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        if isinstance(err, OSError) and err.filename:  # not "[Errno 20] ...": what and where
            message = f"{err.strerror}: {err.filename}"
        print(f"aerloco: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aerloco: interrupted; the last checkpoint is kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
