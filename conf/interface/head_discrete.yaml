# Head-control interface, discrete mode (Sec. 5.3.2, "Discrete control"): the fields of
# wcrl.interfaces.head_control.HeadControlConfig (HeadControlConfig.from_mapping). The thesis gives no
# numbers; these are the dataclass defaults. Speeds are fractions of the robot's maximum speeds.
mode: discrete
forward_speed: 0.5        # v while driving forward (latched), in (0, 1]
reverse_speed: 0.3        # |v| while reversing, in (0, 1]
turn_rate: 0.5            # |w| while the head is held left/right of the neutral zone, in (0, 1]
dwell_time: 1.0           # s below the neutral zone before reverse is enabled, >= 0
window: 10                # k: frames in the moving average (Sec. 5.3.1), >= 1
alpha: 0.3                # a of Eq. 5.1 (w_min = a * w_max; continuous mode only), in [0, 1)
mirror: false             # true: horizontally flipped (selfie) frames; user's left = image left
pitch_up_is_forward: true # nose above the neutral box (head raised) drives forward
reverse_latched: false    # true: reverse stays on back in the neutral zone, until the pitch goes above
wait_full_window: true    # stay halted after (re)acquiring the face until the window holds k frames
