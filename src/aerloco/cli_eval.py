"""The evaluation side of the command line: eval (speed sweeps and report)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from aerloco.config import ConfigError

MAX_SPEEDS = 64
SPEED_LIMIT_MPS = 5.0


def parse_speeds(text: str) -> list[float]:
    """`0.5,1.0` or `start:stop:step` (stop included) -> speeds in m/s."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0:
                raise ValueError
            speeds = list(np.round(np.arange(start, stop + 0.5 * step, step), 6))
        else:
            speeds = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(
            f"--speeds {text!r} is not a comma list (0.5,1.0) or start:stop:step with step > 0"
        ) from None
    if not speeds or len(speeds) > MAX_SPEEDS:
        raise ConfigError(f"--speeds {text!r} gives {len(speeds)} speeds; allowed 1 to {MAX_SPEEDS}")
    bad = [s for s in speeds if abs(s) > SPEED_LIMIT_MPS]
    if bad:
        raise ConfigError(
            f"--speeds {bad} outside the allowed range [-{SPEED_LIMIT_MPS}, {SPEED_LIMIT_MPS}] m/s"
        )
    return [float(s) for s in speeds]


def parse_video_size(text: str) -> tuple[int, int]:
    """`640x400` -> (width, height) in pixels."""
    try:
        width, height = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--video-size {text!r} is not WIDTHxHEIGHT in pixels, e.g. 640x400") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ConfigError(f"--video-size {text!r}: width and height must be 16 to 4096 pixels")
    return width, height


def _positive(name: str, value: float) -> None:
    if not 0 < value < math.inf:  # also refuses NaN, which compares false both ways
        raise ConfigError(f"{name} must be > 0 and finite, got {value}")


def check_rollout_window(duration_s: float, warmup_s: float) -> None:
    """Refuses a rollout length or a warm-up that is not a finite span, or a warm-up as long as the run.

    Shared by `eval` and `sim2sim` so both commands refuse the same values in the same words."""
    _positive("--duration", duration_s)
    if not 0 <= warmup_s < math.inf:
        raise ConfigError(f"--warmup must be >= 0 s and finite, got {warmup_s}")
    if warmup_s >= duration_s:
        raise ConfigError(f"--warmup {warmup_s} must be shorter than --duration {duration_s}")


class Evaluation(NamedTuple):
    name: str
    results: list  # [SpeedResult], one per speed
    meta: dict
    rollouts: list  # [SpeedRollout]
    cfg: Any  # the policy's TaskConfig


def _portable_path(path: Path) -> str:
    """Relative to the working folder when inside it, else the folder-and-file label: no machine paths."""
    from aerloco.deploy.manifest import source_label

    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return source_label(path)


PHYSICS_PREFIX, REWARD_PREFIX = "env.physics.", "reward."


POLICY_HELP = "run folder (its latest checkpoint), policy folder, or one checkpoint file of a run"


def _check_folder(source: Path, overrides: tuple[str, ...], reward_of: str | None) -> None:
    """A missing folder, bad override or foreign scoring task stops here, before anything is written."""
    from aerloco.policy import checked_source_folder
    from aerloco.runner import load_config

    folder = checked_source_folder(source)
    if overrides or reward_of:
        _eval_configs(load_config(folder / "config.yaml"), overrides, reward_of)


def _eval_configs(cfg, overrides: tuple[str, ...], reward_of: str | None):
    """(the policy's config in the evaluation physics, the config whose reward scores the rollouts)."""
    from aerloco.config import apply_overrides

    def starting(prefix: str) -> list[str]:
        return [o for o in overrides if o.startswith(prefix)]

    scorer = _scoring_task(reward_of, cfg.robot) if reward_of else cfg
    return apply_overrides(cfg, starting(PHYSICS_PREFIX)), apply_overrides(scorer, starting(REWARD_PREFIX))


def _scoring_task(reward_of: str, robot: str):
    """The task config `TASK[:PRESET]` names, which must be of `robot`."""
    from aerloco.tasks import make_task

    task, _, preset = reward_of.partition(":")
    try:
        cfg = make_task(task, preset or None)
    except ValueError as err:
        raise ConfigError(f"--reward-of {reward_of!r}: {err}") from None
    if cfg.robot != robot:
        raise ConfigError(
            f"--reward-of {reward_of!r} is a task of {cfg.robot}, the policy's robot is {robot}"
        )
    return cfg


