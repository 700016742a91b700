# @package _global_
# UC-SAC without the risk discount (Fig. 4.7's ablation: Eq. 4.12's KL not discounted by the risk; the
# literal risk stays in the observation, as in the three committed seeds of policies/ch4_u4650k).
algo:
  loss:
    risk_discount: false
