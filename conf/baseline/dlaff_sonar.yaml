# DLAFF shared-control baseline (Sec. 4.5.2, Eq. 4.16; Table 4.3 "APF-Sonar") on the 11 sonars:
# each echo is assumed at the centre of its 50-degree cone. Needs sensors=sonar (the default).
# Select with +baseline=dlaff_sonar; build with
#   wcrl.baselines.build_dlaff(cfg.baseline, cfg.robot, cfg.sensors.range_sensors)
# The controller damps the user's command (user_action, else action) and writes action.
# Parameters: wcrl.baselines.DLAFFConfig (values below = its defaults; none is given in the thesis).
name: dlaff_sonar
builder: wcrl.baselines.build_dlaff
sensor_key: sonar
action_key: null               # null: user_action if present, else action
dlaff:
  k: 0.2                       # Eq. 4.16 steepness (m)
  normalize: true              # F = 1 exactly on the inner ellipse (full stop), 0 on the outer one
  inner_a: null                # inner semi-axes at rest (m); null: sqrt(2) L/2 = 0.778, sqrt(2) W/2 = 0.453
  inner_b: null
  inner_margin: 0.0            # added to the derived inner semi-axes (m)
  outer_margin_x: 0.5          # outer minus inner semi-axis at rest, along x / y (m)
  outer_margin_y: 0.25
  inner_gain_v: 0.25           # semi-axis growth in the direction of travel per m/s (s)
  outer_gain_v: 0.75
  inner_gain_w: 0.05           # lateral growth on the side the front swings to, per rad/s (m s/rad)
  outer_gain_w: 0.2
  full_linear_angle_deg: null  # bearing within which v is damped fully; null: chassis corner, 30.2 deg
  full_swing_lever: 0.3        # swing of the nearest chassis point (m/rad) that damps w fully
  swing_margin: 0.05           # beyond the swept radius about the axle + this (m), turning is not damped
  clear_tolerance: 0.001       # readings >= max_range - this (m) are "no echo"
