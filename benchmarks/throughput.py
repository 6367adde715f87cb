"""Training throughput of aerloco on one accelerator: env ceiling, our PPO, and rsl-rl-lib on the same env.

For each `--num-envs` (run in ascending order, all in this one process, on `jax.devices()[0]`):

1. ceiling: the jitted env step alone with zero actions (physics + observations + rewards), a
   `jax.lax.scan` of `--ceiling-steps` steps inside one jit from a fresh reset; env steps/s over
   `--ceiling-repeats` calls after a warm-up call, compile excluded. `ceiling_noise_steps_per_s`: the
   same with N(0, init_noise_std^2) actions, what the train phase's untrained policy sends: a moving
   robot costs the constraint solver more iterations than a standing one.
2. train: `aerloco.rl.ppo.make_train_iteration` (rollout of `ppo.num_steps_per_env` steps + GAE + PPO
   update), compiled ahead of time (`compile_s`), one untimed warm-up iteration, then `--iterations` timed
   ones, each read back to the host as the `aerloco train` loop does; env steps/s =
   num_envs * num_steps_per_env * iterations / time.
3. split: the iteration's halves jitted apart (`ppo.collect_batch`, then `ppo.ppo_update` on its batch),
   seconds per call (`collect_s`, `update_s`), to see where the time goes; `--profile DIR` adds a
   `jax.profiler` trace of three iterations per env count.
4. peer: rsl-rl-lib's `OnPolicyRunner` with the same hyperparameters (`rsl_rl_adapter.rsl_rl_train_cfg`)
   on the same jitted JAX env through a DLPack `VecEnv` (`rsl_rl_adapter.JaxVecEnv`), no log folder (so no
   writer, no console log, no checkpoints); `learn(1)` as warm-up, then `learn(--iterations)` timed. The
   split into collection and update time is rsl_rl's own (its `collect_time` / `learn_time`).

Memory: `peak_gpu_mem_gb` is JAX's `peak_bytes_in_use` (1e9 bytes) after the train phase; the JAX
allocator cannot reset its peak, so it is the process peak so far (hence the ascending order). JAX does
not preallocate here (`XLA_PYTHON_CLIENT_PREALLOCATE=false` unless already set) so that torch finds
memory for the peer; `rsl_rl_torch_peak_gpu_mem_gb` is `torch.cuda.max_memory_allocated` of the peer.
Both are None on a CPU. A phase that fails (e.g. out of memory) is recorded as an error, and the run goes on.

Output: `<out>/<card>-<commit>.json` (card from `device_kind`, e.g. "h100"; commit from `--commit`, else
`git rev-parse --short HEAD`, else "nogit"), rewritten after every env count, and a table on the console.
Rows of an existing file of the same setup (card, jax version, task, preset, overrides, iterations,
ceiling steps) for other env counts are kept, so the sizes can be measured in separate invocations.
`--ceiling-only` times the env step alone (zero and noise actions), for physics variants such as
`--set env.physics.solver_iterations=3`, and writes `<card>-<commit>-ceiling.json` beside the full run's.
A run with `--set` overrides names them in its file (`<card>-<commit>-joint_limits-false.json`), so it
never replaces the default's. `--fixed-solver-loop` (a probe, `benchmarks/solver_loop.py`) runs MJX's
Newton loop as a scan of its cap, and `--tag NAME` names a run under other `XLA_FLAGS`; both go into
the file name after the overrides.

On one H100/H200 (aerloco importable, e.g. `PYTHONPATH=src`; MENAGERIE_ROOT set; rsl-rl-lib carried as
wheels, see below; `--commit` where the copy of the tree has no .git):

    python benchmarks/throughput.py --commit SHA                 # 4096,16384 envs, 10 iterations, all three
    python benchmarks/throughput.py --commit SHA --num-envs 4096 --out DIR     # or one size per invocation
    python benchmarks/throughput.py --commit SHA --num-envs 16384 --out DIR    # (merged into the same file)

The CPU check that every path works (2 cores, a few minutes; results to /tmp, not committed):

    python benchmarks/throughput.py --num-envs 8 --iterations 2 --ceiling-steps 10 --ceiling-repeats 2 \\
        --set ppo.num_steps_per_env=4 --set ppo.num_mini_batches=2 \\
        --set 'ppo.actor_hidden=[32]' --set 'ppo.critic_hidden=[32]' --out /tmp/aerloco-bench

The peer needs torch and rsl-rl-lib==5.5.1, whose requirements are torch>=2.6, tensordict>=0.7,
numpy>=1.16.4, tensorboard, GitPython, onnx, onnxscript>=0.5.4 (tensordict 0.15.3 needs torch>=2.11,
pyvers>=0.2,<0.3, cloudpickle, numpy; GitPython needs gitdb>=4.0.1,<5, which needs smmap>=3.0.1,<6). At run
time with no log folder only torch, tensordict and GitPython (imported by rsl_rl's logger) are used.
The GPU image (torch 2.11) already has numpy, tensorboard, onnx, onnxscript, cloudpickle, so the wheels
to carry are: rsl_rl_lib-5.5.1, tensordict-0.15.3, pyvers-0.2.3, GitPython-3.2.1, gitdb-4.0.12,
smmap-5.0.3 (all pure Python).
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import argparse
import contextlib
import dataclasses
import io
import json
import re
import subprocess
import sys
import tarfile
import time
import traceback
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from functools import partial
from importlib import metadata
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from aerloco.config import ConfigError, apply_overrides, to_dict
from aerloco.rl import ppo, sharding
from aerloco.runner import portable_argv
from aerloco.tasks import TaskConfig, build_env, make_task
from result_files import card_name, variant_suffix, write_json

REPO = Path(__file__).resolve().parents[1]
GB = 1e9


# --------------------------------------------------------------------------------------------- helpers


def git_commit() -> tuple[str, bool | None]:
    """(short commit, working tree dirty) of this checkout; ("nogit", None) outside git."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=REPO, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain"], capture_output=True, text=True, cwd=REPO, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return "nogit", None
    return commit or "nogit", bool(status.strip())


