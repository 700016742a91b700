# Sec. 4.6.3 in the simulator: each participant drives the real-world circuit twice, with and
# without the assistive model, in the order of wcrl.deploy.trial.assistance_order (odd-numbered
# participants start assisted, even-numbered ones without), not told which; every run is recorded
# and `python -m wcrl.study --runs <out_dir>` gives the study's table (paired, Wilcoxon).
name: joystick
interface: joystick        # the input of the study's runs unless --input / --script / --video says otherwise
assist: uc_sac_laggy_dr    # the assisted runs' model: the Sec. 4.6.2 model (sim-to-real randomisation), or any
                           # shared-control checkpoint / policies/manifest.yaml name
world: real_circuit        # Fig. 4.11; any world with world=... on the command line
scenario: null             # null: the world's first
runs: 2                    # runs per participant: 2 = AB / BA, 4 = ABAB / BABA
max_time_s: 300            # a run ends at the finish, on escape / q, or after this long (a collision does not end it)
head_mode: continuous      # the head interface's mode when the input is the head camera
out_dir: outputs/study/joystick
