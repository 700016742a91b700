# variant -> shipped checkpoint (scripts/table3_4.py, table3_5.py)
baseline: policies/sac_wst/policy.pt
dqn: policies/dqn_wst/policy.pt