def version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def jax_peak_gb(device: jax.Device) -> float | None:
    stats = device.memory_stats()
    if not stats or "peak_bytes_in_use" not in stats:
        return None
    return stats["peak_bytes_in_use"] / GB


def parse_num_envs(text: str) -> list[int]:
    try:
        values = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"--num-envs takes comma-separated integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"--num-envs needs positive integers, got {text!r}")
    return values


def task_config(args: argparse.Namespace, num_envs: int) -> TaskConfig:
    cfg = apply_overrides(make_task(args.task, args.preset), args.set)
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, num_envs=num_envs))


def guarded(name: str, row: dict, fn: Callable[[], dict]) -> None:
    """Runs one phase; its results go into `row`, or its error into `row["errors"][name]`."""
    try:
        row.update(fn())
    except Exception as err:  # one failing phase must not lose the others' numbers
        traceback.print_exc()
        row.setdefault("errors", {})[name] = f"{type(err).__name__}: {err}"[:2000]


# --------------------------------------------------------------------------------------------- phases


def bench_ceiling(
    env: Any, device: jax.Device, steps: int, repeats: int, seed: int, noise_std: float = 1.0
) -> dict:
    """Env steps/s of `steps` env steps scanned inside one jit, each call from a fresh reset.

    Timed twice with one compiled program (the action scale is an input): zero actions (the issue's
    ceiling: the robot stands, `ceiling_*` keys), then N(0, noise_std^2) actions, what an untrained
    policy's rollout sends, to price the physics of a moving robot (`ceiling_noise_*` keys).
    """

    def run(state: Any, key: jax.Array, std: jax.Array) -> Any:
        def one(s: Any, k: jax.Array) -> tuple[Any, None]:
            action = std * jax.random.normal(k, (env.num_envs, env.action_size), jnp.float32)
            return env.step(s, action), None

        return jax.lax.scan(one, state, jax.random.split(key, steps))[0]

    fresh = jax.jit(env.reset)
    key = jax.random.PRNGKey(seed)
    state = ppo.unalias(jax.device_put(fresh(key), device))
    start = time.perf_counter()
    compiled = jax.jit(run, donate_argnums=0).lower(state, key, jnp.float32(0.0)).compile()
    row = {"ceiling_compile_s": time.perf_counter() - start}
    del state
    for prefix, std in (("ceiling", 0.0), ("ceiling_noise", noise_std)):
        times = []
        for r in range(repeats + 1):  # the first call warms up
            state = jax.block_until_ready(ppo.unalias(jax.device_put(fresh(key), device)))
            start = time.perf_counter()
            state = jax.block_until_ready(compiled(state, jax.random.fold_in(key, r), jnp.float32(std)))
            times.append(time.perf_counter() - start)
        del state
        row[f"{prefix}_steps_per_s"] = env.num_envs * steps * repeats / sum(times[1:])
        row[f"{prefix}_call_s"] = times[1:]
        row[f"jax_peak_gpu_mem_gb_after_{prefix}"] = jax_peak_gb(device)
    return row


