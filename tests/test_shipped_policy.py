"""The policies under policies/ load, walk, and their ONNX files reproduce them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import SHIPPED_ROLLOUT

POLICIES = Path(__file__).resolve().parents[1] / "policies"


# Tracking error at 1 m/s measured when shipped (`aerloco eval`, 32 envs x 20 s, results/<robot>/).
MEASURED_ERROR_AT_1_MPS = {
    "go2-aer-seed": 0.012,
    "go2-aer-paper": 0.030,
    "go2-aer-seed-sigma150-energy2.5": 0.019,
    "go2-aer-seed-sigma150-energy2.5-slow": 0.022,  # the above fine-tuned on slow straight commands
    "go2-aer-seed-sigma150-energy2.5-slow-share": 0.030,  # the variant from scratch, 30 % slow commands (#70)
    "go2-aer-seed-sigma150-energy2.5-slow-share-joints-rand": 0.027,  # the above, randomised joints (#109)
    "go2-aer-seed-sigma150-energy2.5-slow-share-leg": 0.020,  # #140's seed 2 with #143's second leg (#147)
    "go2-aer-seed-joints-rand": 0.009,  # fine-tuned with randomised joint damping, in damping-0 physics
    "go2-aer-seed-hip-half": 0.017,  # from scratch with the hip actions halved, 58 M steps
    "go2-aer-seed-slow-share": 0.017,  # from scratch with 30 % slow straight commands, 60 M steps
    "go2-aer-paper-from-energy-5e-3": 0.045,  # energy-5e-3 fine-tuned on the paper preset (NOTES #73)
    "go2-aer-seed-from-energy-5e-3": 0.017,  # energy-5e-3 fine-tuned on the seed preset (NOTES #75)
    "go2-aer-paper-from-aer-seed": 0.023,  # AER seed fine-tuned on the paper preset (NOTES #79)
    "go2-aer-paper-continued": 0.035,  # go2-aer-paper continued on the GPU to 203 M steps (NOTES #74)
    "go2-aer-paper-ablation-with-energy": 0.034,  # from scratch, 80 M steps, beside the next (NOTES #100)
    "go2-aer-paper-ablation-no-energy": 0.025,  # the same with energy_adaptive at 0
    "go2-aer-paper-ablation-with-energy-s1": 0.042,  # the pair again with --seed 1 (NOTES #102)
    "go2-aer-paper-ablation-no-energy-s1": 0.014,
    "go2-aer-paper-412m": 0.037,  # go2-aer-paper-continued continued a third leg (NOTES #101)
    "go2-aer-paper-official-obs": 0.050,  # 30-frame history, no base velocity, 196 M steps (NOTES #105)
    "go2-aer-paper-official-obs-joints-rand": 0.049,  # the above fine-tuned with randomised joints (#106)
    "go2-aer-paper-gravity": 0.037,  # from scratch with the official gravity offsets, walks at 0.5 m/s (#113)
    "go2-aer-paper-gravity-steep-flat": 0.043,  # the above at 3 m/s^2 then flat, 288 M steps (#127-#129)
    "go2-velocity": 0.028,  # continued to 165 M steps (README, training runs)
    "go2-velocity-energy-1e-3": 0.031,
    "go2-velocity-energy-5e-3": 0.034,
    "go1-aer": 0.022,  # continued to 59 M steps
    "go1-aer-hip-half": 0.031,  # the go1-aer task's default halved hips, from scratch
    "go1-velocity": 0.028,
    "anymal-c-aer": 0.041,  # evaluated at 8 Newton iterations (trained at 4)
    "anymal-c-velocity": 0.033,  # 43 M steps on the GPU at the task's std 0.5
    "anymal-c-aer-slip": 0.032,  # both ANYmal tasks trained with feet_slip_l2 -0.25 (NOTES #63)
    "anymal-c-velocity-slip": 0.055,
}
SHIPPED = sorted(p.name for p in POLICIES.iterdir() if (p / "policy.npz").is_file())


def test_every_shipped_policy_has_a_measured_error():
    assert SHIPPED == sorted(MEASURED_ERROR_AT_1_MPS)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_walks_at_one_metre_per_second(name):
    from aerloco.analysis.rollout import rollout_speeds
    from aerloco.policy import load_policy

    policy = load_policy(POLICIES / name)
    # Network and reward weights are inputs of the rollout: every policy of a robot shares one program.
    (r,), robot = rollout_speeds(policy, **SHIPPED_ROLLOUT)
    result = r.result(robot.total_mass_kg, warmup_s=2.0)
    # 2 envs x 2 s here against 32 x 16 s when measured: a wide margin, yet a policy that stands fails.
    assert result.survival == 1.0 and result.tracking_error < 0.15, (result, MEASURED_ERROR_AT_1_MPS[name])
    # A policy that leans on the torque clip at a walking pace would not transfer to the motors.
    assert (np.array(result.joint_torque_p99_nm) < 0.9 * robot.torque_limit_nm).all(), result
    # Walking, some but not most of the joint power moves legs through the air (0.20 to 0.41 in this
    # rollout; NOTES #45); each joint is read against its own foot (the Go1 lists its FR joints first).
    assert 0.0 < result.swing_power_share < 0.5, result


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_onnx_matches_the_shipped_weights(name):
    from aerloco.deploy.manifest import load_manifest
    from aerloco.deploy.onnx_export import onnx_session
    from aerloco.policy import load_policy

    policy = load_policy(POLICIES / name)
    # The manifest's size, as a deployment reads it: 48 for one Go2 frame, 30 x 45 with the official history.
    obs_size = load_manifest(POLICIES / name / "policy.json").observation_size
    obs = np.random.default_rng(0).normal(size=(8, obs_size)).astype(np.float32)
    onnx = onnx_session(POLICIES / name / "policy.onnx").run(["actions"], {"obs": obs})[0]
    np.testing.assert_allclose(onnx, np.asarray(policy.act(obs)), atol=1e-4)
