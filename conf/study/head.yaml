# Sec. 5.5 in the simulator: the protocol of Sec. 4.6.3 (study=joystick) with the head-control
# interface in continuous mode (Sec. 5.5.1: "set to the continuous mode").
name: head
interface: head
assist: uc_sac_laggy_dr
world: real_circuit
scenario: null
runs: 2
max_time_s: 300
head_mode: continuous
out_dir: outputs/study/head