def _fresh_state(env: Any, cfg: TaskConfig, device: jax.Device, seed: int) -> ppo.TrainState:
    """A new training state on `device`, as `aerloco train` starts one."""
    return ppo.shard_train_state(ppo.init_train_state(env, cfg.ppo, jax.random.PRNGKey(seed)), [device])


def bench_train(env: Any, cfg: TaskConfig, device: jax.Device, iterations: int, seed: int) -> dict:
    """Our jitted PPO iteration: compile time, then env steps/s over `iterations` iterations."""
    state = _fresh_state(env, cfg, device, seed)
    start = time.perf_counter()
    compiled = ppo.make_train_iteration(env, cfg.ppo, devices=[device]).lower(state).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    state, metrics = compiled(state)
    jax.device_get(metrics)
    first_s = time.perf_counter() - start
    times = []
    for _ in range(iterations):
        start = time.perf_counter()
        state, metrics = compiled(state)
        last = jax.device_get(metrics)
        times.append(time.perf_counter() - start)
    del state
    steps = env.num_envs * cfg.ppo.num_steps_per_env
    return {
        "train_steps_per_s": steps * iterations / sum(times),
        "compile_s": compile_s,
        "train_first_iteration_s": first_s,
        "train_iteration_s": times,
        "train_last_mean_reward": float(last["mean_reward"]),
        "peak_gpu_mem_gb": jax_peak_gb(device),
    }


def split_halves(env: Any, cfg: TaskConfig, device: jax.Device) -> tuple[Callable, Callable]:
    """The training iteration's halves, jitted apart: `collect(state, key) -> batch` (rollout + GAE) and
    `update(state, batch, key)` (the PPO epochs on that batch)."""
    mesh = sharding.env_mesh([device])
    collect = jax.jit(lambda st, k: ppo.collect_batch(env, cfg.ppo, st, k, mesh)[4])
    update = jax.jit(
        lambda st, b, k: ppo.ppo_update(st.params, st.opt_state, st.learning_rate, b, k, cfg.ppo, mesh)
    )
    return collect, update


def bench_split(env: Any, cfg: TaskConfig, device: jax.Device, iterations: int, seed: int) -> dict:
    """Where an iteration's time goes: its two halves jitted apart, each timed over `iterations` calls.

    collect = rollout (env steps + actor and critic passes) + GAE (`ppo.collect_batch`); update = the
    epochs x minibatches of `ppo.ppo_update` on that batch. Their sum exceeds the fused iteration by
    what fusing saves (one dispatch, the batch kept on chip).
    """
    state = _fresh_state(env, cfg, device, seed)
    collect, update = split_halves(env, cfg, device)
    key = jax.random.PRNGKey(seed + 1)
    batch = jax.block_until_ready(collect(state, key))  # compile + warm-up
    jax.block_until_ready(update(state, batch, key))

    def timed(fn: Callable[[], Any]) -> float:
        start = time.perf_counter()
        for _ in range(iterations):
            jax.block_until_ready(fn())
        return (time.perf_counter() - start) / iterations

    return {
        "collect_s": timed(lambda: collect(state, key)),
        "update_s": timed(lambda: update(state, batch, key)),
    }


