# The optimal user (Table 4.1 column "optimal"): the autonomous policy's command, no noise.
# name, target_divergence: metadata (not passed to the transform); Table 4.1 trains no
# optimal-user model, delta 0.5 (the laggy value) is this project's choice.
name: optimal
target_divergence: 0.5
_target_: wcrl.envs.users.OptimalUser
seed: 0
