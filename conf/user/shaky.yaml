# Shaky user (Algorithm 5): add N(0, sigma^2) per dimension, clip to [-1, 1].
# name, target_divergence: metadata (not passed to the transform); target_divergence is the
# KL bound delta of the user-compliant SAC for this training user (Table 4.1).
name: shaky
target_divergence: 0.3
_target_: wcrl.envs.users.ShakyUser
sigma: 0.6
seed: 0
