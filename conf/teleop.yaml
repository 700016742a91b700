# Teleoperation (python -m wcrl.interfaces.teleop [--options] [overrides]): conf/config.yaml plus
# the person's input, the assistance and the study protocol of trial mode (issue 21).
#   python -m wcrl.interfaces.teleop assist=uc_sac_laggy_footprint              # = --assist uc_sac_laggy_footprint
#   python -m wcrl.interfaces.teleop study=head trial.participant=4 trial.run=1 input=head
defaults:
  - config
  - study: joystick
  - _self_

assist: none        # none | dlaff_sonar | dlaff_lidar | a shared-control checkpoint | a policies/manifest.yaml name
input: null         # keyboard | joystick | head; null: keyboard, or the study's interface in trial mode
teleop: {}          # wcrl.interfaces.teleop.TeleopConfig fields (forward, turn, ramp_up, joystick_deadzone, ...)
head:               # the head camera (input=head)
  mode: null        # discrete | continuous (conf/interface/head_<mode>.yaml); null: discrete, or the study's head_mode
  calibrate_frames: 0   # calibrate the neutral zone on the first N frames (then extreme_frames: the yaw range)
  extreme_frames: 0
  min_face: 40      # the smallest face searched, pixels
trial:              # trial mode (Sec. 4.6.3 / 5.5 in the simulator): on when participant is set
  participant: null # N >= 1: the counterbalanced order of wcrl.deploy.trial.assistance_order (odd: assisted first)
  run: 0            # index into the participant's order (0 .. study.runs - 1)
