# world file: wcrl/worlds/empty_hall.yaml (or set file: to a path of your own)
name: empty_hall
file: null
max_steps: null   # null: the world file's max_steps
