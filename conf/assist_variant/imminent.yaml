# @package _global_
# UC-SAC with the footprint risk set to flag imminent crashes only (docs/decisions.md "A risk that flags what
# crashes"): the command's footprint predicted 0.25 s ahead, risk 1 at the crash range (0.05 m), the setting
# `python -m wcrl.reproduce risk_calibration` chooses in the procedural buildings (at most 5 % false alarms
# for every user, the most crashes foreseen). table4 --from names its runs `uc_sac_<user>_footprint_h0.25_m0.05`.
task:
  risk:
    mode: footprint
    horizon: 0.25
    min_safety_range: 0.05
    scale: 0.05
