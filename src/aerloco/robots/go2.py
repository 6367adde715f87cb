"""Unitree Go2: standing pose and gains of the AER tutorial (Isaac Lab's Go2 actuator config)."""

from aerloco.robots.spec import PhysicsConfig, RobotSpec

GO2 = RobotSpec(
    name="go2",
    menagerie_name="unitree_go2",
    base_body="base",
    foot_geoms=("FL", "FR", "RL", "RR"),
    default_joint_pos_rad={
        r".*L_hip_joint": 0.1,
        r".*R_hip_joint": -0.1,
        r"F[LR]_thigh_joint": 0.8,
        r"R[LR]_thigh_joint": 1.0,
        r".*_calf_joint": -1.5,
    },
    kp_nm_per_rad=25.0,
    kd_nm_s_per_rad=0.5,
    action_scale_rad=0.25,
    undesired_contact_bodies=(r"_hip$", r"_thigh$", r"_calf$"),
    head_min_x_m=0.2,  # the cylinder and sphere at x = 0.285 / 0.293 m are the head
    # 3 trains 6 % faster (the throughput benchmark's 16 % is mostly timing noise) and learns the same
    # per iteration; its policy tracks and steps like an equal run's at 6 (benchmarks/NOTES.md #58).
    physics=PhysicsConfig(line_search_iterations=3),
)
