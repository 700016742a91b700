# DWA on an A* global plan (Table 3.4; Sec. 3.5.2; Fox et al. 1997 = the thesis's Algorithm 1).
# Run with  python -m wcrl.baselines.run_planner baseline=dwa [world=wst_unseen]
# Build with wcrl.baselines.dwa.build_dwa_planner(cfg.baseline, world, subgoals, cfg.robot).
# Map: the world file rasterised (stands in for the thesis's laser-SLAM map); localisation: the
# ground-truth pose (perfect localisation; the thesis used AMCL). Velocity and acceleration limits
# come from cfg.robot (the same as the RL agent's). Values below = wcrl.baselines.dwa.DWAConfig's
# defaults; the thesis gives none. Velocities normalised (fractions of the chair's limits).
name: dwa
builder: wcrl.baselines.dwa.build_dwa_planner
dwa:
  # map and global plan
  resolution: 0.05            # occupancy-grid cell (m)
  step_height: 0.04           # floor step that is an obstacle (ramp sides, platform edges) (m)
  plan_inflation: null        # A* inflation (m); null: width / 2 + safety_margin = 0.40 (inscribed disc)
  plan_obstacle_cost: 3.0     # A* distance-to-obstacle penalty (0: shortest path on the grid)
  plan_cost_radius: 0.8       # clearance beyond which the penalty vanishes (m)
  snap_radius: 0.5            # blocked start / goal -> nearest free cell within this (m)
  replan_deviation: 0.6       # replan when this far from the plan (m)
  # dynamic window
  window_period: null         # T (s); null: the control period (0.05 s)
  v_samples: 7
  w_samples: 15
  v_min: 0.0                  # no reversing (no rear sensing; forward-driving planners in the thesis)
  v_max: 1.0
  w_max: 1.0
  velocity_source: measured   # measured (odometry) | command (last command)
  # rollout and collision (rectangular footprint from cfg.robot)
  sim_time: 1.5               # rollout horizon (s)
  sim_dt: 0.1
  safety_margin: 0.08         # footprint clearance counted as collision (m); the task crashes at 0.05
  reaction_time: 0.1          # added to T in the admissibility test: the drive lags the command (s)
  brake_fraction: 0.8         # braking assumed at this fraction of the acceleration limits
  footprint_spacing: 0.05
  # objective G = heading + dist + velocity (+ clearance + path), each term in [0, 1]
  lookahead: 0.6              # heading target on the plan (m ahead)
  heading_time: 1.0           # heading scored after holding (v, w) this long (s); null: Fox's T + braking
  heading_weight: 1.0
  dist_weight: 0.2            # Fox's dist, as time to the first collision / sim_time
  velocity_weight: 0.2
  clearance_weight: 0.0       # min footprint clearance along the arc (ROS obstacle cost); 0 = Fox's three terms
  path_weight: 0.0            # ROS base_local_planner's path term
  clearance_cap: 0.4          # clearance beyond the margin that scores 1 (m)
  path_scale: 0.5