def profile_train(env: Any, cfg: TaskConfig, device: jax.Device, out: Path, seed: int) -> dict:
    """A `jax.profiler` trace (TensorBoard / Perfetto) of three training iterations after a warm-up one."""
    state = _fresh_state(env, cfg, device, seed)
    iterate = ppo.make_train_iteration(env, cfg.ppo, devices=[device])
    state, metrics = iterate(state)
    jax.device_get(metrics)
    with jax.profiler.trace(str(out)):
        for _ in range(3):
            state, metrics = iterate(state)
            jax.device_get(metrics)
    # One file: the trace's folder tree is deeper than some copy tools carry.
    packed = out.with_name(out.name + ".tar.gz")
    with tarfile.open(packed, "w:gz") as tar:
        tar.add(out, arcname=out.name)
    return {"profile_dir": out.name, "profile_archive": packed.name}


def bench_peer(env: Any, cfg: TaskConfig, device: jax.Device, iterations: int, seed: int) -> dict:
    """rsl-rl-lib's OnPolicyRunner on the same JAX env: env steps/s over `iterations` iterations."""
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    import torch
    from rsl_rl.runners import OnPolicyRunner

    from rsl_rl_adapter import JaxVecEnv, rsl_rl_mismatches, rsl_rl_train_cfg

    torch.manual_seed(seed)
    vec_env = JaxVecEnv(env, jax.random.PRNGKey(seed), device)
    on_cuda = vec_env.device.startswith("cuda")
    if on_cuda:
        torch.cuda.set_device(vec_env.device)
        torch.cuda.reset_peak_memory_stats()
    env_compile_s = vec_env.compile()
    with contextlib.redirect_stdout(io.StringIO()):  # it prints both models
        runner = OnPolicyRunner(vec_env, rsl_rl_train_cfg(cfg.ppo, seed), log_dir=None, device=vec_env.device)

    split: list[tuple[float, float]] = []
    log = runner.logger.log

    def record(**kwargs: Any) -> None:
        split.append((kwargs["collect_time"], kwargs["learn_time"]))
        log(**kwargs)

    runner.logger.log = record

    def sync() -> None:
        if on_cuda:
            torch.cuda.synchronize()

    start = time.perf_counter()
    runner.learn(num_learning_iterations=1)
    sync()
    first_s = time.perf_counter() - start
    start = time.perf_counter()
    runner.learn(num_learning_iterations=iterations)
    sync()
    elapsed = time.perf_counter() - start
    timed = split[1:]
    row = {
        "rsl_rl_steps_per_s": env.num_envs * cfg.ppo.num_steps_per_env * iterations / elapsed,
        "rsl_rl_env_compile_s": env_compile_s,
        "rsl_rl_first_iteration_s": first_s,
        "rsl_rl_collection_s": sum(c for c, _ in timed) / len(timed),
        "rsl_rl_update_s": sum(u for _, u in timed) / len(timed),
        "rsl_rl_learning_rate": float(runner.alg.learning_rate),
        "rsl_rl_config_mismatches": rsl_rl_mismatches(cfg.ppo),
        "rsl_rl_torch_peak_gpu_mem_gb": torch.cuda.max_memory_allocated() / GB if on_cuda else None,
        "jax_peak_gpu_mem_gb_after_peer": jax_peak_gb(device),
    }
    del runner, vec_env
    if on_cuda:
        torch.cuda.empty_cache()
    return row


# --------------------------------------------------------------------------------------------- report


def _fmt(value: Any, digits: int = 0) -> str:
    if value is None:
        return "-"
    return f"{value:,.{digits}f}"


