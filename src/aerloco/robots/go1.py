"""Unitree Go1 as in walk-these-ways (the paper's Go1 setting): the Go2's standing pose and action scale
(the same Unitree joint convention) with Kp 20, Kd 0.5. Not modelled: walk-these-ways halves the hip
joints' action scale and drives the joints through an actuator network; here one scale and a PD servo
serve every joint, as for the Go2."""

import dataclasses

from aerloco.robots.go2 import GO2

GO1 = dataclasses.replace(
    GO2,
    name="go1",
    menagerie_name="unitree_go1",
    base_body="trunk",
    kp_nm_per_rad=20.0,
    head_min_x_m=float("inf"),  # Menagerie's Go1 trunk has no separate head geoms
)
