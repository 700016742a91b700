# @package _global_
# No simulated user: the autonomous setting (Sec. 3.4, Table 4.1 row "none"). Selecting
# user=none sets `user` to null, so no user-noise transform is added to the env.
user: null
