"""The batched MJX env: agreement with MuJoCo C, standing, terminations, resets, determinism."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from aerloco.analysis.rollout import eval_env_config
from aerloco.envs.commands import sample_command, widen_ranges
from aerloco.envs.config import CommandConfig, CurriculumConfig, EnvConfig, RandomizationConfig
from aerloco.envs.locomotion import LocomotionEnv
from aerloco.rewards.compose import split_terms
from aerloco.rewards.presets import aer_seed, velocity
from aerloco.robots import GO2, PhysicsConfig, build_model


@pytest.fixture(scope="module")
def env(go2_model):
    # 2 s episodes (100 control steps): long enough to stand, short enough to time out within a test.
    # Hips at half scale (the Go1's setting) let one test see a per-joint scale reach the servos.
    cfg = EnvConfig(num_envs=4, episode_length_s=2.0, hip_action_scale_factor=0.5)
    return LocomotionEnv(go2_model, cfg, aer_seed())


@pytest.fixture(scope="module")
def step(env):
    # An eager reset's arrays are uncommitted, a jitted step's are committed to the device: the same
    # shapes under two argument shardings compile twice (30 s each here). Commit both inputs.
    jitted, device = jax.jit(env.step), jax.devices()[0]
    return lambda state, action: jitted(*jax.device_put((state, action), device))


@pytest.mark.parametrize("lag_s", [0.0, 0.02])
def test_mjx_step_matches_mujoco_c(lag_s):
    # In float64 with a converged solver the two implementations agree to round-off: measured 3.9e-12 rad
    # and 1.9e-10 rad/s after 50 steps. float32 (training's precision) gives no machine-independent
    # bound: its solve at the third step differs from float64's by up to 74 rad/s^2 in qacc on one
    # CPU, and after 50 steps the gap was 9.8e-3 rad there against 1.6e-4 rad on another. With lagged
    # servos MJX integrates their filter as MuJoCo does.
    physics = PhysicsConfig(solver_iterations=50, line_search_iterations=20, actuator_lag_s=lag_s)
    robot = build_model(GO2, physics)
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[2] = 0.27
    d.qpos[robot.qpos_adr] = robot.default_joint_pos_rad
    d.act[:] = robot.default_joint_pos_rad[: m.na]
    d.ctrl[:] = robot.default_joint_pos_rad + 0.2 * np.sin(np.arange(12))
    with jax.enable_x64(True):
        mx, dx = mjx.put_model(m), mjx.put_data(m, d)
        mjx_step = jax.jit(mjx.step)
        for _ in range(50):
            mujoco.mj_step(m, d)
            dx = mjx_step(mx, dx)
        qpos, qvel = np.asarray(dx.qpos), np.asarray(dx.qvel)
        act = np.asarray(dx.act)
    assert d.ncon == 4 and qpos.dtype == np.float64
    np.testing.assert_allclose(qpos, d.qpos, atol=1e-8)
    np.testing.assert_allclose(qvel, d.qvel, atol=1e-7)
    np.testing.assert_allclose(act, d.act, atol=1e-10)
    if lag_s:  # 50 steps = 12.5 time constants: the servos have all but reached their targets
        np.testing.assert_allclose(d.act, d.ctrl, atol=1e-5)


def test_lagged_servos_start_each_episode_at_their_target(go2_model):
    lagged = build_model(GO2, PhysicsConfig(actuator_lag_s=0.02))
    env = LocomotionEnv(lagged, EnvConfig(num_envs=2), aer_seed())
    data = env.reset(jax.random.PRNGKey(0)).data
    ctrl = np.asarray(data.ctrl)
    np.testing.assert_array_equal(np.asarray(data.act), ctrl)
    assert np.abs(ctrl - go2_model.default_joint_pos_rad).max() > 0  # the reset's random joint offsets
    # The ideal servos have no activation to set.
    assert env.mx.na == 12 and LocomotionEnv(go2_model, EnvConfig(num_envs=2), aer_seed()).mx.na == 0


def test_zero_action_stands_until_the_time_out(env, step):
    state = env.reset(jax.random.PRNGKey(0))
    heights = []
    for _ in range(99):
        state = step(state, jnp.zeros((4, 12)))
        assert not bool(state.terminated.any() or state.time_out.any())
        heights.append(float(state.data.qpos[:, 2].min()))
    assert min(heights) > 0.2  # standing height is ~0.27 m
    assert state.obs.shape == (4, 48) and state.critic_obs.shape == (4, 56)
    np.testing.assert_allclose(np.asarray(state.memory.foot_contact), 1.0)
    state = step(state, jnp.zeros((4, 12)))
    assert bool(state.time_out.all()) and not bool(state.terminated.any())
    assert int(state.memory.step_count.max()) == 0  # all were reset


def test_actions_set_joint_targets_with_half_scale_at_the_hips(env, step, go2_model):
    state = step(env.reset(jax.random.PRNGKey(2)), jnp.ones((4, 12)))
    assert not bool(state.terminated.any())
    # target = default + scale * action: 0.25 x 0.5 rad at the hips (first of each leg), 0.25 elsewhere.
    expected = go2_model.default_joint_pos_rad + np.array([0.125, 0.25, 0.25] * 4)
    np.testing.assert_allclose(np.asarray(state.data.ctrl), np.broadcast_to(expected, (4, 12)), atol=1e-6)


def test_flipped_robot_terminates_and_is_reset(env, step):
    state = env.reset(jax.random.PRNGKey(1))
    upside_down = jnp.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about x
    qpos = state.data.qpos.at[0, 3:7].set(upside_down).at[0, 2].set(0.05)
    state = state._replace(data=state.data.replace(qpos=qpos))
    state = step(state, jnp.zeros((4, 12)))
    assert state.terminated.tolist() == [True, False, False, False]
    assert not bool(state.time_out.any())
    assert float(state.data.qpos[0, 2]) > 0.2 and int(state.memory.step_count[0]) == 0


def test_nonfinite_env_is_reset_and_counted(env, step):
    state = env.reset(jax.random.PRNGKey(3))
    qvel = state.data.qvel.at[2, 0].set(jnp.nan)
    state = step(state._replace(data=state.data.replace(qvel=qvel)), jnp.zeros((4, 12)))
    assert state.metrics["nonfinite"].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert state.terminated.tolist() == [False, False, True, False]
    assert bool(jnp.isfinite(state.data.qvel).all()) and bool(jnp.isfinite(state.obs).all())
    assert bool(jnp.isfinite(state.reward).all())


def test_diverged_but_finite_env_is_reset_too(env, step):
    # On a GPU in TF32 the solver once produced finite velocities of 1e8 m/s: as harmful as NaN.
    state = env.reset(jax.random.PRNGKey(8))
    qvel = state.data.qvel.at[1, 6].set(1e8)
    state = step(state._replace(data=state.data.replace(qvel=qvel)), jnp.zeros((4, 12)))
    assert state.metrics["nonfinite"].tolist() == [0.0, 1.0, 0.0, 0.0]
    assert float(jnp.abs(state.data.qvel).max()) < 100.0
    assert float(jnp.abs(state.metrics["mech_power_w"]).max()) < 1e4


def test_same_seed_gives_identical_states(env, step):
    def roll(seed):
        s = env.reset(jax.random.PRNGKey(seed))
        for _ in range(3):
            s = step(s, 0.5 * jnp.ones((4, 12)))
        return s

    a, b, c = roll(4), roll(4), roll(5)
    assert all(bool((x == y).all()) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))
    assert not bool((a.data.qpos == c.data.qpos).all())


def test_reward_metrics_cover_every_term(env, step):
    state = step(env.reset(jax.random.PRNGKey(6)), jnp.zeros((4, 12)))
    # First step of an episode with random yaw: no fake foot slip from the template's foot positions
    # (standing still, the slip penalty is ~0: dt * 0.04 * sum |v_foot|^2 with |v_foot| < 0.3 m/s).
    assert float(state.metrics["reward/feet_slip_l2"].min()) > -0.02 * 0.04 * 4 * 0.3**2
    for name in aer_seed().weights:
        assert f"reward/{name}" in state.metrics
    # The energy contribution is dt * 0.5 * R_en with R_en in (0, 1].
    assert 0.0 < float(state.metrics["reward/energy_adaptive"].min()) <= 0.02 * 0.5


def test_one_compiled_step_serves_every_reward_config(env, step, go2_model):
    zero = jnp.zeros((4, 12))
    seed = step(env.reset(jax.random.PRNGKey(6)), zero)
    other = step(env.reset(jax.random.PRNGKey(6), velocity(-1e-3).params()), zero)
    np.testing.assert_array_equal(seed.data.qpos, other.data.qpos)

    def contributions(state, names):
        return sum(np.asarray(state.metrics[f"reward/{n}"]) for n in names)

    # Additive: the step reward is the sum of the logged dt * w_i * r_i of its terms (none is < 0 in
    # total here: a standing robot tracks half of a ~1 m/s command and pays little).
    np.testing.assert_allclose(other.reward, contributions(other, velocity(-1e-3).weights), rtol=1e-5)
    pos, neg = split_terms(aer_seed().weights)
    expected = contributions(seed, pos) * np.exp(contributions(seed, neg) / 0.2)
    np.testing.assert_allclose(seed.reward, expected, rtol=1e-5)
    # A term that is off is logged as an exact 0.
    assert not np.asarray(seed.metrics["reward/mech_power_l1"]).any()
    assert not np.asarray(other.metrics["reward/energy_adaptive"]).any()
    # And nothing of the reward config is a constant of the program: another env built with another
    # reward lowers to the same program.
    plain = LocomotionEnv(go2_model, env.cfg, velocity())
    state = env.reset(jax.random.PRNGKey(0))
    assert jax.jit(env.step).lower(state, zero).as_text() == jax.jit(plain.step).lower(state, zero).as_text()


def test_energy_power_filter_carries_the_charged_power_between_steps(env, step):
    # keep = exp(-dt / tau) = 0.5 for tau = 0.02 s / ln 2, so the filtered power after two steps is
    # P1 / 2 + P2 / 2 (the first step of an episode charges its own power, P1).
    cfg = dataclasses.replace(aer_seed(), energy_joule_w_per_nm2=0.5, energy_power_filter_s=0.02 / np.log(2))
    first = step(env.reset(jax.random.PRNGKey(3), cfg.params()), jnp.zeros((4, 12)))
    second = step(first, jnp.full((4, 12), 0.3))

    def charged(state):  # W per env: sum |tau qdot| + 0.5 sum tau^2 at the end of the control step
        tau, qd = np.asarray(state.data.actuator_force), np.asarray(state.data.qvel[:, env.robot.qvel_adr])
        return np.abs(tau * qd).sum(-1) + 0.5 * (tau**2).sum(-1)

    p1, p2 = charged(first), charged(second)
    np.testing.assert_allclose(first.memory.energy_power_w, p1, rtol=1e-5)
    np.testing.assert_allclose(second.memory.energy_power_w, 0.5 * p1 + 0.5 * p2, rtol=1e-5)
    assert np.all(np.abs(p2 - p1) > 1.0)  # the filter is seen: the two steps' powers differ
    # A batch started at random episode progress (training's first) charges its first step's own power
    # too, not half of it against an empty memory.
    started = env.reset(jax.random.PRNGKey(3), cfg.params())
    started = env.with_random_episode_progress(started, jax.random.PRNGKey(4))
    assert (np.asarray(started.memory.step_count) > 0).all()
    np.testing.assert_allclose(step(started, jnp.zeros((4, 12))).memory.energy_power_w, p1, rtol=1e-5)


def test_curriculum_widens_and_clamps():
    cfg = CurriculumConfig(limit_lin_vel_x_mps=(-1.0, 1.15), limit_lin_vel_y_mps=(-1.0, 1.0))
    ranges = jnp.array([[-1.0, 1.0], [-0.95, 0.95], [-1.0, 1.0]])
    # 2.3 / s is below 0.8 * 3.0 = 2.4: unchanged.
    assert bool((widen_ranges(ranges, 2.3, 3.0, cfg) == ranges).all())
    wider = widen_ranges(ranges, 2.5, 3.0, cfg)
    np.testing.assert_allclose(wider, [[-1.0, 1.1], [-1.0, 1.0], [-1.0, 1.0]], atol=1e-6)
    np.testing.assert_allclose(
        widen_ranges(wider, 2.5, 3.0, cfg), [[-1.0, 1.15], [-1.0, 1.0], [-1.0, 1.0]], atol=1e-6
    )
    off = CurriculumConfig(enabled=False)
    assert bool((widen_ranges(ranges, 3.0, 3.0, off) == ranges).all())


# v_x -1 to 3 m/s, v_y -1 to 1 m/s, w_z -1 to 1 rad/s: the full range the share is drawn beside.
WIDE_RANGES = jnp.array([[-1.0, 3.0], [-1.0, 1.0], [-1.0, 1.0]])


def _commands(cfg: CommandConfig, keys: jax.Array) -> np.ndarray:
    """[len(keys), 3] commands drawn over WIDE_RANGES."""
    return np.asarray(jax.jit(jax.vmap(lambda k: sample_command(k, WIDE_RANGES, cfg)))(keys))


def test_slow_forward_share_of_commands():
    cfg = CommandConfig(standing_fraction=0.0, slow_forward_fraction=0.25, slow_forward_max_mps=0.8)
    keys = jax.random.split(jax.random.PRNGKey(0), 8000)
    cmd = _commands(cfg, keys)
    slow = (cmd[:, 1] == 0.0) & (cmd[:, 2] == 0.0)  # a uniform draw is never exactly 0 on both axes
    # Binomial(8000, 0.25): standard deviation 39 commands, so +-0.02 is four of them.
    assert abs(slow.mean() - 0.25) < 0.02
    assert cmd[slow, 0].min() >= 0.0 and cmd[slow, 0].max() <= 0.8
    assert cmd[~slow, 0].max() > 2.5  # the rest still spans the ranges
    uniform = _commands(CommandConfig(standing_fraction=0.0), keys[:500])
    assert not ((uniform[:, 1] == 0.0) & (uniform[:, 2] == 0.0)).any()


def test_forward_share_in_a_band_of_speeds():
    keys = jax.random.split(jax.random.PRNGKey(0), 4000)
    band = CommandConfig(
        standing_fraction=0.0, slow_forward_fraction=1.0, slow_forward_min_mps=0.75, slow_forward_max_mps=1.5
    )
    cmd = _commands(band, keys)
    assert (cmd[:, 1:] == 0.0).all()
    # U(0.75, 1.5) over 4,000 draws: P(no draw within 0.01 of an end) = (1 - 0.01 / 0.75)^4000 < 1e-23.
    assert 0.75 <= cmd[:, 0].min() < 0.76 and 1.49 < cmd[:, 0].max() <= 1.5
    # A zero low end keeps the draws of before the band existed: 0 + (hi - 0) * u is hi * u exactly.
    # The same keys give the same u; recovering u from the band's draws rounds, hence the atol.
    from_zero = CommandConfig(standing_fraction=0.0, slow_forward_fraction=1.0, slow_forward_max_mps=1.5)
    low = _commands(from_zero, keys[:100])
    u = (cmd[:100, 0] - 0.75) / 0.75
    np.testing.assert_allclose(low[:, 0], 1.5 * u, rtol=0, atol=1e-5)


def test_step_keeps_the_state_types_of_reset(env, step):
    # A leaf that changes dtype or weak type between reset and step makes every jitted consumer of the
    # state (the training iteration) compile twice; the "nonfinite" metric once came out weakly typed.
    def avals(s):
        return jax.tree.map(lambda x: (x.shape, x.dtype, x.weak_type), s)

    state = env.reset(jax.random.PRNGKey(0))
    assert avals(step(state, jnp.zeros((4, 12)))) == avals(state)


def test_randomised_joint_damping_and_frictionloss_reach_the_physics(go2_model):
    rand = RandomizationConfig(joint_damping_nm_s_per_rad=(0.5, 2.0), joint_frictionloss_nm=(0.0, 0.2))
    env = LocomotionEnv(go2_model, EnvConfig(num_envs=3, randomization=rand), aer_seed())
    # Training's Go2 joints have no friction loss: the env's own copy gets rows for it, the shared
    # robot model is left as it was.
    assert (go2_model.mj_model.dof_frictionloss == 0).all()
    memory = env.reset(jax.random.PRNGKey(0)).memory
    damping, friction = np.asarray(memory.joint_damping), np.asarray(memory.joint_frictionloss)
    assert ((damping >= 0.5) & (damping <= 2.0)).all() and ((friction >= 0) & (friction <= 0.2)).all()
    assert len(set(damping.tolist())) == 3  # one draw per env
    one = jax.tree.map(lambda x: x[1], memory)
    m = env._model_for(one)
    dof = go2_model.qvel_adr
    free = np.setdiff1d(np.arange(go2_model.mj_model.nv), dof)
    np.testing.assert_array_equal(np.asarray(m.dof_damping)[dof], damping[1])
    np.testing.assert_array_equal(np.asarray(m.dof_damping)[free], 0.0)
    np.testing.assert_array_equal(np.asarray(m.dof_frictionloss)[dof], friction[1])
    # At 1 rad/s on every joint the passive force is -damping x 1 N m, and each joint has a friction row
    # bounded by its friction loss.
    d = mjx.make_data(m)
    d = d.replace(qpos=jnp.asarray(go2_model.mj_model.qpos0), qvel=d.qvel.at[dof].set(1.0))
    d = jax.jit(mjx.forward)(m, d)
    np.testing.assert_allclose(np.asarray(d.qfrc_passive)[dof], -damping[1], rtol=1e-6)
    rows = np.asarray(d._impl.efc_frictionloss)
    np.testing.assert_allclose(np.sort(rows[rows > 0]), np.full(12, friction[1]), rtol=1e-6)


def test_unrandomised_joints_keep_the_physics_constant(go2_model, env):
    memory = env.reset(jax.random.PRNGKey(0)).memory
    np.testing.assert_array_equal(np.asarray(memory.joint_damping), 0.0)
    # Not replaced at all: the step compiles to the program it was before randomisation existed.
    m = env._model_for(jax.tree.map(lambda x: x[0], memory))
    assert m.dof_damping is env.mx.dof_damping and m.dof_frictionloss is env.mx.dof_frictionloss


def test_gravity_offset_reaches_the_physics_and_is_redrawn(go2_model, env):
    # 0.04 s = 2 control steps between draws.
    rand = RandomizationConfig(gravity_offset_mps2=1.0, gravity_interval_s=0.04)
    genv = LocomotionEnv(go2_model, EnvConfig(num_envs=3, randomization=rand), aer_seed())
    memory = genv.reset(jax.random.PRNGKey(0)).memory
    offsets = np.asarray(memory.gravity_offset)
    assert offsets.shape == (3, 3) and (np.abs(offsets) <= 1.0).all() and len(set(offsets[:, 0])) == 3
    one = jax.tree.map(lambda x: x[1], memory)
    m = genv._model_for(one)
    np.testing.assert_allclose(np.asarray(m.opt.gravity), [0, 0, -9.81] + offsets[1], rtol=1e-6)
    # Lifted clear of the floor, at rest, its servos at their targets: no force but gravity acts, so
    # every body accelerates with it and the free joint's linear qacc is the offset gravity itself.
    d = mjx.make_data(m)
    qpos, q = go2_model.mj_model.qpos0.copy(), go2_model.default_joint_pos_rad
    qpos[2], qpos[go2_model.qpos_adr] = 1.0, q
    d = d.replace(qpos=jnp.asarray(qpos), ctrl=jnp.asarray(q), act=jnp.asarray(q[: d.act.shape[0]]))
    d = jax.jit(mjx.forward)(m, d)
    np.testing.assert_allclose(np.asarray(d.qacc)[:3], [0, 0, -9.81] + offsets[1], atol=1e-4)
    # Held for the interval, then redrawn.
    offset1, timer1 = genv._advance_gravity(one)
    assert int(one.gravity_timer) == 2 and int(timer1) == 1
    np.testing.assert_array_equal(np.asarray(offset1), offsets[1])
    offset2, timer2 = genv._advance_gravity(one._replace(gravity_timer=timer1))
    assert int(timer2) == 2 and (np.asarray(offset2) != offsets[1]).all()
    # Off by default: the model's gravity is not replaced, and evaluation turns it off.
    plain = env._model_for(jax.tree.map(lambda x: x[0], env.reset(jax.random.PRNGKey(0)).memory))
    assert plain.opt.gravity is env.mx.opt.gravity
    assert eval_env_config(genv.cfg, 2, 1.0).randomization.gravity_offset_mps2 == 0.0


def test_proprioceptive_history_observation(go2_model):
    from aerloco.envs.config import NoiseConfig, ObservationConfig

    cfg = EnvConfig(
        num_envs=2,
        episode_length_s=2.0,
        noise=NoiseConfig(enabled=False),  # so every frame equals the critic's clean one
        observations=ObservationConfig(base_lin_vel=False, history_steps=3),
    )
    env = LocomotionEnv(go2_model, cfg, aer_seed())
    d = 48 - 3  # a frame without the base linear velocity
    assert env.obs_size == 3 * d and env.critic_obs_size == 56

    def frame(state):  # the critic's full clean frame without its leading base_lin_vel
        return np.asarray(state.critic_obs[:, 3:48])

    state = env.reset(jax.random.PRNGKey(0))
    obs = np.asarray(state.obs)
    assert obs.shape == (2, 135)
    for k in range(3):  # a reset fills the history with its first frame
        np.testing.assert_array_equal(obs[:, k * d : (k + 1) * d], frame(state))
    step = jax.jit(env.step)
    moved = step(state, jnp.full((2, 12), 0.5))
    np.testing.assert_array_equal(np.asarray(moved.obs[:, : 2 * d]), obs[:, d:])
    np.testing.assert_array_equal(np.asarray(moved.obs[:, 2 * d :]), frame(moved))
    assert not np.array_equal(frame(moved), frame(state))
    # Env 0 flips and is reset: its history restarts from its new frame; env 1's shifts on.
    upside_down = jnp.array([0.0, 1.0, 0.0, 0.0])
    qpos = moved.data.qpos.at[0, 3:7].set(upside_down).at[0, 2].set(0.05)
    after = step(moved._replace(data=moved.data.replace(qpos=qpos)), jnp.zeros((2, 12)))
    assert after.terminated.tolist() == [True, False]
    np.testing.assert_array_equal(np.asarray(after.obs[0]), np.tile(frame(after)[0], 3))
    np.testing.assert_array_equal(np.asarray(after.obs[1, : 2 * d]), np.asarray(moved.obs[1, d:]))


def test_with_command_sets_every_frames_command():
    from aerloco.envs.config import ObservationConfig
    from aerloco.envs.observations import with_command

    command = jnp.array([[1.5, 0.0, -0.5]])
    default = with_command(jnp.zeros((1, 48)), command, 12, ObservationConfig())
    # base_lin_vel, base_ang_vel, projected_gravity (9 entries) precede the command
    np.testing.assert_array_equal(np.flatnonzero(np.asarray(default[0])), [9, 11])
    proprio = ObservationConfig(base_lin_vel=False, history_steps=3)
    stacked = with_command(jnp.zeros((1, 135)), command, 12, proprio)
    # without base_lin_vel the command starts at 6 in each 45-entry frame: 6, 51, 96 (and +2)
    np.testing.assert_array_equal(np.flatnonzero(np.asarray(stacked[0])), [6, 8, 51, 53, 96, 98])
    np.testing.assert_array_equal(np.asarray(stacked[0, 51:54]), [1.5, 0.0, -0.5])


def test_warp_notice_is_dropped_and_other_output_kept():
    from aerloco.envs import without_warp_notice

    printed = (
        "Failed to import warp: No module named 'warp'\n"
        "Failed to import mujoco_warp: No module named 'warp'\n"
        "Failed to import warp: CUDA driver too old\n"
    )
    assert without_warp_notice(printed) == "Failed to import warp: CUDA driver too old\n"


def test_importing_the_env_prints_nothing():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "import aerloco.envs.locomotion"], capture_output=True, text=True, check=True
    )
    assert out.stdout == ""
