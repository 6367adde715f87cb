"""A probe of the Newton loop's cost on the GPU: MJX's solver loop as a scan of a fixed trip count.

MJX 3.17 runs the constraint solver as a `jax.lax.while_loop` whose condition is data-dependent (the
batch's slowest env's convergence, NOTES #47). On a GPU, XLA copies such a loop's predicate back to the
host on every trip unless the loop runs inside a command buffer, so a control step of 4 substeps pays
about 20 round trips between host and card. A scan of the cap's length runs the same body with the
same per-env masking (under `vmap` the batched while loop also computes every env's body on every
trip and keeps each env's old state once it has converged), but its trip count is known, so no
predicate needs reading back. For a batch that runs to the cap, as every moving batch does, the work
is the same and only the round trips differ; a batch that would stop early pays the extra trips.

This replaces the solver module's reference to `jax` for the whole process: measurement only, never
imported by the package. Call `fixed_trip_solver(4)` before any env is built or stepped.
"""

from __future__ import annotations

from types import SimpleNamespace

import jax
from mujoco.mjx._src import solver


def fixed_trip_while_loop(trips: int):
    """`jax.lax.while_loop` as a scan of `trips` steps that stop changing the state once `cond` fails.

    Equal to the while loop wherever `cond` becomes false within `trips` trips (MJX's solver caps
    its own loop at `opt.iterations`, so `trips` = that cap)."""

    def while_loop(cond_fun, body_fun, init_val):
        def trip(val, _):
            return jax.lax.cond(cond_fun(val), body_fun, lambda v: v, val), None

        return jax.lax.scan(trip, init_val, None, length=trips)[0]

    return while_loop


def fixed_trip_solver(trips: int) -> None:
    """Makes MJX's solver loop a scan of `trips` (its `opt.iterations`) for the rest of the process."""
    lax = SimpleNamespace(**{k: getattr(jax.lax, k) for k in dir(jax.lax) if not k.startswith("__")})
    lax.while_loop = fixed_trip_while_loop(trips)
    shim = {k: getattr(jax, k) for k in dir(jax) if not k.startswith("__")}
    solver.jax = SimpleNamespace(**{**shim, "lax": lax})


def restore_solver() -> None:
    solver.jax = jax
