# Laggy user (Algorithm 4): with probability p repeat the previous corrupted command.
_target_: wcrl.envs.users.LaggyUser
p: 0.55
seed: 0
