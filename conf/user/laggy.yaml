# Laggy user (Algorithm 4): with probability p repeat the previous corrupted command.
# name, target_divergence: metadata (not passed to the transform); target_divergence is the
# KL bound delta of the user-compliant SAC for this training user (Table 4.1).
name: laggy
target_divergence: 0.5
_target_: wcrl.envs.users.LaggyUser
p: 0.55
seed: 0
