"""benchmarks/solver_loop.py: the fixed-trip Newton loop steps the same physics as MJX's while loop."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import mujoco  # noqa: E402
from mujoco import mjx  # noqa: E402

from aerloco.robots import GO2, PhysicsConfig, build_model  # noqa: E402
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


def _dropped_and_kicked(robot, num_envs: int) -> tuple[mjx.Model, mjx.Data]:
    """`num_envs` Go2s in the standing pose, 5 cm up, each with its own random joint velocities: a
    moving batch, whose envs need different numbers of Newton trips as they land (#47)."""
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[robot.qpos_adr] = robot.default_joint_pos_rad
    d.qpos[2] = 0.38
    data = jax.vmap(lambda v: mjx.put_data(m, d).replace(qvel=v))(
        jax.random.normal(jax.random.PRNGKey(0), (num_envs, m.nv))
    )
    return mjx.put_model(m), data


def _fall(mx: mjx.Model, data: mjx.Data, steps: int) -> mjx.Data:
    step = jax.jit(jax.vmap(lambda d: jax.lax.fori_loop(0, steps, lambda _, x: mjx.step(mx, x), d)))
    return step(data)


def _primitives(mx: mjx.Model, data: mjx.Data) -> set[str]:
    jaxpr = jax.make_jaxpr(jax.vmap(lambda d: mjx.step(mx, d)))(data)
    return {str(eqn.primitive) for eqn in jaxpr.jaxpr.eqns}


def test_the_fixed_loop_steps_the_same_physics_as_the_while_loop():
    physics = PhysicsConfig(solver_iterations=4)
    robot = build_model(GO2, physics)
    mx, data = _dropped_and_kicked(robot, 4)
    reference = _fall(mx, data, 40)  # 0.2 s: the feet strike the floor
    assert "while" in _primitives(mx, data)  # MJX's Newton loop (the only while loop of a step)
    fixed_trip_solver(physics.solver_iterations)
    try:
        assert "while" not in _primitives(mx, data)  # the probe replaced it
        probe = _fall(mx, data, 40)
    finally:
        restore_solver()
    # The same arithmetic in another loop form: XLA may fuse it differently, so equal to float32
    # rounding, not bit for bit. (A 2-trip probe of this batch diverges to NaN: the check has teeth.)
    np.testing.assert_allclose(probe.qvel, reference.qvel, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(probe.qpos, reference.qpos, rtol=1e-5, atol=1e-5)
