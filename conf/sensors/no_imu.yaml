# Ablation (Table 3.5, "no IMU"): the pitch leaves the observation (15 values). The heading term
# keeps its yaw, which comes from the odometry pose, not the IMU (see docs/architecture.md).
defaults:
  - sonar
  - _self_
observation:
  - {key: sonar, low: 0.0, high: 3.0}
  - {key: velocity, low: ['${neg:${robot.max_linear_speed}}', '${neg:${robot.max_angular_speed}}'], high: ['${robot.max_linear_speed}', '${robot.max_angular_speed}']}
  - {key: goal, low: [0.0, -3.141592653589793], high: ['${sensors.max_goal_distance}', 3.141592653589793]}
