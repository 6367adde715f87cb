"""benchmarks/solver_loop.py: the fixed-trip Newton loop solves the same contacts as MJX's while loop."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import mujoco  # noqa: E402
from mujoco import mjx  # noqa: E402
from mujoco.mjx._src import solver  # noqa: E402

from solver_loop import fixed_trip_solver, fixed_trip_while_loop, restore_solver  # noqa: E402


def test_the_fixed_loop_stops_changing_the_state_where_the_while_loop_stops():
    # x -> x + 1 while x < 3: from 0 the while loop stops at 3; 5 fixed trips must also end at 3, and
    # a batch (vmap) whose members stop at different trips must end where each one's while loop does.
    def cond(x):
        return x < 3

    def body(x):
        return x + 1

    loop = fixed_trip_while_loop(5)
    assert int(loop(cond, body, jnp.int32(0))) == 3
    starts = jnp.array([0, 2, 4], jnp.int32)
    fixed = jax.vmap(lambda x: loop(cond, body, x))(starts)
    batched_while = jax.vmap(lambda x: jax.lax.while_loop(cond, body, x))(starts)
    assert fixed.tolist() == batched_while.tolist() == [3, 3, 4]


# Two boxes tumbling onto a plane and each other: contacts that need several Newton trips, in a model
# that compiles in seconds (the robot's step takes a minute to compile on 2 cores).
BOXES = """
<mujoco>
  <option timestep="0.005" iterations="4" ls_iterations="3"/>
  <worldbody>
    <geom type="plane" size="2 2 0.1"/>
    <body pos="0 0 0.3"><freejoint/><geom type="box" size="0.1 0.07 0.05" mass="2"/></body>
    <body pos="0.05 0 0.55"><freejoint/><geom type="box" size="0.06 0.1 0.04" mass="1"/></body>
  </worldbody>
</mujoco>
"""


def _tumbling(num_envs: int) -> tuple[mjx.Model, mjx.Data]:
    """`num_envs` copies of BOXES, each thrown with its own random velocities."""
    m = mujoco.MjModel.from_xml_string(BOXES)
    d = mujoco.MjData(m)
    qvel = 2.0 * jax.random.normal(jax.random.PRNGKey(0), (num_envs, m.nv))
    return mjx.put_model(m), jax.vmap(lambda v: mjx.put_data(m, d).replace(qvel=v))(qvel)


def _landed(mx: mjx.Model, data: mjx.Data, steps: int) -> mjx.Data:
    step = jax.jit(jax.vmap(lambda d: jax.lax.fori_loop(0, steps, lambda _, x: mjx.step(mx, x), d)))
    return step(data)


def _solve(mx: mjx.Model, data: mjx.Data) -> np.ndarray:
    """The constraint solve of each env's last step, again (not jitted: the solver alone runs eagerly
    in about a second, where compiling a step takes 20 s); its accelerations [N, nv]."""
    return np.asarray(jax.vmap(lambda d: solver.solve(mx, d))(data).qacc)


def _primitives(mx: mjx.Model, data: mjx.Data) -> set[str]:
    jaxpr = jax.make_jaxpr(jax.vmap(lambda d: solver.solve(mx, d)))(data)
    return {str(eqn.primitive) for eqn in jaxpr.jaxpr.eqns}


def test_the_fixed_loop_solves_the_same_contacts_as_the_while_loop():
    mx, data = _tumbling(8)
    # 0.3 s: the boxes lie on the floor and on each other. The step's data keep the inputs of its last
    # solve (the constraint rows, the smooth and warm-start accelerations), so solving again gives
    # back that step's accelerations.
    landed = _landed(mx, data, 60)
    np.testing.assert_allclose(_solve(mx, landed), landed.qacc, rtol=1e-5, atol=1e-3)
    # Warm-started, resting contacts converge in one trip. Started cold (from the accelerations
    # without contact forces), 2 of these 8 envs need a second trip, for which the batch's loop runs
    # on; the other 6 must keep their one-trip answer through all of the probe's four.
    cold = landed.replace(qacc_warmstart=landed.qacc_smooth)
    reference = _solve(mx, cold)
    assert "while" in _primitives(mx, cold)  # MJX's Newton loop
    fixed_trip_solver(int(mx.opt.iterations))
    try:
        assert "while" not in _primitives(mx, cold)  # the probe replaced it
        probe = _solve(mx, cold)
        fixed_trip_solver(1)  # one trip: a different solve, which the comparison must tell apart
        short = _solve(mx, cold)
    finally:
        restore_solver()
    # The same arithmetic in another loop form: equal to float32 rounding (bit for bit on the CPU).
    np.testing.assert_allclose(probe, reference, rtol=1e-5, atol=1e-3)
    assert not np.allclose(short, reference, rtol=1e-5, atol=1e-3)
