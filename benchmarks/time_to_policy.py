"""Wall time from `aerloco train` to a policy that passes the tracking check (target: < 5 min, one H100).

For each `--time-limits` value S (shortest first), in a fresh subprocess each, as a user types them:

1. train: `aerloco train --task T --preset P --set run.time_limit_s=S [--set ...]`, timed from the
   process start to its exit (`wall_s`: start-up, compile, training and the final checkpoint);
2. check: `aerloco eval RUN --speeds 0.5,1.0,1.5,2.0 --duration 20 --warmup 4 --num-envs 32
   --check-tracking 0.15` (the training issue's check: at every speed a tracking error under 0.15 m/s
   and no fall), timed apart (`check_s`), its per-speed errors read from the run's `results.json`.

It stops at the first passing limit (`--all` runs every limit). Each training is independent: a
shorter one is not resumed into a longer one, so every `wall_s` is what that command costs.
`--from-run DIR...` trains nothing and checks existing run or policy folders; their wall time is then
the recorded `run.time_limit_s` of `run.json` (counted from the first iteration, compile included;
start-up was not timed), reported as `time_limit_s` with `wall_s` null.

Output: `<out>/<card>-<commit>-time-to-policy.json` (with `--set` overrides named in it, as
`-time-to-policy-joint_limits-false.json`), with top-level `card`, `commit` and `runs`: a list of
`{folder, argv (the train arguments), card, commit, time_limit_s, wall_s, iterations, env_steps, check_s,
check: {speeds_mps, threshold_mps, tracking_error_mps, survival, passed}}`. Card and commit come from
the trained run's `run.json` (its device and git commit), so a CPU check of a GPU run keeps the GPU's
card.

On one H100 (MENAGERIE_ROOT set, aerloco importable):

    python benchmarks/time_to_policy.py --time-limits 120,180,240 --out DIR

On the CPU, for shipped policies (no training; the check took 46 to 57 s each on 2 cores, NOTES #50):

    python benchmarks/time_to_policy.py --from-run policies/go2-aer-paper --out benchmarks/results
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

from result_files import card_name, variant_suffix, write_json

CHECK_SPEEDS_MPS = (0.5, 1.0, 1.5, 2.0)
CHECK_THRESHOLD_MPS = 0.15
CHECK_ARGS = ("--duration", "20", "--warmup", "4", "--num-envs", "32", "--no-progress")


def parse_limits(text: str) -> list[float]:
    try:
        limits = sorted(float(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(
            f"time_to_policy: error: --time-limits {text!r}: expected seconds like 120,180,240"
        ) from None
    if not limits or limits[0] <= 0:
        raise SystemExit(f"time_to_policy: error: --time-limits {text!r}: every limit must be > 0 s")
    return limits


def run_timed(cmd: list[str]) -> tuple[int, float]:
    """(exit code, wall seconds) of `cmd`, its output passed through."""
    start = time.perf_counter()
    rc = subprocess.run(cmd).returncode
    return rc, time.perf_counter() - start


def recorded_time_limit(run_json: dict) -> float | None:
    """`run.time_limit_s` from the `--set` arguments recorded in `run.json`'s argv, else None."""
    argv = run_json.get("argv", [])
    for flag, value in zip(argv, argv[1:], strict=False):
        if flag == "--set" and value.startswith("run.time_limit_s="):
            return float(value.split("=", 1)[1])
    return None


def check_entry(results_path: Path, rc: int) -> dict:
    """The check's verdict from `aerloco eval`'s exit code and its `results.json`."""
    speeds = json.loads(results_path.read_text())["speeds"] if results_path.exists() else []
    return {
        "speeds_mps": [s["command_vx"] for s in speeds],
        "threshold_mps": CHECK_THRESHOLD_MPS,
        "tracking_error_mps": [round(s["tracking_error"], 4) for s in speeds],
        "survival": [s["survival"] for s in speeds],
        "passed": rc == 0,
    }


