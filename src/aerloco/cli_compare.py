"""The `compare` command: results.json files' CoT against a reference's, per speed, without simulating."""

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


def _print_rows(console, title: str, columns: tuple[str, ...], rows) -> None:
    """One right-aligned rich table of already formatted cells."""
    from rich.table import Table

    table = Table(title=title)
    for col in columns:
        table.add_column(col, justify="right")
    for row in rows:
        table.add_row(*row)
    console.print(table)


def _print_table(console, title: str, comparisons) -> None:
    from aerloco.analysis.report import _fmt

    columns = (
        "cmd m/s",
        "v_x m/s",
        "CoT",
        "ref CoT",
        "change",
        "ref CoT at this v_x",
        "change at v_x",
        "both track",
    )
    rows = (
        (
            f"{c.command_vx:.2f}",
            f"{c.measured_vx:.3f}",
            _fmt(c.cot, 3),
            _fmt(c.reference_cot, 3),
            _pct(c.change),
            _fmt(c.reference_cot_at_measured, 3),
            _pct(c.change_at_measured),
            "yes" if c.both_track else "no",
        )
        for c in comparisons
    )
    _print_rows(console, title, columns, rows)


def _span(low: float, high: float) -> str:
    """How a verdict names the judged speeds: all of them where no --range was given."""
    return "of the sweep" if math.isinf(low) and math.isinf(high) else f"from {low:g} to {high:g} m/s"


def _verdict(kept, low: float, high: float) -> tuple[bool, str]:
    from aerloco.analysis.compare import misses

    span = _span(low, high)
    if not kept:
        return False, f"no speed {span} where both track"
    above = misses(kept)
    at_speed = ", ".join(f"{c.command_vx:g} ({_pct(c.change_at_measured)})" for c in misses(kept, True))
    tail = f"; at the same measured speed above at {at_speed}" if at_speed else ""
    if not above:
        return True, f"below the reference at every speed {span} where both track ({len(kept)}){tail}"
    listed = ", ".join(f"{c.command_vx:g} ({_pct(c.change)})" for c in above)
    return False, f"not below the reference at every speed {span} where both track: above at {listed}{tail}"


def _print_spread(console, title: str, spreads) -> None:
    from aerloco.analysis.report import _fmt

    columns = ("cmd m/s", "ref CoT", "counted", "cheaper", "mean change", "lowest", "highest")
    rows = (
        (
            f"{s.command_vx:.2f}",
            _fmt(s.reference_cot, 3),
            f"{len(s.changes)} of {s.policies}",
            f"{s.cheaper} of {len(s.changes)}",
            _pct(s.mean),
            _pct(s.lowest),
            _pct(s.highest),
        )
        for s in spreads
    )
    _print_rows(console, title, columns, rows)


def cmd_compare(args: argparse.Namespace) -> int:
    """Prints the per-speed table and whether each policy is the cheaper at every counted speed.

    With one policy, its table; with several (seeds), each one's verdict and the spread per speed.
    With --reference-seeds, against the reference's seeds pooled per speed (`pooled_reference`).
    """
    from rich.console import Console

    from aerloco.analysis.compare import compare_cot, counted, pooled_reference, spread
    from aerloco.analysis.report import load_results

    _positive("--max-error", args.max_error)
    low, high = parse_range(args.range) if args.range else (-math.inf, math.inf)
    policies = [load_results(results_file(p)) for p in args.results]
    seeds = [load_results(results_file(p)) for p in [args.reference, *args.reference_seeds]]
    name = seeds[0].policy
    reference = seeds[0].speeds
    if len(seeds) > 1:
        name = f"the {args.pool} of {len(seeds)} seeds of {name}"
        reference = pooled_reference([s.speeds for s in seeds], args.pool)
    per_policy = [compare_cot(p.speeds, reference, args.max_error) for p in policies]
    console = Console()
    verdicts = [_verdict(counted(cs, low, high), low, high) for cs in per_policy]
    if len(policies) == 1:
        _print_table(console, f"{policies[0].policy} against {name}", per_policy[0])
        console.print(verdicts[0][1], highlight=False, soft_wrap=True)  # one line, for grep
    else:
        for path, (_, line) in zip(args.results, verdicts, strict=True):
            console.print(f"{path}: {line}", highlight=False, soft_wrap=True)
        _print_spread(console, f"{len(policies)} policies against {name}", spread(per_policy, low, high))
        passed = f"{sum(below for below, _ in verdicts)} of {len(policies)}"
        line = f"{passed} below the reference at every speed {_span(low, high)} where both track"
        console.print(line, highlight=False, soft_wrap=True)
    return 1 if args.check and not all(below for below, _ in verdicts) else 0


def add_commands(sub) -> None:
    p = sub.add_parser(
        "compare", help="CoT of results.json files against a reference's, per speed (no simulation)"
    )
    p.add_argument(
        "results",
        metavar="RESULTS",
        nargs="+",
        help="results.json of the policy, or its folder; several (seeds) for their spread per speed",
    )
    p.add_argument("reference", metavar="REFERENCE", help="results.json of the reference, or its folder")
    p.add_argument(
        "--reference-seeds",
        nargs="+",
        default=[],
        metavar="SEED",
        help="more seeds of the reference (results.json or folders), pooled with it per speed by --pool",
    )
    p.add_argument(
        "--pool",
        choices=("mean", "cheapest"),  # analysis.compare.POOLS as a literal, as --max-error's default
        default="mean",
        help="how the reference's seeds make one reference: their mean CoT, or the cheapest seed's "
        "(default %(default)s); a speed counts only where every seed tracks",
    )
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
        "--check",
        action="store_true",
        help="exit 1 unless every policy is the cheaper at every counted speed",
    )
    p.set_defaults(func=cmd_compare)
