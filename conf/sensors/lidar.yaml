# Ablation (Sec. 3.5.2, Table 3.5 "LiDAR"): one front 180-degree laser scanner instead of the sonars.
range_sensors:
  lidar:
    kind: lidar
    mount_height: 0.25
    fov_deg: 180.0
    n_beams: 91
    max_range: 5.6
    min_range: 0.02
    lidar_mount: null     # null: front centre, 5 cm beyond the footrests
    noise_std: 0.0
history: 1
max_goal_distance: 10.0
observation:
  - {key: lidar, low: 0.0, high: 5.6}
  - {key: velocity, low: ['${neg:${robot.max_linear_speed}}', '${neg:${robot.max_angular_speed}}'], high: ['${robot.max_linear_speed}', '${robot.max_angular_speed}']}
  - {key: goal, low: [0.0, -3.141592653589793], high: ['${sensors.max_goal_distance}', 3.141592653589793]}
  - {key: imu, index: [1], low: '${neg:${deg2rad:${task.overturn_deg}}}', high: '${deg2rad:${task.overturn_deg}}'}