def print_table(result: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    if not console.is_terminal:  # a log file or pipe: do not squeeze the table into 80 columns
        console = Console(width=160)
    table = Table(title=f"aerloco throughput on {result['device_kind']} ({result['commit']}), env steps/s")
    headers = ("envs", "ceiling", "ceiling noise", "train", "collect s", "update s", "rsl_rl", "train/rsl_rl")
    headers += ("rsl_rl collect s", "rsl_rl update s")
    for name in (*headers, "compile s", "peak JAX GB", "peak torch GB"):
        table.add_column(name, justify="right")
    for run in result["runs"]:
        train, peer = run.get("train_steps_per_s"), run.get("rsl_rl_steps_per_s")
        table.add_row(
            str(run["num_envs"]),
            _fmt(run.get("ceiling_steps_per_s")),
            _fmt(run.get("ceiling_noise_steps_per_s")),
            _fmt(train),
            _fmt(run.get("collect_s"), 3),
            _fmt(run.get("update_s"), 3),
            _fmt(peer),
            f"{train / peer:.2f}x" if train and peer else "-",
            _fmt(run.get("rsl_rl_collection_s"), 3),
            _fmt(run.get("rsl_rl_update_s"), 3),
            _fmt(run.get("compile_s"), 1),
            _fmt(run.get("peak_gpu_mem_gb"), 2),
            _fmt(run.get("rsl_rl_torch_peak_gpu_mem_gb"), 2),
        )
    console.print(table)
    for run in result["runs"]:
        for phase, err in run.get("errors", {}).items():
            console.print(f"[red]{run['num_envs']} envs, {phase} failed:[/red] {err}")


# Settings that must agree for the rows of an existing results file to be kept beside new ones.
SAME_SETUP = ("device_kind", "jax_version", "task", "preset", "overrides", "iterations", "ceiling_steps")


def earlier_runs(path: Path, result: dict, num_envs: list[int]) -> list[dict]:
    """Rows of an existing `path` with the same setup and other env counts (so runs can be split over
    several invocations); none if the file is absent, unreadable or of another setup."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if any(old.get(k) != result[k] for k in SAME_SETUP):
        print(f"note: {path} holds another setup; it is replaced")
        return []
    return [run for run in old.get("runs", []) if run.get("num_envs") not in num_envs]


def result_path(
    out: Path,
    card: str,
    commit: str,
    ceiling_only: bool,
    overrides: Sequence[str] = (),
    tags: Sequence[str] = (),
) -> Path:
    """`<card>-<commit>.json`; a `--ceiling-only` run writes beside it (`-ceiling`), never over it,
    and each physics variant to its own file (`-ceiling-joint_limits-false`, `-joint_limits-false`,
    then any `tags`: `-fixed-solver-loop`), so the variants of one commit sit side by side."""
    suffix = variant_suffix(overrides) + "".join(f"-{tag}" for tag in tags)
    return out / f"{card}-{commit}{'-ceiling' if ceiling_only else ''}{suffix}.json"


def write_result(path: Path, result: dict, earlier: list[dict]) -> dict:
    merged = dict(result, runs=sorted(earlier + result["runs"], key=lambda run: run["num_envs"]))
    write_json(path, merged)
    return merged


# --------------------------------------------------------------------------------------------- main


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--num-envs", type=parse_num_envs, default=[4096, 16384], help="comma list, e.g. 4096,16384"
    )
    p.add_argument("--iterations", type=int, default=10, help="timed training iterations (ours and rsl_rl's)")
    p.add_argument("--skip-peer", action="store_true", help="skip the rsl-rl-lib run")
    p.add_argument(
        "--ceiling-only", action="store_true", help="time the env step alone, no training: physics variants"
    )
    p.add_argument(
        "--profile", type=Path, help="also write a jax.profiler trace per env count under this folder"
    )
    p.add_argument("--task", default="go2-aer")
    p.add_argument("--preset", default="seed")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config override, repeatable"
    )
    p.add_argument("--ceiling-steps", type=int, default=100, help="env steps in the scanned ceiling jit")
    p.add_argument("--ceiling-repeats", type=int, default=3, help="timed calls of the ceiling jit")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--fixed-solver-loop",
        action="store_true",
        help="probe: MJX's Newton loop as a scan of its cap (benchmarks/solver_loop.py)",
    )
    p.add_argument(
        "--tag", default="", help="appended to the file name, e.g. the XLA_FLAGS variant it ran under"
    )
    p.add_argument("--commit", help="commit to name the results by (default: git rev-parse --short HEAD)")
    p.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results", help="folder of the JSON")
    args = p.parse_args(argv)
    if args.tag and not re.fullmatch(r"[A-Za-z0-9_.-]+", args.tag):
        p.error(f"--tag {args.tag!r}: letters, digits, '_', '.' and '-' only (it names a file)")
    for name in ("iterations", "ceiling_steps", "ceiling_repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    return args


def bench_training(
    args: argparse.Namespace, env: Any, cfg: TaskConfig, device: jax.Device, row: dict, card: str
) -> None:
    """The phases after the ceiling: our training, its split, the optional trace and the peer."""
    guarded("train", row, partial(bench_train, env, cfg, device, args.iterations, args.seed))
    print(f"   train   {_fmt(row['train_steps_per_s'])} steps/s (compile {_fmt(row['compile_s'], 1)} s)")
    guarded("split", row, partial(bench_split, env, cfg, device, args.iterations, args.seed))
    print(f"   split   collect {_fmt(row.get('collect_s'), 3)} s + update {_fmt(row.get('update_s'), 3)} s")
    if args.profile:
        trace = args.profile / f"{card}-{env.num_envs}"
        guarded("profile", row, partial(profile_train, env, cfg, device, trace, args.seed))
    if not args.skip_peer:
        guarded("rsl_rl", row, partial(bench_peer, env, cfg, device, args.iterations, args.seed))
        print(f"   rsl_rl  {_fmt(row['rsl_rl_steps_per_s'])} steps/s", flush=True)


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    try:
        first = task_config(args, args.num_envs[0])  # fail on a bad --set before any compilation
    except ConfigError as err:
        raise SystemExit(f"error: {err}") from None
    device = jax.devices()[0]
    commit, dirty = git_commit()
    if args.commit:  # a copy of the tree whose .git is absent or stale: its state says nothing
        commit, dirty = args.commit, None
    result = {
        "card": card_name(device.device_kind),
        "device_kind": device.device_kind,
        "platform": device.platform,
        "commit": commit,
        "dirty": dirty,
        "jax_version": jax.__version__,
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "versions": {p: version(p) for p in ("jaxlib", "mujoco", "mujoco-mjx", "torch", "rsl-rl-lib")},
        "argv": portable_argv(sys.argv if argv is None else argv),
        "task": args.task,
        "preset": args.preset,
        "overrides": args.set,
        "iterations": args.iterations,
        "ceiling_steps": args.ceiling_steps,
        "ceiling_repeats": args.ceiling_repeats,
        "ceiling_only": args.ceiling_only,
        "fixed_solver_loop": args.fixed_solver_loop,
        "tag": args.tag,
        "env": {k: os.environ.get(k) for k in ("XLA_PYTHON_CLIENT_PREALLOCATE", "XLA_FLAGS")},
        "jax_compilation_cache_dir": jax.config.jax_compilation_cache_dir,
        "ppo": to_dict(first.ppo),
        "runs": [],
    }
    probe = (["fixed-solver-loop"] if args.fixed_solver_loop else []) + ([args.tag] if args.tag else [])
    path = result_path(args.out, result["card"], commit, args.ceiling_only, args.set, probe)
    if args.fixed_solver_loop:
        from solver_loop import fixed_trip_solver

        fixed_trip_solver(first.env.physics.solver_iterations)
    earlier = earlier_runs(path, result, args.num_envs)
    merged = result
    for num_envs in args.num_envs:
        cfg = task_config(args, num_envs)
        print(f"== {num_envs} envs on {device.device_kind}", flush=True)
        row: dict = {"num_envs": num_envs, "ceiling_steps_per_s": None, "train_steps_per_s": None}
        row.update(rsl_rl_steps_per_s=None, compile_s=None, peak_gpu_mem_gb=None)
        row["date"] = datetime.now(UTC).isoformat(timespec="seconds")
        env = build_env(cfg)
        guarded(
            "ceiling",
            row,
            partial(
                bench_ceiling, env, device, args.ceiling_steps, args.ceiling_repeats, args.seed,
                noise_std=cfg.ppo.init_noise_std,
            ),
        )  # fmt: skip
        print(
            f"   ceiling {_fmt(row['ceiling_steps_per_s'])} steps/s "
            f"(N(0, {cfg.ppo.init_noise_std:g}) actions: {_fmt(row.get('ceiling_noise_steps_per_s'))})",
            flush=True,
        )
        if not args.ceiling_only:
            bench_training(args, env, cfg, device, row, result["card"])
        result["runs"].append(row)
        merged = write_result(path, result, earlier)  # after every size, so a cut-off run keeps the rest
        del env
    print_table(merged)
    print(f"wrote {path}")
    return merged


if __name__ == "__main__":
    main()
