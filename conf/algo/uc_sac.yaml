# User-compliant SAC (Sec. 4.3, Algorithm 7; docs/thesis_notes.md §5): SAC whose entropy term is replaced by
# the risk-discounted KL from the user's intent prior (Eq. 4.12), with the temperature as the dual
# variable of the constraint KL <= delta (Eq. 4.7-4.9). Same networks and hyperparameters as sac.yaml.
# The batch needs user_prior_loc/user_prior_scale (wcrl.envs.UserPrior) and risk (wcrl.envs.Risk),
# at s and at ("next", ...): task=shared_control provides them.
#   python -m wcrl.train algo=uc_sac task=shared_control user=laggy
name: uc_sac
builder: wcrl.algos.build_sac
model:
  hidden: [256, 256]
  activation: relu
  shared_features: null   # e.g. [256]: actor and critic share a feature MLP (Fig. 4.4); trained by the actor loss, plain-autograd path
loss:
  _target_: wcrl.losses.UserCompliantSACLoss   # runs on FastSACLoss's kernel for plain MLPs (tests/test_uc_sac.py)
  _partial_: true
  num_qvalue_nets: 2
  loss_function: l2
  delta: ${oc.select:user.target_divergence,0.5}   # target divergence (Table 4.1: shaky 0.3, laggy 0.5, twitchy 1.2)
  risk_discount: true      # D' = sum_k (1 - risk_k) KL_k (Eq. 4.12); false: plain KL
  prior_clip: 0.99         # |user command| clip before atanh (the prior lives in pre-tanh space)
  # alpha = exp(log_alpha): the Lagrange multiplier of the constraint D' <= delta, adapted by dual ascent
  # (loss_alpha = log_alpha (delta - D')). 1.0 as sac.yaml: the KL then starts out weighted like SAC's
  # entropy term (a fresh policy, std ~1, is ~1.5-8 nats over 2 dims from a 0.3-std prior, above every delta)
  alpha_init: 1.0
gamma: 0.99
tau: 0.005
lr: 3.0e-4          # one value, or per loss parameter group: {actor_network_params: .., qvalue_network_params: .., log_alpha: ..}
