# Twitchy user (Algorithm 6): with probability p replace the command by a uniform random action.
_target_: wcrl.envs.users.TwitchyUser
p: 0.45
seed: 0
