# python -m wcrl.baselines.run_planner [baseline=dwa] [world=wst_unseen] [planner.episodes=10]
# Drives each scenario with a planner baseline (conf/baseline/dwa.yaml) and writes the evaluation
# tables (eval_summary.{csv,md,json}, eval_episodes.csv), the decision latency and trajectories.png.
defaults:
  - config
  - baseline: dwa
  - _self_

planner:
  scenarios: null          # null: the world's training scenarios (sc1, sc2 / path1, path2)
  episodes: 1              # deterministic planner and simulator: more episodes need a start jitter
  start_jitter: 0.0        # m, per episode, around the scenario start (wcrl.evaluate uses 0.1)
  yaw_jitter_deg: 0.0
  max_steps: null          # null: the world's max_steps
  draw_episodes: 3
  out_dir: .
task:
  reset_mode: eval
hydra:
  run:
    dir: outputs/planner/${baseline.name}/${world.name}/${now:%Y-%m-%d_%H-%M-%S}
