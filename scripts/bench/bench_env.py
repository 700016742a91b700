"""Env throughput: wcrl vs. raw PyBullet doing the same physics steps and ray batch.

Runs the transformed env (observation assembly included) with random actions on the WST track,
in one process with torch on one thread, through ``step_and_maybe_reset`` (what a TorchRL
collector calls), and splits each step's wall time by instrumenting the simulator
(``WheelchairSim.profile``):

- physics: time inside ``stepSimulation`` (5 sub-steps per control step, motor commands included);
- rays: time inside the one ``rayTestBatch`` of all range sensors;
- Python/TensorDict: everything else (state queries, odometry, task, reward, TensorDict, TorchRL).

raw PyBullet = physics + rays of the same run, so "x raw" = total / raw is wcrl's cost relative to
bare PyBullet doing exactly the same simulation. It does so for one chair (batch size []) and for
N chairs in one natively batched env (``num_envs=N``; TorchRL's per-step cost is shared), and also
times a plain PyBullet loop (same world, same ray batch, random wheel speeds) as a reference.

Targets (issue 2): >= 1000 env steps/s on one core; total <= 1.30 x raw.

    python scripts/bench/bench_env.py [--steps 4000] [--repeats 3] [--num-envs 8] [hydra overrides ...]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pybullet as pb
import torch


def _run(env, sims, steps: int, actions: torch.Tensor) -> tuple[float, float, float]:
    """Seconds per chair-step: total, physics, rays."""
    for sim in sims:
        sim.profile = {}
    td = env.reset()
    t0 = time.perf_counter()
    for i in range(steps):
        td.set("action", actions[i])
        td = env.step_and_maybe_reset(td)[1]
    total = time.perf_counter() - t0
    n = steps * len(sims)
    phys = sum(s.profile.get("physics", 0.0) for s in sims)
    rays = sum(s.profile.get("rays", 0.0) for s in sims)
    for sim in sims:
        sim.profile = None
    return total / n, phys / n, rays / n


def _median(runs):
    return tuple(statistics.median(r[k] for r in runs) for k in range(3))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=4000, help="chair-steps per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--world", default="wst_train")
    ap.add_argument("--num-envs", type=int, default=8, help="chairs of the natively batched env")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. robot.caster_model=swivel")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)

    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("config", [f"world={args.world}", *args.overrides])
    gen = torch.Generator().manual_seed(0)
    results = {}
    n = args.num_envs
    for label, num_envs in (("1 chair", None), (f"{n} chairs batched", n)):
        env = make_env(cfg, num_envs=num_envs)
        sims = env.base_env.sims
        k = len(sims)
        steps = max(1, args.steps // k)
        shape = (steps, 2) if num_envs is None else (steps, k, 2)
        actions = torch.rand(shape, generator=gen) * 2 - 1
        _run(env, sims, min(steps, 200), actions)  # warm-up
        results[label] = _median([_run(env, sims, steps, actions) for _ in range(args.repeats)])
        env.close()

    # reference: a bare PyBullet loop in the same world (no wcrl code at all)
    env = make_env(cfg)
    sim = env.base_env.sim
    c, n_sub = sim.client, int(round(sim.physics.control_period / sim.physics.time_step))
    sim.reset(sim.world.scenarios[0].start)
    wheels, torque = sim.wheel_joints, sim.robot.max_wheel_torque
    speeds = np.random.default_rng(0).uniform(-3.9, 3.9, size=(args.steps, 2)).tolist()
    t0 = time.perf_counter()
    for i in range(args.steps):
        pb.setJointMotorControlArray(sim.robot_id, wheels, pb.VELOCITY_CONTROL, targetVelocities=speeds[i], forces=[torque, torque], physicsClientId=c)
        for _ in range(n_sub):
            pb.stepSimulation(physicsClientId=c)
        pb.rayTestBatch(sim._ray_from_com, sim._ray_to_com, parentObjectUniqueId=sim.robot_id, parentLinkIndex=-1, collisionFilterMask=1, physicsClientId=c)
    t_ref = (time.perf_counter() - t0) / args.steps
    env.close()

    print(f"world={args.world} sub-steps={n_sub} rays={sim.n_rays} chair-steps={args.steps} repeats={args.repeats} overrides={args.overrides}")
    print(f"{'':22s} {'steps/s':>8s} {'us/step':>8s} {'physics':>8s} {'rays':>8s} {'py/TD':>8s} {'x raw':>6s}")
    for label, (tot, phys, rays) in results.items():
        raw = phys + rays
        print(f"{label:22s} {1 / tot:8.0f} {tot * 1e6:8.1f} {phys * 1e6:8.1f} {rays * 1e6:8.1f} {(tot - raw) * 1e6:8.1f} {tot / raw:6.2f}")
    print(f"{'bare PyBullet loop':22s} {1 / t_ref:8.0f} {t_ref * 1e6:8.1f}")
    for label, (tot, phys, rays) in results.items():
        ratio = tot / (phys + rays)
        print(f"[{label}] {1 / tot:.0f} steps/s (>= 1000: {'PASS' if 1 / tot >= 1000 else 'FAIL'}); "
              f"split physics {phys / tot:.0%} / rays {rays / tot:.0%} / Python+TensorDict {1 - (phys + rays) / tot:.0%}; "
              f"{ratio:.2f} x raw PyBullet (<= 1.30: {'PASS' if ratio <= 1.30 else 'FAIL'})")
    return results


if __name__ == "__main__":
    main()
