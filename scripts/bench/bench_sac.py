"""SAC gradient updates per second on one core: wcrl (TorchRL SACLoss / FastSACLoss) vs. Stable-Baselines3.

Same problem for all: observation dim 16, action dim 2 in [-1, 1], batch 256, a 2 x 256 ReLU
tanh-Gaussian actor and twin 2 x 256 ReLU critics over (observation, action), Adam 3e-4,
gamma 0.99, tau 0.005, automatic temperature (target entropy -2), a replay buffer pre-filled with
random transitions. One update = sample a batch, compute the losses, backward, optimizer steps,
target update. The transitions also carry the user prior (``user_prior_loc``, ``user_prior_scale``) and
the ``risk`` at s and s' (what the shared-control env writes); each wcrl variant's buffer keeps what its
loss reads (``loss.in_keys``, as ``wcrl.train`` does). Timed:

  (a) wcrl + TorchRL SACLoss: the training step of ``wcrl.train`` itself (``wcrl.algos.gradient_step`` on a
      TorchRL ReplayBuffer sample: loss, sum of loss_*, one backward, one Adam per parameter group
      of ``wcrl.algos.param_groups`` (fused, ``train.fused_optimizer=true``), the target updater of
      ``wcrl.algos.build_sac`` (``wcrl.losses.FusedSoftUpdate``: TorchRL's SoftUpdate, one fused lerp)),
      with TorchRL's ``SACLoss`` (conf/algo/sac_torchrl.yaml);
  (b) the same step with ``wcrl.losses.FastSACLoss`` (conf/algo/sac.yaml, the default): exactly
      what ``python -m wcrl.train`` runs per gradient update;
  (b1-b3) with ``--ablate``: (b) with plain Adam (``train.fused_optimizer=false``) and with TorchRL's
      ``SoftUpdate``, one at a time and both (what each of those choices gives);
  (b') with ``--compile``: (b) with FastSACLoss(compile=True);
  (c) Stable-Baselines3 ``SAC.train(gradient_steps=N, batch_size=256)``, MlpPolicy with
      net_arch=[256, 256] (SB3 is a benchmark-only dependency: ``pip install stable-baselines3``);
  (u) the same step as (b) with ``wcrl.losses.UserCompliantSACLoss`` (conf/algo/uc_sac.yaml:
      user-compliant SAC, KL to the user prior in place of the entropy term, on FastSACLoss's kernel).

torch runs on one thread. The variants are interleaved (order rotated every round) so that load
from other processes hits them alike; the figures are medians over the rounds. "updates/s" is wall
clock (what the target is about); "per CPU-s" divides by this thread's CPU time instead, which
other processes on a busy machine disturb less (they still share caches and memory bandwidth).
Targets (issues): (b) >= 1.5 x (c) in updates/s; (u) at most 15% more time per update than (b).

    python scripts/bench/bench_sac.py [--repeats 7] [--updates 200] [--warmup 30] [--compile] [--ablate]
                                [--no-sb3] [--no-uc] [--buffer 100000] [--threads 1] [--device cpu|cuda]
                                [--out docs/results/bench_sac_<device>.md]

``--device cuda``: the wcrl variants run as ``train.device=cuda`` does it (networks, optimizers and the
replay storage on the GPU; each timed round ends with ``torch.cuda.synchronize``) and SB3 with
``device="cuda"``, on the same card; ``--out`` writes the table with the card's (or CPU's) name.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import time
import warnings
from pathlib import Path

import numpy as np
import torch

OBS, ACT, BATCH, HIDDEN = 16, 2, 256, (256, 256)
LR, GAMMA, TAU = 3e-4, 0.99, 0.005
TARGET = 1.5
UC_TARGET = 1.15  # max time per update of (u) / (b)


# ------------------------------------------------------------------------------------ wcrl
def make_wcrl(loss_cls, buffer_size: int, seed: int, fused_adam: bool = True, fused_update: bool = True,
              device: str | torch.device = "cpu", **loss_kwargs):
    """Loss, optimizers, target updater and filled buffer exactly as wcrl.algos / wcrl.train set them up
    (by default; ``fused_adam`` / ``fused_update`` False for the ablation); returns ``run(n)`` doing n
    ``wcrl.algos.gradient_step`` (what ``wcrl.train.Trainer._update`` does; no simulator import), and the loss. ``device``: as ``train.device`` does it (networks built
    on the CPU then moved, before the optimizers; the replay storage on the device)."""
    from tensordict import TensorDict
    from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
    from torchrl.objectives import SoftUpdate

    from wcrl.algos import gradient_step, param_groups
    from wcrl.losses import FusedSoftUpdate
    from wcrl.models import sac_actor_critic

    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    actor, qvalue = sac_actor_critic(OBS, spec, hidden=HIDDEN, activation="relu")
    loss = loss_cls(actor_network=actor, qvalue_network=qvalue, action_spec=spec, num_qvalue_nets=2,
                    loss_function="l2", alpha_init=1.0, target_entropy="auto", **loss_kwargs)
    loss.make_value_estimator(gamma=GAMMA)
    updater = (FusedSoftUpdate if fused_update else SoftUpdate)(loss, tau=TAU)
    device = torch.device(device)
    if device.type != "cpu":
        loss.to(device)
    optimizers = {name: torch.optim.Adam(params, lr=LR, fused=fused_adam)
                  for name, params in param_groups(loss).items()}
    g = torch.Generator().manual_seed(seed)
    n = buffer_size
    done = torch.rand(n, 1, generator=g) < 0.05

    def prior():  # the user prior and the risk, as the shared-control env writes them
        return {"user_prior_loc": torch.rand(n, ACT, generator=g) * 2 - 1, "user_prior_scale": torch.full((n, ACT), 0.3),
                "risk": torch.rand(n, ACT, generator=g) * (torch.rand(n, 1, generator=g) < 0.2)}

    data = TensorDict({
        "observation": torch.randn(n, OBS, generator=g),
        "action": torch.rand(n, ACT, generator=g) * 2 - 1,
        **prior(),
        "next": {"observation": torch.randn(n, OBS, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "done": done, "terminated": done.clone(), **prior()},
    }, [n])
    buffer = ReplayBuffer(storage=LazyTensorStorage(n, device=device), batch_size=BATCH)
    buffer.extend(data.select(*loss.in_keys, strict=False))

    def run(steps: int) -> None:
        for _ in range(steps):
            gradient_step(loss, optimizers, updater, buffer.sample())
        if device.type == "cuda":
            torch.cuda.synchronize(device)  # the timed work is the GPU's, not only its launch

    return run, loss


# ------------------------------------------------------------------------------------ SB3
def make_sb3(buffer_size: int, seed: int, device: str | torch.device = "cpu"):
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    class _Env(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (ACT,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros(OBS, np.float32), {}

        def step(self, action):
            return np.zeros(OBS, np.float32), 0.0, False, False, {}

    model = SAC("MlpPolicy", _Env(), learning_rate=LR, buffer_size=buffer_size, learning_starts=0, batch_size=BATCH,
                tau=TAU, gamma=GAMMA, ent_coef="auto", target_entropy="auto",
                policy_kwargs=dict(net_arch=list(HIDDEN)), device=str(device), seed=seed)
    model.set_logger(configure(None, []))
    rb = model.replay_buffer
    rng = np.random.default_rng(seed)
    rb.observations[:] = rng.standard_normal(rb.observations.shape, dtype=np.float32)
    rb.next_observations[:] = rng.standard_normal(rb.next_observations.shape, dtype=np.float32)
    rb.actions[:] = rng.uniform(-1, 1, rb.actions.shape).astype(np.float32)
    rb.rewards[:] = rng.standard_normal(rb.rewards.shape, dtype=np.float32)
    rb.dones[:] = rng.random(rb.dones.shape) < 0.05
    rb.full, rb.pos = True, 0

    def run(steps: int) -> None:
        model.train(gradient_steps=steps, batch_size=BATCH)
        if torch.device(device).type == "cuda":
            torch.cuda.synchronize(torch.device(device))

    return run, model


def _n_params(module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


# ------------------------------------------------------------------------------------ main
def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7, help="timed rounds (each times every variant once)")
    ap.add_argument("--updates", type=int, default=200, help="gradient updates per variant per round")
    ap.add_argument("--warmup", type=int, default=30, help="untimed updates per variant first")
    ap.add_argument("--buffer", type=int, default=100_000, help="replay buffer size (pre-filled)")
    ap.add_argument("--compile", action="store_true", help="also time FastSACLoss(compile=True)")
    ap.add_argument("--ablate", action="store_true", help="also time (b) with plain Adam and/or TorchRL's SoftUpdate")
    ap.add_argument("--no-sb3", action="store_true", help="skip Stable-Baselines3 (no ratio vs. SB3)")
    ap.add_argument("--no-uc", action="store_true", help="skip the user-compliant SAC loss (u)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu", help="cpu | cuda | cuda:N: wcrl's networks, optimizers and replay storage "
                    "(train.device) and SB3's device")
    ap.add_argument("--out", type=Path, default=None, help="also write the table as Markdown (with the machine) here")
    ap.add_argument("--matmul-precision", choices=("highest", "high", "medium"), default="highest",
                    help="torch.set_float32_matmul_precision for every variant, SB3 included (train.matmul_precision); "
                         "medium: bf16 matmuls (AMX / AVX-512 BF16 CPUs), fp32 accumulation")
    args = ap.parse_args(argv)

    torch.set_num_threads(args.threads)
    torch.set_float32_matmul_precision(args.matmul_precision)
    from wcrl.collection import resolve_device

    dev = resolve_device(args.device)
    warnings.filterwarnings("ignore", category=UserWarning)
    from torchrl.objectives import SACLoss

    from wcrl.losses import FastSACLoss, UserCompliantSACLoss

    variants: dict = {}  # name -> run(n_updates)
    variants["(a) wcrl + TorchRL SACLoss"], loss_a = make_wcrl(SACLoss, args.buffer, args.seed, device=dev)
    variants["(b) wcrl + FastSACLoss"], loss_b = make_wcrl(FastSACLoss, args.buffer, args.seed, device=dev)
    assert loss_b.fast_path_reason() is None, loss_b.fast_path_reason()
    uc_key = "(u) wcrl + UserCompliantSACLoss"
    if not args.no_uc:
        variants[uc_key], loss_u = make_wcrl(UserCompliantSACLoss, args.buffer, args.seed, device=dev, delta=0.5)
        assert loss_u.fast_path_reason() is None, loss_u.fast_path_reason()
    if args.compile:
        t0 = time.perf_counter()
        variants["(b') wcrl + FastSACLoss(compile)"], _ = make_wcrl(FastSACLoss, args.buffer, args.seed, device=dev, compile=True)
        variants["(b') wcrl + FastSACLoss(compile)"](1)
        print(f"compile: first update {time.perf_counter() - t0:.1f} s")
    if args.ablate:
        variants["(b1) (b) with plain Adam"], _ = make_wcrl(FastSACLoss, args.buffer, args.seed, device=dev, fused_adam=False)
        variants["(b2) (b) with TorchRL SoftUpdate"], _ = make_wcrl(FastSACLoss, args.buffer, args.seed, device=dev, fused_update=False)
        variants["(b3) (b) with both"], _ = make_wcrl(FastSACLoss, args.buffer, args.seed, device=dev, fused_adam=False,
                                                  fused_update=False)
    sb3_key = "(c) Stable-Baselines3 SAC"
    if not args.no_sb3:
        try:
            variants[sb3_key], model = make_sb3(args.buffer, args.seed, device=dev)
        except ImportError:
            print("stable-baselines3 not installed (pip install stable-baselines3): skipping (c)")
        else:
            n_wcrl = _n_params(loss_a)
            n_sb3 = _n_params(model.actor) + _n_params(model.critic) + 1
            print(f"trainable parameters: wcrl {n_wcrl}, SB3 {n_sb3}")
    torch.set_num_threads(args.threads)  # in case an import changed it
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), float32 matmul precision "
          f"{torch.get_float32_matmul_precision()}; batch {BATCH}, {args.updates} updates x {args.repeats} interleaved "
          f"rounds per variant; device {dev} ({machine(dev)})")

    for run in variants.values():
        run(args.warmup)
    names = list(variants)
    per: dict[str, list[float]] = {k: [] for k in names}
    cpu: dict[str, list[float]] = {k: [] for k in names}
    for r in range(args.repeats):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            c0, t0 = time.thread_time(), time.perf_counter()
            variants[name](args.updates)
            per[name].append(args.updates / (time.perf_counter() - t0))
            cpu[name].append(args.updates / (time.thread_time() - c0))
        print(f"round {r + 1}/{args.repeats}: "
              + ", ".join(f"{k.split()[0]} {per[k][-1]:.0f}/s ({cpu[k][-1]:.0f})" for k in names))

    med = {k: statistics.median(v) for k, v in per.items()}
    medc = {k: statistics.median(v) for k, v in cpu.items()}
    print()
    print(f"{'variant':38s} {'updates/s':>10s} {'ms/update':>10s} {'min..max /s':>14s} {'per CPU-s':>10s}")
    for k in names:
        print(f"{k:38s} {med[k]:10.1f} {1e3 / med[k]:10.2f} {min(per[k]):6.0f}..{max(per[k]):<6.0f} {medc[k]:10.1f}")
    out = {"updates_per_s": med}
    fast_key = names[1]
    if uc_key in med:
        # time per update (u) / (b): ratio of the medians and median of the per-round ratios
        ratio = med[fast_key] / med[uc_key]
        rr = statistics.median(f / u for f, u in zip(per[fast_key], per[uc_key]))
        out["ratio_uc_vs_fast_time"] = ratio
        verdict = "PASS" if ratio <= UC_TARGET else "FAIL"
        print(f"{verdict}: (u) UserCompliantSACLoss {med[uc_key]:.1f} updates/s, {ratio:.3f} x the time of (b) "
              f"FastSACLoss per update (median per-round ratio {rr:.3f}; target <= {UC_TARGET})")
    if sb3_key in med:
        # ratio of medians, and the median of the per-round ratios (both variants timed back to back)
        for k in names[:-1]:
            rr = statistics.median(a / c for a, c in zip(per[k], per[sb3_key]))
            print(f"{k.split()[0]} / (c) = {med[k] / med[sb3_key]:.2f}  (median per-round ratio {rr:.2f})")
        ratio = med[fast_key] / med[sb3_key]
        out["ratio_fast_vs_sb3"] = ratio
        verdict = "PASS" if ratio >= TARGET else "FAIL"
        print(f"{verdict}: wcrl + FastSACLoss at {ratio:.2f} x SB3's updates/s (target >= {TARGET} x)")
    print(f"(b) / (a) = {med[names[1]] / med[names[0]]:.2f}")
    if args.out:
        sb3 = med.get(sb3_key)
        rows = [f"`python scripts/bench/bench_sac.py --device {args.device} --repeats {args.repeats} --updates {args.updates}`"
                f" on {machine(dev)}: torch {torch.__version__}, {torch.get_num_threads()} CPU thread(s), float32 matmul "
                f"precision {torch.get_float32_matmul_precision()}, batch {BATCH}, medians of {args.repeats} interleaved rounds.",
                "", "| training step | updates/s | ms/update | x SB3 |", "|---|---|---|---|"]
        for k in names:
            rows.append(f"| {k} | {med[k]:.1f} | {1e3 / med[k]:.2f} | {f'{med[k] / sb3:.2f}' if sb3 else '-'} |")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(rows) + "\n")
        print(f"wrote {args.out}")
    return out


def machine(device: torch.device) -> str:
    """The card's name on a GPU, else the CPU's model name."""
    from wcrl.machine import device_name

    return device_name(device)


if __name__ == "__main__":
    main()
