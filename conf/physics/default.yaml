time_step: 0.01          # physics step, s: 5 sub-steps per 0.05 s control period
control_period: 0.05     # 20 Hz (Sec. 4.6.2)
solver_iterations: 20
gravity: 9.81
