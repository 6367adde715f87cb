"""Unitree Go1 as in walk-these-ways (the paper's Go1 setting): Kp 20, Kd 0.5, action scale 0.25 and its
standing pose (hip +-0.1, thigh 0.8 front / 1.0 rear, calf -1.5)."""

from aerloco.robots.spec import RobotSpec

GO1 = RobotSpec(
    name="go1",
    menagerie_name="unitree_go1",
    base_body="trunk",
    foot_geoms=("FL", "FR", "RL", "RR"),
    default_joint_pos_rad={
        r".*L_hip_joint": 0.1,
        r".*R_hip_joint": -0.1,
        r"F[LR]_thigh_joint": 0.8,
        r"R[LR]_thigh_joint": 1.0,
        r".*_calf_joint": -1.5,
    },
    kp_nm_per_rad=20.0,
    kd_nm_s_per_rad=0.5,
    action_scale_rad=0.25,
    undesired_contact_bodies=(r"_hip$", r"_thigh$", r"_calf$"),
)
