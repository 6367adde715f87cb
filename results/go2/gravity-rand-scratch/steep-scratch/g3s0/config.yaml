task: go2-aer
preset: paper
robot: go2
env:
  num_envs: 4096
  episode_length_s: 20.0
  decimation: 4
  hip_action_scale_factor: 1.0
  physics:
    timestep_s: 0.005
    solver: newton
    solver_iterations: 4
    line_search_iterations: 3
    solver_tolerance: null
    foot_condim: 3
    joint_limits: true
    cone: pyramidal
    joint_damping_nm_s_per_rad: null
    joint_frictionloss_nm: null
    joint_armature_kg_m2: null
    actuator_lag_s: 0.0
    kp_nm_per_rad: null
    kd_nm_s_per_rad: null
    foot_solimp: null
    foot_solref: null
  commands:
    resample_time_s: 10.0
    lin_vel_x_mps:
    - -1.0
    - 1.0
    lin_vel_y_mps:
    - -1.0
    - 1.0
    ang_vel_z_radps:
    - -1.0
    - 1.0
    standing_fraction: 0.02
    slow_forward_fraction: 0.0
    slow_forward_min_mps: 0.0
    slow_forward_max_mps: 1.0
  curriculum:
    enabled: true
    step_mps: 0.1
    threshold: 0.8
    limit_lin_vel_x_mps:
    - -1.0
    - 3.0
    limit_lin_vel_y_mps:
    - -1.0
    - 1.0
  noise:
    enabled: true
    lin_vel_mps: 0.1
    ang_vel_radps: 0.2
    gravity: 0.05
    joint_pos_rad: 0.01
    joint_vel_radps: 1.5
  observations:
    base_lin_vel: true
    history_steps: 1
  randomization:
    friction:
    - 0.6
    - 1.0
    added_base_mass_kg:
    - -1.0
    - 3.0
    motor_strength:
    - 0.9
    - 1.1
    init_yaw_rad: 3.14159
    init_base_vel_mps: 0.2
    init_joint_offset_rad: 0.05
    push_enabled: false
    push_interval_s: 12.0
    push_vel_mps: 0.5
    gravity_offset_mps2: 3.0
    gravity_interval_s: 8.0
    joint_damping_nm_s_per_rad: null
    joint_frictionloss_nm: null
  foot_contact_height_m: 0.003
  body_contact_height_m: 0.0
reward:
  weights:
    track_lin_vel_xy_exp: 1.0
    track_ang_vel_z_exp: 0.5
    energy_adaptive: 0.8
    lin_vel_z_l2: -0.02
    ang_vel_xy_l2: -0.001
    feet_slip_l2: -0.04
    undesired_contacts_count: -5.0
    dof_pos_limits_l1: -10.0
    joint_torques_l2: -0.0001
    joint_vel_l2: -0.0001
    joint_acc_l2: -2.5e-07
    action_smoothness_1_l2: -0.1
    action_smoothness_2_l2: -0.1
    action_rate_l2: -0.01
    flat_orientation_l2: -5.0
  composition: aer
  sigma_aux: 0.02
  tracking_std_mps: 0.5
  energy_sigma_lin: 1000.0
  energy_sigma_ang: 500.0
  energy_clip_lin_mps: 0.2
  energy_clip_ang_radps: 0.2
  energy_joule_w_per_nm2: 0.0
  energy_power_filter_s: 0.0
  energy_fixed_sigma_w: 300.0
  energy_alpha_slope_mps: 0.3295
  energy_alpha_offset: 0.6791
  energy_alpha_clip_mps: 0.1
  soft_joint_limit_factor: 0.9
  clip_negative_total: false
ppo:
  num_steps_per_env: 24
  num_learning_epochs: 5
  num_mini_batches: 4
  learning_rate: 0.001
  schedule: adaptive
  desired_kl: 0.01
  lr_adapt_factor: 1.5
  min_learning_rate: 1.0e-05
  max_learning_rate: 0.01
  clip_param: 0.2
  entropy_coef: 0.01
  value_loss_coef: 1.0
  use_clipped_value_loss: true
  normalize_advantage_per_mini_batch: false
  gamma: 0.99
  lam: 0.95
  max_grad_norm: 1.0
  actor_hidden:
  - 512
  - 256
  - 128
  critic_hidden:
  - 512
  - 256
  - 128
  init_noise_std: 1.0
  empirical_normalization: true
run:
  max_iterations: 796
  seed: 0
  save_interval: 400
  keep_last: 2
  log_interval: 10
  time_limit_s: 500.0
  random_initial_episode_progress: true
