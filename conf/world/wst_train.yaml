# world file: wcrl/worlds/wst_train.yaml (or set file: to a path of your own)
name: wst_train
file: null
max_steps: null   # null: the world file's max_steps
