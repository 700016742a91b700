# Invacare Spectra XTR2-like chair (docs/thesis_notes.md §1); every field of wcrl.sim.robot.RobotParams.
length: 1.10
width: 0.64
height: 0.50
ground_clearance: 0.08
rear_overhang: 0.30
chassis_mass: 120.0
user_mass: 80.0
wheel_radius: 0.17
wheel_width: 0.08
wheel_mass: 5.0
axle_track: 0.56
caster_model: ball        # ball (frictionless sphere, fast) | swivel (fork + wheel, ~20 % more physics time)
caster_radius: 0.10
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
