"""A run's training record, for folders that leave the machine (policies/, results/): config.yaml,
metrics.jsonl (thinned), run.json (no machine paths) and the training curves; never the weights."""

from __future__ import annotations

import json
from pathlib import Path

RECORD_ROWS = 250  # metrics rows a published record keeps: a long run's full log is megabytes


def thin_rows(rows: list[dict], limit: int) -> list[dict]:
    """Every k-th row (k the smallest that keeps at most `limit`), and always the last."""
    k = -(-len(rows) // limit)
    kept = rows[::k]
    return kept if kept[-1] is rows[-1] else kept[: limit - 1] + [rows[-1]]


def read_rows(path: Path) -> list[dict]:
    """metrics.jsonl's rows; [] where the file is missing."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def portable_run_info(info: dict) -> dict:
    """run.json with every command line's absolute paths cut to their last component."""
    from aerloco.runner import portable_argv

    info = dict(info, argv=portable_argv(info.get("argv", [])))
    if "resumes" in info:
        info["resumes"] = [dict(r, argv=portable_argv(r.get("argv", []))) for r in info["resumes"]]
    return info


def write_training_record(
    source: Path, out: Path, title: str, copy_config: bool = True, last_iteration: int | None = None
) -> list[Path]:
    """Writes `source`'s training record into `out` and returns the files written.

    The curves are drawn from every row of `source`'s metrics.jsonl up to `last_iteration` (all where
    None), the copy keeps RECORD_ROWS of them. Writing a folder's record into itself only redraws its
    curves: its files are already the record.
    """
    from aerloco.analysis.plots import plot_training_curves
    from aerloco.checkpoint import atomic_write_bytes

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    in_place = source.resolve() == out.resolve()
    rows = read_rows(source / "metrics.jsonl")
    if last_iteration is not None:
        rows = [r for r in rows if r.get("iteration", 0) <= last_iteration]
    if not in_place:
        if copy_config and (source / "config.yaml").is_file():
            atomic_write_bytes(out / "config.yaml", (source / "config.yaml").read_bytes())
            written.append(out / "config.yaml")
        if rows:
            record = "".join(json.dumps(r) + "\n" for r in thin_rows(rows, RECORD_ROWS))
            atomic_write_bytes(out / "metrics.jsonl", record.encode())
            written.append(out / "metrics.jsonl")
        if (source / "run.json").is_file():  # card, commit, versions, command lines
            info = portable_run_info(json.loads((source / "run.json").read_text()))
            atomic_write_bytes(out / "run.json", json.dumps(info, indent=1).encode())
            written.append(out / "run.json")
    if rows:
        written.append(plot_training_curves(rows, out / "training_curves.png", title=title))
    return written
