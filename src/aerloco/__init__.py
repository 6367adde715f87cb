"""aerloco: energy-efficient quadruped locomotion with Adaptive Energy Regularization on MuJoCo MJX."""

import importlib.util
import os

__version__ = "0.1.0"


def _avoid_cpu_scheduler_deadlock() -> None:
    """XLA's concurrency-optimised CPU scheduler deadlocks on the MJX step with >= 256 envs (jaxlib 0.10.2,
    2-core CPU: the step never returns, 0% CPU). Turned off before JAX starts its backend, on machines
    without a CUDA plugin only (an XLA build that lacks the flag would refuse to start); a user's own
    XLA_FLAGS entry wins."""
    flag = "--xla_cpu_enable_concurrency_optimized_scheduler"
    has_cuda = any(importlib.util.find_spec(p) for p in ("jax_cuda13_plugin", "jax_cuda12_plugin"))
    if not has_cuda and flag not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {flag}=false".strip()


_avoid_cpu_scheduler_deadlock()
