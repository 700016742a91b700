# Off-policy training loop (wcrl/train.py). Table 3.3: batch 256, buffer 1e6; the thesis trained
# 15e6 steps.
total_steps: 1000000
num_envs: 8              # chairs in the natively batched training env
frames_per_batch: 64     # env steps per collector batch (a multiple of num_envs)
init_random_steps: 5000  # warm-up with uniform random actions
utd_ratio: 0.25          # gradient updates per env step
batch_size: 256
min_buffer_size: null    # updates wait until the buffer holds this many transitions (null: batch_size);
                         # set it when resuming without the saved buffer (collect with the resumed policy first)
buffer_size: 1000000
worlds: null             # {world: weight}: each chair draws its world from this mix every 20 episodes, e.g.
                         # {procedural: 0.7, wst_train: 0.3} (+experiment=generalist); null: the world group's only
grad_clip: null
eval_every: 25000
eval_episodes: 5
eval_scenarios: null     # null: evaluate on training resets (random scenario, subgoal and start pose); a list,
                         # e.g. [sc1, sc2]: whole scenarios from their starts in turn (what best.pt is chosen on)
eval_start_jitter: 0.1   # m, with eval_scenarios: start jitter of those episodes (as the tables)
eval_yaw_jitter_deg: 5.0
best_metric: return      # what best.pt maximises over the evaluations: return (Sec. 3.5.1) | success, or with
                         # eval_scenarios success_<sc> | goals_<sc>; a list compares in order, e.g. [goals_sc2, return]
checkpoint_every: 25000
keep_every: null         # also keep checkpoints/step_<N>.pt every this many env steps (never overwritten: pick a
                         # policy afterwards on whole scenarios); null: only last.pt and best.pt
save_buffer: false       # also checkpoint the replay buffer (large: ~200 B per transition)
resume: auto             # auto: continue from checkpoints/last.pt of the run dir; or a path; or null
torch_threads: 1
device: auto             # where the networks, the loss, the optimizers and the replay storage live: auto (cuda when
                         # PyTorch sees a GPU, else cpu) | cpu | cuda | cuda:N; the simulator, the collector's policy copy
                         # and the in-training evaluation stay on the CPU; checkpoints hold CPU tensors (wcrl/collection.py)
collector: sync          # sync: env steps and updates alternate in this process (bit-reproducible) | async: one worker
                         # process steps the batched env while the learner updates | multi: collector_workers processes,
                         # num_envs / workers chairs each; async / multi keep utd_ratio exactly (policy <= 1 round stale)
collector_workers: null  # multi: worker processes (null: the cores less one, a divisor of num_envs)
collector_start: auto    # async / multi workers: auto (forked on Linux with a CPU learner: ~0.6 s to start, not
                         # ~4 s; else spawned) | spawn (always a fresh interpreter; wcrl/collection.py)
matmul_precision: highest  # torch.set_float32_matmul_precision: highest (fp32) | high | medium (bf16 matmuls on
                           # AMX / AVX-512 BF16 CPUs: ~1.4 x updates/s in scripts/bench/bench_sac.py; not the default)
fused_optimizer: true   # one fused Adam kernel per parameter group (scripts/bench/bench_sac.py: ~+8 % updates/s)
progress_bar: true
