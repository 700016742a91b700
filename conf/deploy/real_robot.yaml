# The Spectra XTR2 of Sec. 4.6: 11 SRF08 sonars, wheel-encoder odometry, a joystick, ROS 1.
name: real_robot
checkpoint: policies/uc_sac_laggy_dr/policy.pt   # the real-chair model (Sec. 4.6.2: footprint risk, domain randomisation); a shared-control model (wcrl.train format; task=shared_control)
exported: null              # optional TorchScript (.ts) / ONNX (.onnx) export of it (wcrl.export); config still from checkpoint
node_name: wcrl_deploy
rate_hz: 20                 # cmd_vel rate (the training control period is 0.05 s)
duration_s: null            # stop (zero command, write the trial run) after this many seconds; null: until shutdown
log_every_s: 1.0            # rate limit of repeated zero-command reasons in the log (a changed reason is logged at once)
topics:
  sonar: [/sonar/0, /sonar/1, /sonar/2, /sonar/3, /sonar/4, /sonar/5, /sonar/6, /sonar/7, /sonar/8, /sonar/9, /sonar/10]  # sensor_msgs/Range, layout order
  odom: /odom               # nav_msgs/Odometry: twist -> v, w of the observation; pose -> the trial trajectory
  user: /joy                # the user's input
  user_type: joy            # joy (sensor_msgs/Joy) | twist (geometry_msgs/Twist, m/s and rad/s)
  cmd_vel: /cmd_vel         # geometry_msgs/Twist out
  estop: /estop             # std_msgs/Bool: true latches the zero command
  estop_reset: /estop_reset # std_msgs/Empty: releases the latch
  bumper: /bumper           # std_msgs/Bool (recorded in trials)
  status: /wcrl/status      # std_msgs/String: the reason of the last command ("ok" or why it is zero)
joy:                        # sensor_msgs/Joy -> normalised user command
  axis_linear: 1
  axis_angular: 0
  scale_linear: 1.0         # axis * scale = v / v_max (sign flips an axis)
  scale_angular: 1.0
  deadzone: 0.05
  deadman_button: null      # a button index that must be held, or null
controller:                 # wcrl.deploy.controller.ControllerConfig
  control_period_s: 0.05
  stale_after_s: null       # null: two control periods (0.1 s)
  future_tolerance_s: 0.05  # a stamp later than the controller clock by more than this is a clock fault (never fresh)
  median_window: 3          # 3-5 readings (the robot's sonar filter)
  n_sonars: 11
  sonar_min_range: 0.0
  sonar_max_range: 3.0
  sonar_range_tolerance: 0.05
  inf_is_max_range: true
  max_linear_speed: 0.67    # m/s, the node never commands outside these limits
  max_reverse_speed: 0.3
  max_angular_speed: 1.3    # rad/s
  max_user_command_norm: 1.0
  safety: false             # the Sec. 3.5.2 safety mechanism
  safety_range: 0.25
  assist: true              # false: the user's command passes through (no assistance)
  reverse_guard: true       # no rear sonar: an assistive reverse against a safe forward user command sends the user's command
trial:                      # Sec. 4.6.3 (wcrl/deploy/trial.py)
  enabled: false
  participant: 1            # counterbalanced order: odd participants start with assistance
  run: 0                    # index into the participant's order
  runs: 2
  course: real_circuit
  out_dir: outputs/trial
  completed: true           # the operator's mark for the run (false: aborted)
sim:                        # wcrl/deploy/sim_node.py (hardware in the loop)
  node_name: wcrl_sim_chair
  world: real_circuit
  scenario: null            # null: the world's first scenario
  overrides: []             # extra wcrl config overrides for the simulated chair (robot, sensors, ...)
  duration_s: null
  cmd_timeout_s: 0.5        # the chair's own controller stops when cmd_vel is older
  sonar_stop_after_s: null  # stop publishing the sonars after this many seconds (the watchdog test)
  joystick: null            # scripted joystick: [[t_from_s, axis_linear, axis_angular], ...] published on topics.user
  log: null                 # write the chair's log (commands received, true poses, contacts) to this JSON
