"""The `compare` command: one results.json's CoT against another's, per speed, without simulating."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from aerloco.cli_eval import _positive
from aerloco.config import ConfigError


def parse_range(text: str) -> tuple[float, float]:
    """`0.5:2.5` -> (0.5, 2.5), m/s."""
    try:
        low, high = (float(x) for x in text.split(":"))
    except ValueError:
        raise ConfigError(f"--range {text!r} is not LOW:HIGH in m/s, e.g. 0.5:2.5") from None
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ConfigError(f"--range {text!r}: LOW and HIGH must be finite with LOW <= HIGH")
    return low, high


def results_file(path: str) -> Path:
    """A results.json, or a folder holding one."""
    p = Path(path)
    p = p / "results.json" if p.is_dir() else p
    if not p.is_file():
        raise ConfigError(f"no results file at {path} (give a results.json or a folder holding one)")
    return p


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.1f} %"


def _print_table(console, title: str, comparisons) -> None:
    from rich.table import Table

    from aerloco.analysis.report import _fmt

    table = Table(title=title)
    for col in (
        "cmd m/s",
        "v_x m/s",
        "CoT",
        "ref CoT",
        "change",
        "ref CoT at this v_x",
        "change at v_x",
        "both track",
    ):
        table.add_column(col, justify="right")
    for c in comparisons:
        table.add_row(
            f"{c.command_vx:.2f}",
            f"{c.measured_vx:.3f}",
            _fmt(c.cot, 3),
            _fmt(c.reference_cot, 3),
            _pct(c.change),
            _fmt(c.reference_cot_at_measured, 3),
            _pct(c.change_at_measured),
            "yes" if c.both_track else "no",
        )
    console.print(table)


def _verdict(kept, low: float, high: float) -> tuple[bool, str]:
    from aerloco.analysis.compare import misses

    span = f"from {low:g} to {high:g} m/s"
    if not kept:
        return False, f"no speed {span} where both track"
    above = misses(kept)
    at_speed = ", ".join(f"{c.command_vx:g} ({_pct(c.change_at_measured)})" for c in misses(kept, True))
    tail = f"; at the same measured speed above at {at_speed}" if at_speed else ""
    if not above:
        return True, f"below the reference at every speed {span} where both track ({len(kept)}){tail}"
    listed = ", ".join(f"{c.command_vx:g} ({_pct(c.change)})" for c in above)
    return False, f"not below the reference at every speed {span} where both track: above at {listed}{tail}"


def cmd_compare(args: argparse.Namespace) -> int:
    """Prints the per-speed table and whether the policy is the cheaper at every counted speed."""
    from rich.console import Console

    from aerloco.analysis.compare import compare_cot, counted
    from aerloco.analysis.report import load_results

    _positive("--max-error", args.max_error)
    low, high = parse_range(args.range) if args.range else (-math.inf, math.inf)
    policy = load_results(results_file(args.results))
    reference = load_results(results_file(args.reference))
    comparisons = compare_cot(policy.speeds, reference.speeds, args.max_error)
    console = Console()
    _print_table(console, f"{policy.policy} against {reference.policy}", comparisons)
    below, line = _verdict(counted(comparisons, low, high), low, high)
    console.print(line, highlight=False, soft_wrap=True)  # one line, for grep
    return 1 if args.check and not below else 0


def add_commands(sub) -> None:
    p = sub.add_parser(
        "compare", help="CoT of one results.json against another's, per speed (reads results, no simulation)"
    )
    p.add_argument("results", metavar="RESULTS", help="results.json of the policy, or its folder")
    p.add_argument("reference", metavar="REFERENCE", help="results.json of the reference, or its folder")
    p.add_argument("--range", metavar="LOW:HIGH", help="commanded speeds to judge, m/s (default: all)")
    p.add_argument(
        "--max-error",
        type=float,
        # analysis.compare.DEFAULT_MAX_ERROR_MPS, the project's tracking requirement, as a literal: importing
        # the analysis package to build the parser would make every command start 0.4 s slower.
        default=0.15,
        metavar="M_PER_S",
        help="a speed counts where both track within this error with no fall (default %(default)s)",
    )
    p.add_argument(
        "--check", action="store_true", help="exit 1 unless the policy is the cheaper at every counted speed"
    )
    p.set_defaults(func=cmd_compare)
