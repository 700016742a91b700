# Head-control user (Ch. 5, Sec. 5.5 in simulation): the autonomous user's intent through the
# head-control interface's limits (wcrl.envs.head_user): fixed forward speed (raised head) or stop,
# continuous yaw by Eq. 5.1 within the calibrated range, k-step moving-average lag, occasional
# spurious large head movements. Defaults follow conf/interface/head_continuous.yaml; the thesis
# gives no numbers for the rest (our choice).
# name, target_divergence: metadata (not passed to the transform); target_divergence is the KL
# bound delta of the user-compliant SAC for this user (no thesis value; 0.5 as for laggy).
name: head_control
target_divergence: 0.5
_target_: wcrl.envs.head_user.HeadControlUser
forward_speed: 0.5        # v while the head is raised (discrete pitch), in (0, 1]
v_threshold: 0.2          # the intent's v above which the user raises the head; else stop
turn_rate: 0.5            # w_max of Eq. 5.1 (at the calibrated yaw edge), in (0, 1]
alpha: 0.3                # w_min = alpha * w_max at the neutral-zone edge, in [0, 1)
neutral_half_width: 0.2   # neutral yaw half-width, fraction of the calibrated range, in (0, 1)
w_threshold: 0.05         # the intent's |w| below which the head stays straight
pitch_threshold: 0.5      # neutral-zone pitch edge (pose units: 0 neutral, 1 raised)
window: 3                 # k: steps in the moving average (smoothing lag)
p_excursion: 0.02         # probability per step that a spurious large head movement starts
excursion_size: 1.5       # its offset in pose units (1 = the calibrated edge)
excursion_steps: 4        # its duration in steps
pose_noise: 0.05          # head-pose jitter std, pose units
seed: 0
