# world file: wcrl/worlds/wst_train_lift_axis.yaml (wst_train with the lift's door on the axis of its turn spot)
name: wst_train_lift_axis
file: null
max_steps: null   # null: the world file's max_steps
