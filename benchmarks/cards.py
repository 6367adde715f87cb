"""Short card names for benchmark result files, without importing JAX (a parent process of a timed run
must not set up the accelerator, or change its allocator settings, before its child does)."""

from __future__ import annotations

import re


def card_name(device_kind: str) -> str:
    """Short lowercase card name: "NVIDIA H100 80GB HBM3" -> "h100", "NVIDIA H200" -> "h200", "cpu"."""
    kind = device_kind.lower().replace("nvidia", " ")
    match = re.search(r"\b([a-z]+\d+[a-z]*)\b", kind)
    if match:
        return match.group(1)
    return re.sub(r"[^a-z0-9]+", "-", kind).strip("-") or "unknown"