def evaluate_policy(
    source: Path,
    speeds: list[float],
    envs_per_speed: int,
    duration_s: float,
    warmup_s: float,
    overrides: tuple[str, ...] = (),
    reward_of: str | None = None,
):
    """Rollouts and their results at each speed for one policy (a run or policy folder, or a run's
    checkpoint file), in its training physics unless `env.physics.KEY=VALUE` overrides change it, scored
    by its own reward or `reward_of`'s (`TASK:PRESET`), changed by `reward.KEY=VALUE` overrides."""
    import dataclasses

    from aerloco.analysis.rollout import rollout_speeds
    from aerloco.policy import load_policy, source_name

    policy = load_policy(source)
    rolled, scorer = _eval_configs(policy.cfg, overrides, reward_of)
    policy = dataclasses.replace(policy, cfg=rolled)
    rollouts, robot = rollout_speeds(policy, speeds, envs_per_speed, duration_s, reward=scorer.reward)
    mass = robot.total_mass_kg
    results = [r.result(mass, warmup_s) for r in rollouts]
    name = source_name(source)
    meta = {
        "source": _portable_path(policy.source),
        "iteration": policy.iteration,
        "task": policy.cfg.task,
        "preset": policy.cfg.preset,
        "mass_kg": mass,
        "joint_names": list(robot.joint_names),  # order of the per-joint lists
        "joint_torque_limit_nm": robot.torque_limit_nm.tolist(),
        "envs_per_speed": envs_per_speed,
        "duration_s": duration_s,
        "warmup_s": warmup_s,
        "overrides": list(overrides),
        "reward_of": f"{scorer.task}:{scorer.preset}",
        # The physics rolled: training's from config.yaml (gains, armature, lag) with the overrides applied.
        "physics": dataclasses.asdict(rolled.env.physics),
    }
    return Evaluation(name, results, meta, rollouts, policy.cfg)


