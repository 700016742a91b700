# The optimal user (Table 4.1 column "optimal"): the autonomous policy's command, no noise.
_target_: wcrl.envs.users.OptimalUser
seed: 0
