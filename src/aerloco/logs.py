"""Metric writers of a training run: metrics.jsonl, TensorBoard, a rich progress bar and summaries."""

from __future__ import annotations

import json
import math
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

SUMMARY_KEYS = (
    ("mean_reward", "reward/step"),
    ("mean_episode_return", "episode return"),
    ("mean_episode_length_s", "episode length s"),
    ("track_lin_vel_error", "lin vel error m/s"),
    ("track_ang_vel_error", "yaw rate error rad/s"),
    ("mech_power_w", "mech power W"),
    ("command_vx_max", "command v_x max m/s"),
    ("action_std", "action std"),
    ("learning_rate", "learning rate"),
    ("steps_per_s", "env steps/s"),
)


class RunLogger:
    """Context manager: `log(row)` once per iteration."""

    def __init__(self, run_dir: Path, cfg, start: int, show_progress: bool = True):
        self.run_dir, self.cfg, self.start = run_dir, cfg, start
        self.show_progress = show_progress
        self.console = Console(stderr=True)

    def __enter__(self) -> RunLogger:
        from tensorboardX import SummaryWriter

        self.jsonl = open(self.run_dir / "metrics.jsonl", "a")
        self.tb = SummaryWriter(str(self.run_dir / "tb"))
        self.progress = Progress(
            TextColumn("[bold]train[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=self.console,
            disable=not self.show_progress,
        )
        self.progress.start()
        self.task = self.progress.add_task(
            "train", total=self.cfg.run.max_iterations, completed=self.start, rate="compiling..."
        )
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()
        self.tb.close()
        self.jsonl.close()

    def log(self, row: dict) -> None:
        it = row["iteration"]
        self.jsonl.write(json.dumps({k: _finite_or_none(v) for k, v in row.items()}) + "\n")
        self.jsonl.flush()
        for k, v in row.items():
            if k != "iteration" and isinstance(v, int | float) and math.isfinite(v):
                self.tb.add_scalar(k, v, it)
        self.progress.update(self.task, completed=it, rate=f"{row['steps_per_s'] / 1e3:,.0f}k steps/s")
        if it % self.cfg.run.log_interval == 0 or it == self.cfg.run.max_iterations:
            self.console.print(summary_table(row))


def summary_table(row: dict) -> Table:
    table = Table(
        title=f"iteration {row['iteration']}  ({row['env_steps'] / 1e6:.1f} M steps)", show_header=False
    )
    for key, label in SUMMARY_KEYS:
        if key in row:
            table.add_row(label, f"{row[key]:.4g}")
    terms = {k.removeprefix("reward/"): v for k, v in row.items() if k.startswith("reward/")}
    if terms:
        table.add_row("terms / episode", "  ".join(f"{k}={v:.3g}" for k, v in terms.items()))
    return table


def _finite_or_none(v):
    return v if not isinstance(v, float) or math.isfinite(v) else None
