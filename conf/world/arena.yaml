# world file: wcrl/worlds/arena.yaml (or set file: to a path of your own)
name: arena
file: null
max_steps: null   # null: the world file's max_steps