def check(aerloco: list[str], folder: Path, out: Path) -> tuple[dict, float]:
    speeds = ",".join(f"{v:g}" for v in CHECK_SPEEDS_MPS)
    cmd = [*aerloco, "eval", str(folder), "--speeds", speeds, *CHECK_ARGS]
    cmd += ["--check-tracking", f"{CHECK_THRESHOLD_MPS:g}", "--out", str(out)]
    rc, seconds = run_timed(cmd)
    if rc not in (0, 1):  # 1 is a failed check; anything else is an error of the command itself
        raise SystemExit(f"time_to_policy: error: `{shlex.join(cmd)}` exited with {rc}")
    return check_entry(out / "results.json", rc), seconds


def last_metrics(folder: Path) -> dict:
    """The last row of the run's `metrics.jsonl`: its iteration and env step counts."""
    path = folder / "metrics.jsonl"
    rows = path.read_text().splitlines() if path.exists() else []
    if not (folder / "run.json").exists() or not rows:
        raise SystemExit(
            f"time_to_policy: error: {folder} has no run.json or no metrics.jsonl row "
            "(not a run folder, or no iteration finished)"
        )
    return json.loads(rows[-1])


def run_entry(folder: Path, wall_s: float | None, check_result: dict, check_s: float) -> dict:
    run_json = json.loads((folder / "run.json").read_text())
    config_args = run_json.get("argv", [])
    last = last_metrics(folder)
    return {
        "folder": folder.name,
        "argv": config_args[1:],
        "card": card_name(run_json.get("card", "unknown")),
        "commit": run_json.get("commit", "nogit"),
        "time_limit_s": recorded_time_limit(run_json),
        "wall_s": None if wall_s is None else round(wall_s, 1),
        "iterations": last["iteration"],
        "env_steps": last["env_steps"],
        "check_s": round(check_s, 1),
        "check": check_result,
    }


def write(out: Path, runs: list[dict], overrides: list[str]) -> Path:
    card, commit = runs[0]["card"], runs[0]["commit"]
    path = out / f"{card}-{commit}-time-to-policy{variant_suffix(overrides)}.json"
    write_json(path, {"card": card, "commit": commit, "runs": runs})
    return path


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="go2-aer")
    p.add_argument("--preset", default="seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed to train")
    p.add_argument("--time-limits", default="240", help="comma-separated run.time_limit_s values (s)")
    p.add_argument("--all", action="store_true", help="run every limit, not only up to the first pass")
    p.add_argument("--from-run", nargs="+", type=Path, help="check these folders, train nothing")
    p.add_argument("--logdir", type=Path, default=Path("runs/time-to-policy"))
    p.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    p.add_argument("--aerloco", default=f"{sys.executable} -m aerloco.cli", help="how to call aerloco")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> list[dict]:
    args = parse_args(argv)
    aerloco = shlex.split(args.aerloco)
    runs: list[dict] = []
    if args.from_run:
        for folder in args.from_run:
            last_metrics(folder)  # before the check's minute, not after it
        for folder in args.from_run:
            result, check_s = check(aerloco, folder, args.logdir / f"check-{folder.name}")
            runs.append(run_entry(folder, None, result, check_s))
    for limit in [] if args.from_run else parse_limits(args.time_limits):
        folder = args.logdir / f"{args.task}-{args.preset}-{limit:g}s-{time.strftime('%Y%m%d-%H%M%S')}"
        cmd = [*aerloco, "train", "--task", args.task, "--preset", args.preset, "--no-progress"]
        cmd += ["--logdir", str(folder.parent), "--run-name", folder.name]
        cmd += [a for kv in [*args.set, f"run.time_limit_s={limit:g}"] for a in ("--set", kv)]
        rc, wall_s = run_timed(cmd)
        if rc != 0:
            raise SystemExit(f"time_to_policy: error: `{shlex.join(cmd)}` exited with {rc}")
        result, check_s = check(aerloco, folder, folder / "check")
        runs.append(run_entry(folder, wall_s, result, check_s))
        print(f"time limit {limit:g} s: wall {wall_s:.0f} s, check passed: {result['passed']}", flush=True)
        if result["passed"] and not args.all:
            break
    path = write(args.out, runs, args.set)
    print(f"wrote {path}")
    return runs


if __name__ == "__main__":
    main()
