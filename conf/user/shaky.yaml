# Shaky user (Algorithm 5): add N(0, sigma^2) per dimension, clip to [-1, 1].
_target_: wcrl.envs.users.ShakyUser
sigma: 0.6
seed: 0
