"""Unitree Go1 as in walk-these-ways (the paper's Go1 setting): the Go2's standing pose and action scale
(the same Unitree joint convention) with Kp 20, Kd 0.5, and the hip joints' action scale halved
(walk-these-ways' `hip_scale_reduction` 0.5). Not modelled: walk-these-ways drives the joints through an
actuator network; here a PD servo serves every joint (`env.physics.actuator_lag_s` adds a lag)."""

import dataclasses

from aerloco.robots.go2 import GO2
from aerloco.robots.spec import PhysicsConfig

GO1 = dataclasses.replace(
    GO2,
    name="go1",
    menagerie_name="unitree_go1",
    base_body="trunk",
    kp_nm_per_rad=20.0,
    hip_action_scale_factor=0.5,
    head_min_x_m=float("inf"),  # Menagerie's Go1 trunk has no separate head geoms
    # MuJoCo's 6 line-search steps: the Go2's 3 was checked on the Go2 alone (benchmarks/NOTES.md #58).
    physics=PhysicsConfig(),
)
