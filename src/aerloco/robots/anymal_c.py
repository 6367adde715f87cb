"""ANYbotics ANYmal C as in legged_gym's `anymal_c_flat` PD setting: Kp 80, Kd 2, action scale 0.5, standing
pose HAA 0, HFE +-0.4 and KFE -+0.8 (front / hind)."""

from aerloco.robots.spec import PhysicsConfig, RobotSpec

ANYMAL_C = RobotSpec(
    name="anymal_c",
    menagerie_name="anybotics_anymal_c",
    base_body="base",
    foot_geoms=("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"),  # FL, FR, RL, RR order for the gait tools
    foot_bodies=("LF_SHANK", "RF_SHANK", "LH_SHANK", "RH_SHANK"),
    default_joint_pos_rad={
        r".._HAA": 0.0,
        r".F_HFE": 0.4,
        r".H_HFE": -0.4,
        r".F_KFE": -0.8,
        r".H_KFE": 0.8,
    },
    kp_nm_per_rad=80.0,
    kd_nm_s_per_rad=2.0,
    action_scale_rad=0.5,
    hip_joints=r".._HAA",
    undesired_contact_bodies=(r"_HIP$", r"_THIGH$", r"_SHANK$"),
    # Its stiff foot contacts (Menagerie's solimp dmax 1) on unarmatured shanks do not converge in 4: under
    # N(0, 1) actions 1.1 % of env steps went non-finite at 4, 0.05 % at 8 (benchmarks/NOTES.md #22).
    physics=PhysicsConfig(solver_iterations=8),
)
