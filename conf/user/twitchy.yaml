# Twitchy user (Algorithm 6): with probability p replace the command by a uniform random action.
# name, target_divergence: metadata (not passed to the transform); target_divergence is the
# KL bound delta of the user-compliant SAC for this training user (Table 4.1).
name: twitchy
target_divergence: 1.2
_target_: wcrl.envs.users.TwitchyUser
p: 0.45
seed: 0
