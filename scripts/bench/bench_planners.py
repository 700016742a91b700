"""Decision rate of every driver on this CPU, next to the thesis's control rates (issue 5).

One decision = what a driver does per control step to turn its inputs into a command:

- DWA: ``DWAPlanner.act`` (the dynamic-window search over the map; A* replans at subgoal changes
  included, so they show in the p99), timed while it drives wst_train Sc.1 and Sc.2 (the env step
  is not timed);
- DLAFF (sonar / LiDAR): ``DLAFF.damp`` of one user command at batch 1, on the readings of that drive
  (LiDAR: random ranges, 91 beams; the cost depends on the sizes only);
- scripted PathFollower: ``PathFollower.act`` on the same drive's poses;
- RL: the shipped SAC policy (``policies/sac_wst/policy.pt`` via ``wcrl.evaluate.load_policy``) at
  batch 1, ``wcrl.evaluate.decision_latency`` (deterministic actor forward, no env step);
- TEB: not implemented (no Python reference implementation; the thesis's rate is listed alone).

    python scripts/bench/bench_planners.py [--steps 400] [--samples 1000] [--threads 1] [--out FILE.md]

Prints a Markdown table: p50 / p99 ms per decision and the rate 1 / p50, with the thesis's rates
(Sec. 3.5.2: TEB 7 Hz, DWA 13 Hz, RL 115 Hz, measured on the thesis's hardware, not this one).
Timings on a shared machine vary: the load average is printed with the table.
"""
from __future__ import annotations

from wcrl.machine import cpu_name  # noqa: E402

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

THESIS_HZ = {"TEB": "7", "DWA": "13", "RL": "115"}


def _stats(times: list[float]) -> dict:
    p50, p99 = np.percentile(times, [50, 99])
    return {"p50_ms": 1e3 * p50, "p99_ms": 1e3 * p99, "rate_hz": 1.0 / p50, "n": len(times)}




def drive_dwa(steps: int) -> tuple[list[float], list[dict]]:
    """Drive Sc.1 and Sc.2 with the DWA planner; per-decision times and the inputs seen."""
    from wcrl.baselines.run_planner import make_planner
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("planner", [])
    env = make_env(cfg)
    base = env.base_env
    times, inputs = [], []
    for name in ("sc1", "sc2"):
        sc = base.world.scenario(name)
        planner = make_planner(cfg, base.world, sc, base.sim.physics.control_period)
        base.set_scenario(name)
        td = env.reset()
        planner.reset()
        for _ in range(steps):
            pose, vel = td["true_pose"].numpy(), td["velocity"].numpy()
            t0 = time.perf_counter()
            a = planner.act(pose, velocity=vel, subgoal_index=int(td["subgoal_index"]))
            times.append(time.perf_counter() - t0)
            inputs.append({"scenario": name, "pose": pose.copy(), "sonar": td["sonar"].numpy().copy(), "velocity": vel.copy()})
            td.set("action", torch.as_tensor(a, dtype=torch.float32))
            td = env.step(td)["next"]
            if bool(td["done"]):
                td = env.reset()
                planner.reset()
    env.close()
    return times, inputs


def bench_dlaff(inputs: list[dict], samples: int) -> dict[str, dict]:
    from wcrl.baselines.dlaff import DLAFF

    rng = np.random.default_rng(0)
    out = {}
    for sensor in ("sonar", "lidar"):
        dl = DLAFF.from_sensor(sensor)
        times = []
        for i in range(samples + 20):
            rec = inputs[i % len(inputs)]
            user = torch.as_tensor(rng.uniform(-1, 1, 2), dtype=torch.float32)
            ranges = (torch.as_tensor(rec["sonar"]) if sensor == "sonar"
                      else torch.as_tensor(rng.uniform(0.1, 5.6, dl.n_readings), dtype=torch.float32))
            vel = torch.as_tensor(rec["velocity"], dtype=torch.float32)
            t0 = time.perf_counter()
            dl.damp(user, ranges, vel)
            if i >= 20:
                times.append(time.perf_counter() - t0)
        out[f"DLAFF ({sensor})"] = _stats(times)
    return out


def bench_follower(inputs: list[dict], samples: int) -> dict:
    from wcrl.drivers import PathFollower
    from wcrl.sim.world import load_world

    world = load_world("wst_train")
    followers = {s.name: PathFollower(list(s.path)) for s in world.scenarios}
    times = []
    for i in range(samples):
        rec = inputs[i % len(inputs)]
        f = followers[rec["scenario"]]
        t0 = time.perf_counter()
        f.act(rec["pose"], rec["sonar"][:5])
        times.append(time.perf_counter() - t0)
    return _stats(times)


def bench_rl(checkpoint: str, samples: int) -> dict:
    from wcrl.evaluate import decision_latency, load_policy

    env, policy, _ = load_policy(checkpoint)
    lat = decision_latency(policy, env, samples)
    env.close()
    return {"p50_ms": lat["p50_ms"], "p99_ms": lat["p99_ms"], "rate_hz": lat["rate_hz"], "n": samples}


def table(rows: dict[str, dict | None]) -> str:
    lines = ["| method | p50 ms / command | p99 ms / command | rate (1 / p50) | thesis rate |", "|---|---|---|---|---|"]
    for name, r in rows.items():
        key = "DWA" if name.startswith("DWA") else ("RL" if name.startswith("RL") else name.split()[0])
        thesis = f"{THESIS_HZ[key]} Hz" if key in THESIS_HZ else "-"
        if r is None:
            lines.append(f"| {name} | not implemented: no Python reference implementation | - | - | {thesis} |")
        else:
            lines.append(f"| {name} | {r['p50_ms']:.3f} | {r['p99_ms']:.3f} | {r['rate_hz']:.0f} Hz | {thesis} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=400, help="DWA decisions per scenario (Sc.1, Sc.2)")
    ap.add_argument("--samples", type=int, default=1000, help="decisions timed for the other drivers")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (batch-1 policies are fastest on 1)")
    ap.add_argument("--checkpoint", default="policies/sac_wst/policy.pt")
    ap.add_argument("--out", default=None, help="also write the table (Markdown) to this file")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    dwa_times, inputs = drive_dwa(args.steps)
    rows: dict[str, dict | None] = {"DWA (A* plan + dynamic window)": _stats(dwa_times)}
    rows["TEB"] = None
    rows.update(bench_dlaff(inputs, args.samples))
    rows["scripted PathFollower"] = bench_follower(inputs, args.samples)
    rows["RL (SAC, policies/sac_wst)"] = bench_rl(args.checkpoint, args.samples)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    head = (f"Decision latency per command on this CPU ({cpu_name()}, {os.cpu_count()} cores, torch threads "
            f"{args.threads}, load average {load:.1f} at the end). DWA: {len(dwa_times)} decisions driving wst_train "
            f"Sc.1 + Sc.2 (A* replans included); others: {args.samples} decisions at batch 1. Thesis rates: Sec. 3.5.2, "
            "on the thesis's hardware.")
    text = head + "\n\n" + table(rows) + "\n"
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
