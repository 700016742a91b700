# Baseline sensor suite (Sec. 3.4.1): 11 sonars (default layout of wcrl.sim.sensors), odometry, IMU.
# observation: the 16 normalised values of the autonomous agent, assembled from the env's raw keys.
range_sensors:
  sonar:
    kind: sonar
    mounts: null          # null: default layout (5 front at 0/+-30/+-60 deg, 3 per side)
    mount_height: 0.35
    fov_deg: 50.0
    max_range: 3.0
    min_range: 0.03
    rays_per_cone: 7
    rows: 1
    row_spread_deg: 10.0  # vertical half-angle covered by the rows when rows > 1
    noise_std: 0.0
history: 1
max_goal_distance: 10.0
observation:
  - {key: sonar, low: 0.0, high: 3.0}
  - {key: velocity, low: ['${neg:${robot.max_linear_speed}}', '${neg:${robot.max_angular_speed}}'], high: ['${robot.max_linear_speed}', '${robot.max_angular_speed}']}
  - {key: goal, low: [0.0, -3.141592653589793], high: ['${sensors.max_goal_distance}', 3.141592653589793]}
  - {key: imu, index: [1], low: '${neg:${deg2rad:${task.overturn_deg}}}', high: '${deg2rad:${task.overturn_deg}}'}