def cmd_eval(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import track

    from aerloco.analysis.plots import plot_gait_diagram
    from aerloco.analysis.report import save_results, write_report
    from aerloco.policy import source_folder
    from aerloco.record import write_training_record

    speeds = parse_speeds(args.speeds)
    _positive("--num-envs", args.num_envs)
    check_rollout_window(args.duration, args.warmup)
    if args.check_tracking is not None:
        _positive("--check-tracking", args.check_tracking)
    video_size = parse_video_size(args.video_size)
    overrides = tuple(getattr(args, "set", ()))  # demo reuses this command without these options
    reward_of = getattr(args, "reward_of", None)
    for item in overrides:
        if not item.startswith((PHYSICS_PREFIX, REWARD_PREFIX)):
            raise ConfigError(
                f"eval --set {item!r}: only {PHYSICS_PREFIX}KEY=VALUE (the physics) and "
                f"{REWARD_PREFIX}KEY=VALUE (the scoring reward) can change at evaluation"
            )
    sources = [Path(p) for p in [args.policy, *args.compare]]
    for source in sources:
        _check_folder(source, overrides, reward_of)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    console = Console(stderr=True)
    by_policy, diagrams = {}, []
    quiet = getattr(args, "no_progress", False)  # demo reuses this command without the option
    for source in track(sources, description="evaluating", console=console, disable=quiet):
        name, results, meta, rollouts, cfg = evaluate_policy(
            source, speeds, args.num_envs, args.duration, args.warmup, overrides, reward_of
        )
        by_policy[name] = results
        sub = out if len(sources) == 1 else out / name
        sub.mkdir(parents=True, exist_ok=True)
        save_results(sub / "results.json", name, results, meta)
        for r in rollouts:
            title = f"{name} at {r.command_vx:g} m/s"
            png = plot_gait_diagram(r.contacts, r.dt_s, sub / f"gait_diagram_{r.command_vx:g}.png", title)
            diagrams.append((png, f"Footfalls: {title}"))
        folder = source_folder(source)
        if getattr(args, "with_record", False) and (folder / "checkpoints").is_dir():
            # A checkpoint's record stops at its iteration: later rows describe a policy not evaluated.
            last = meta["iteration"] if source.is_file() else None
            write_training_record(folder, sub, cfg.task, last_iteration=last)
        _print_table(console, name, results, args.check_tracking)
        if args.video and len(sources) == 1:
            _write_video(cfg, rollouts, Path(args.video), video_size, args.video_quality, console)
    report = write_report(out, by_policy, title="aerloco evaluation", extra_figures=diagrams)
    console.print(f"report: {report}")
    if args.check_tracking is not None:
        failed = [
            (n, r.command_vx)
            for n, rs in by_policy.items()
            for r in rs
            if not (r.tracking_error < args.check_tracking and r.survival == 1.0)
        ]
        if failed:
            console.print(
                f"[red]tracking check failed[/] (error >= {args.check_tracking} m/s or a fall): {failed}"
            )
            return 1
        console.print(f"[green]tracking check passed[/]: error < {args.check_tracking} m/s, no falls")
    return 0


def _visual_model(cfg):
    """The robot model with its Menagerie meshes, for rendering."""
    from aerloco.robots import ROBOTS, build_model

    return build_model(ROBOTS[cfg.robot], cfg.env.physics, keep_visuals=True)


def _write_video(cfg, rollouts, path: Path, size: tuple[int, int], quality: str, console) -> None:
    from aerloco.analysis.video import render_rollouts

    try:
        render_rollouts(_visual_model(cfg), rollouts, path, *size, quality=quality)
        console.print(f"video: {path}")
    except Exception as err:  # no OpenGL here: the report is still complete without the video
        console.print(
            f"[yellow]no video[/] ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}); "
            "install an OpenGL backend (Debian: libosmesa6) or set MUJOCO_GL"
        )


def _print_table(console, name: str, results, threshold: float | None) -> None:
    from rich.table import Table

    from aerloco.analysis.report import peak, phase_text

    table = Table(title=name)
    columns = ("cmd m/s", "v_x m/s", "err m/s", "survival", "power W", "CoT", "gait", "duty", "stride Hz")
    for col in (*columns, "flight %", "phase FR RL RR", "qd p99 rad/s", "tau p99 N m", "stop %"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(
            f"{r.command_vx:.2f}",
            f"{r.measured_vx:.3f}",
            f"{r.tracking_error:.3f}",
            f"{r.survival:.2f}",
            f"{r.mean_power_w:.1f}",
            f"{r.cot:.3f}",
            r.gait.label,
            f"{r.gait.mean_duty:.2f}",
            f"{r.gait.stride_hz:.2f}",
            f"{100 * r.gait.flight_fraction:.0f}",
            phase_text(r),
            f"{peak(r.joint_speed_p99_radps):.1f}",
            f"{peak(r.joint_torque_p99_nm):.1f}",
            f"{100 * peak(r.joint_stop_fraction):.0f}",
        )
    console.print(table)


def cmd_play(args: argparse.Namespace) -> int:
    """Rolls the policy at each speed and writes a video (or replays it in a viewer window)."""
    from aerloco.analysis.rollout import rollout_speeds
    from aerloco.policy import checked_source_folder, load_policy

    speeds = parse_speeds(args.speeds if args.speeds else str(args.speed))
    _positive("--duration", args.duration)
    video_size = parse_video_size(args.video_size)
    checked_source_folder(args.policy)
    policy = load_policy(args.policy)
    rollouts, _ = rollout_speeds(policy, speeds, 1, args.duration)
    model = _visual_model(policy.cfg)
    if args.video:
        from aerloco.analysis.video import render_rollouts

        path = render_rollouts(model, rollouts, Path(args.video), *video_size, quality=args.video_quality)
        print(f"video: {path}")
        return 0
    return _replay_in_viewer(model, rollouts)


def _replay_in_viewer(model, rollouts) -> int:
    import os
    import time

    import mujoco
    import mujoco.viewer

    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ConfigError("no display for a viewer window; pass --video out.mp4 to render offscreen")
    data = mujoco.MjData(model.mj_model)
    with mujoco.viewer.launch_passive(model.mj_model, data) as viewer:
        for r in rollouts:
            for qpos in r.qpos[0]:
                data.qpos[:] = qpos
                mujoco.mj_forward(model.mj_model, data)
                viewer.sync()
                time.sleep(r.dt_s)
    return 0


def shipped_policy() -> Path:
    """`policies/go2-aer-seed` of the source tree (editable installs) or of the working directory."""
    for root in (Path.cwd(), Path(__file__).resolve().parents[2]):
        folder = root / "policies" / "go2-aer-seed"
        if (folder / "config.yaml").is_file():
            return folder
    raise ConfigError(
        "no shipped policy found (policies/go2-aer-seed); run from the repository or pass --policy"
    )


def cmd_demo(args: argparse.Namespace) -> int:
    """A short sweep of the shipped policy on the CPU: tables, plots and report.html."""
    args.policy = args.policy or str(shipped_policy())
    args.compare = []
    args.check_tracking = None
    args.video = str(Path(args.out) / "demo.mp4")
    return cmd_eval(args)


def _add_video_options(parser) -> None:
    from aerloco.analysis.video import QUALITIES

    parser.add_argument("--video-size", default="640x400", metavar="WxH", help="video frame size in pixels")
    parser.add_argument(
        "--video-quality",
        choices=QUALITIES,
        default="full",
        help="fast: no shadows, reflections or multisampling (~7x faster in software rendering)",
    )


def add_commands(sub) -> None:
    p = sub.add_parser("play", help="roll a policy at fixed speeds: a video or a viewer window")
    p.add_argument("policy", metavar="RUN_OR_POLICY", help=POLICY_HELP)
    p.add_argument("--speed", type=float, default=1.0, help="forward speed command, m/s")
    p.add_argument("--speeds", help="several speeds in one video: comma list or start:stop:step")
    p.add_argument("--duration", type=float, default=5.0, help="seconds per speed")
    p.add_argument("--video", metavar="OUT.mp4", help="render offscreen to this file")
    _add_video_options(p)
    p.set_defaults(func=cmd_play)
    d = sub.add_parser("demo", help="evaluate the shipped Go2 policy over a short sweep and write the report")
    d.add_argument("--policy", help="policy folder (default: policies/go2-aer-seed)")
    d.add_argument("--speeds", default="0.5,1.0,1.5,2.0")
    d.add_argument("--num-envs", type=int, default=4, help="envs per speed")
    d.add_argument("--duration", type=float, default=6.0)
    d.add_argument("--warmup", type=float, default=2.0)
    d.add_argument("--out", default="aerloco-demo")
    _add_video_options(d)
    d.set_defaults(func=cmd_demo)

    p = sub.add_parser("eval", help="speed sweep: tracking, CoT, gait analysis, plots and report")
    p.add_argument("policy", metavar="RUN_OR_POLICY", help=POLICY_HELP)
    p.add_argument("--speeds", default="0.25:3.0:0.25", help="comma list or start:stop:step, m/s")
    p.add_argument("--num-envs", type=int, default=64, help="envs per speed")
    p.add_argument("--duration", type=float, default=10.0, help="seconds per rollout")
    p.add_argument("--warmup", type=float, default=2.0, help="leading seconds left out of the statistics")
    p.add_argument("--compare", nargs="*", default=[], metavar="RUN", help="more policies on the same plots")
    p.add_argument("--out", default="eval", help="output folder")
    p.add_argument("--video", metavar="OUT.mp4", help="also render env 0 of every speed to this file")
    p.add_argument(
        "--with-record",
        action="store_true",
        help="beside each run folder's results, its training record (config.yaml, thinned metrics.jsonl, "
        "run.json without machine paths, training_curves.png): a results folder to publish",
    )
    _add_video_options(p)
    p.add_argument(
        "--check-tracking",
        type=float,
        metavar="M_PER_S",
        help="exit 1 unless every speed tracks within this error with no falls",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env.physics.*: evaluate in other physics than training's (env.physics.solver_iterations=8); "
        "reward.*: change the scoring reward (reward.energy_sigma_lin=150)",
    )
    p.add_argument(
        "--reward-of",
        metavar="TASK[:PRESET]",
        help="score the rollouts with this task's reward (results' reward_per_s), e.g. go2-aer:paper",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (tables and files only)")
    p.set_defaults(func=cmd_eval)
