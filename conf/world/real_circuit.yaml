# world file: wcrl/worlds/real_circuit.yaml (or set file: to a path of your own)
name: real_circuit
file: null
max_steps: null   # null: the world file's max_steps
