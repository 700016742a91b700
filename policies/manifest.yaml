baseline: policies/sac_wst/policy.pt
dqn: policies/dqn_wst/policy.pt
no_imu: policies/sac_no_imu_wst/policy.pt
history2: policies/sac_history2_wst/policy.pt
uc_sac_shaky: policies/uc_sac_shaky/policy.pt
uc_sac_laggy: policies/uc_sac_laggy/policy.pt
