"""Names and writes benchmark result files, without importing JAX (a parent process of a timed run
must not set up the accelerator, or change its allocator settings, before its child does)."""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from pathlib import Path


def card_name(device_kind: str) -> str:
    """Short lowercase card name: "NVIDIA H100 80GB HBM3" -> "h100", "NVIDIA H200" -> "h200", "cpu"."""
    kind = device_kind.lower().replace("nvidia", " ")
    match = re.search(r"\b([a-z]+\d+[a-z]*)\b", kind)
    if match:
        return match.group(1)
    return re.sub(r"[^a-z0-9]+", "-", kind).strip("-") or "unknown"


def variant_suffix(overrides: Iterable[str]) -> str:
    """`["env.physics.joint_limits=false"]` -> `-joint_limits-false`: the file-name part of a run's
    `--set` overrides, so the variants of one commit sit side by side instead of overwriting."""
    parts = []
    for override in overrides:
        key, _, value = override.partition("=")
        parts.append(re.sub(r"[^A-Za-z0-9_.]+", "-", f"{key.split('.')[-1]}-{value}").strip("-"))
    return "".join("-" + part for part in parts)


def write_json(path: Path, doc: dict) -> None:
    """Writes `doc` through a temporary file and a rename, so an interrupted run leaves the old file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(path)
