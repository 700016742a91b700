world:
  name: procedural
  file: null
  max_steps: null
  generator:
    rows:
    - 2
    - 3
    cols:
    - 2
    - 4
    cell_size: 7.0
    corridor_width:
    - 1.0
    - 1.5
    junction_min: 2.0
    door_width:
    - 0.9
    - 1.0
    room_p: 0.0
    hall_p: 0.0
    open_hall_p: 0.0
    open_hall_pillars:
    - 0
    - 1
    loop_p: 0.15
    stub_p: 0.0
    ramp_p: 0.35
    side_room_p: 0.4
    incline:
    - 0.05
    - 0.1
    tables:
    - 0
    - 2
    beds:
    - 0
    - 1
    pillars:
    - 0
    - 2
    door_keepout: 1.3
    mirror_p: 0.5
    resolution: 0.05
    wall_thickness: 0.1
    wall_height: 1.0
    inflate: 0.34
    n_goals: 3
    goal_distance:
    - 2.0
    - 8.0
    goal_clearance: 0.45
    goal_radius: 0.5
    start_clearance: 0.95
    max_path_ratio: 1.5
    max_steps: 1500
    regenerate_every: 20
robot:
  length: 1.1
  width: 0.64
  height: 0.5
  ground_clearance: 0.08
  rear_overhang: 0.3
  chassis_mass: 120.0
  user_mass: 80.0
  wheel_radius: 0.17
  wheel_width: 0.08
  wheel_mass: 5.0
  axle_track: 0.56
  caster_model: ball
  caster_radius: 0.1
  caster_x: 0.62
  caster_y: 0.22
  caster_trail: 0.05
  caster_mass: 1.0
  max_linear_speed: 0.67
  max_angular_speed: 1.3
  max_linear_accel: 0.8
  max_angular_accel: 2.0
  max_wheel_torque: 80.0
  wheel_friction: 1.0
  caster_friction: 0.8
  encoder_ticks_per_rev: 4096
sensors:
  range_sensors:
    sonar:
      kind: sonar
      mounts: null
      mount_height: 0.35
      fov_deg: 50.0
      max_range: 3.0
      min_range: 0.03
      rays_per_cone: 7
      rows: 1
      row_spread_deg: 10.0
      noise_std: 0.0
  history: 1
  max_goal_distance: 10.0
  observation:
  - key: sonar
    low: 0.0
    high: 3.0
  - key: velocity
    low:
    - ${neg:${robot.max_linear_speed}}
    - ${neg:${robot.max_angular_speed}}
    high:
    - ${robot.max_linear_speed}
    - ${robot.max_angular_speed}
  - key: goal
    low:
    - 0.0
    - -3.141592653589793
    high:
    - ${sensors.max_goal_distance}
    - 3.141592653589793
  - key: imu
    index:
    - 1
    low: ${neg:${deg2rad:${task.overturn_deg}}}
    high: ${deg2rad:${task.overturn_deg}}
physics:
  time_step: 0.01
  control_period: 0.05
  solver_iterations: 20
  gravity: 9.81
randomization:
  mass_range: null
  resample_every: 10
  period_jitter_mean: 0.0
task:
  reset_mode: train
  scenario: null
  crash_range: 0.05
  overturn_deg: 30.0
  stuck_steps: 100
  stuck_distance: 0.05
  stuck_yaw: 0.1
  stuck_terminates: true
  max_steps: null
  pose_source: odometry
  start_lateral_jitter: 0.15
  start_yaw_jitter_deg: 30.0
  start_goal_clearance: 1.0
  arena_clearance: 0.9
  eval_start_jitter: 0.0
  eval_yaw_jitter_deg: 0.0
  scenario_weights: null
  reward:
    mode: shared_control
    l_d: 5.0
    l_s: 0.25
    l_g: 1.0
    alpha: -0.05
    d_min: 0.1
    d_min_window: 20
    beta1: -0.25
    beta2: -0.125
    s_min: 0.25
    goal_reward: 100.0
    time_penalty: -0.1
    crash_reward: -100.0
    stuck_reward: -50.0
    survival: 0.1
    l_p: -0.5
    k: 10.0
    min_safety_range: 0.1
    l_v: 0.2
  user_model:
    checkpoint: policies/generalist/policy.pt
    deterministic: false
  prior:
    scale: 0.3
    window: null
    min_scale: 0.05
  risk:
    min_safety_range: 0.05
    reverse: rear_side
    side_deg: 75.0
    enabled: true
    mode: footprint
    horizon: 0.25
    scale: 0.05
    reach: 1.5
  observation:
  - key: sonar
    low: 0.0
    high: 3.0
  - key: velocity
    low:
    - ${neg:${robot.max_linear_speed}}
    - ${neg:${robot.max_angular_speed}}
    high:
    - ${robot.max_linear_speed}
    - ${robot.max_angular_speed}
  - key: user_action
    low: -1.0
    high: 1.0
  - key: risk
    low: 0.0
    high: 1.0
user:
  name: twitchy
  target_divergence: 1.2
  _target_: wcrl.envs.users.TwitchyUser
  p: 0.45
  seed: 0
seed: 0
algo:
  name: uc_sac
  builder: wcrl.algos.build_sac
  model:
    hidden:
    - 256
    - 256
    activation: relu
    shared_features: null
  loss:
    _target_: wcrl.losses.UserCompliantSACLoss
    _partial_: true
    num_qvalue_nets: 2
    loss_function: l2
    delta: ${oc.select:user.target_divergence,0.5}
    risk_discount: true
    prior_clip: 0.99
    alpha_init: 1.0
  gamma: 0.99
  tau: 0.005
  lr: 0.0003
train:
  total_steps: 500000
  num_envs: 8
  frames_per_batch: 64
  init_random_steps: 5000
  utd_ratio: 0.25
  batch_size: 256
  min_buffer_size: null
  buffer_size: 1000000
  worlds: null
  grad_clip: null
  eval_every: 25000
  eval_episodes: 8
  eval_scenarios: null
  eval_start_jitter: 0.1
  eval_yaw_jitter_deg: 5.0
  best_metric: return
  checkpoint_every: 25000
  keep_every: 50000
  save_buffer: true
  resume: auto
  torch_threads: 1
  device: auto
  collector: sync
  collector_workers: null
  collector_start: auto
  matmul_precision: highest
  fused_optimizer: true
  progress_bar: false
logger:
  _target_: torchrl.record.loggers.CSVLogger
