"""Whole-scenario check of every kept checkpoint of a run (``train.keep_every``): which one to ship.

The in-training evaluation (5 episodes) is a noisy selector, and on the WST track the policies swing
between 0 % and 100 % on Sc.1 from one 25k-step checkpoint to the next. This script runs each
``checkpoints/step_<N>.pt`` of a run (and ``best.pt`` / ``last.pt`` with ``--all``) for
``--episodes`` deterministic episodes per scenario from the scenario starts with the tables'
jitter (conf/evaluate.yaml: 0.1 m / 5 deg, as ``wcrl.evaluate``), the same start poses for every checkpoint
(``--seed``), and prints full success, goal success and collisions per scenario. Results are cached
in ``<run>/checkpoints/scan.json`` (keyed by file, size, mtime and the settings), so a re-run during
training only evaluates the new snapshots. The ranking: mean full success over the scenarios,
then mean goal success, then fewer collisions.

    python scripts/scan_checkpoints.py outputs/train/sac_wst_rcal2_seed0 [--scenarios sc1 sc2]
                                       [--episodes 5] [--seed 7] [--min-step 0] [--all]
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import torch

from wcrl.checkpoint import write_text_atomic
from wcrl.evaluate import eval_task_overrides, load_policy, run_episodes, summarise


def checkpoints(run: Path, min_step: int = 0, include_named: bool = False) -> list[Path]:
    """The run's ``step_<N>.pt`` files in step order (from ``min_step``), then best.pt / last.pt if asked."""
    ck = run / "checkpoints" if (run / "checkpoints").is_dir() else run
    if not ck.is_dir():
        raise SystemExit(f"{run}: no checkpoints folder (a training run directory or its checkpoints/)")
    steps = sorted((int(m.group(1)), p) for p in ck.glob("step_*.pt") if (m := re.fullmatch(r"step_(\d+)\.pt", p.name)))
    out = [p for s, p in steps if s >= min_step]
    if include_named:
        out += [ck / n for n in ("best.pt", "last.pt") if (ck / n).is_file()]
    if not out:
        raise SystemExit(f"{ck}: no step_<N>.pt checkpoints (train with train.keep_every=25000) and --all not given")
    return out


def scan_one(path: Path, scenarios: list[str], episodes: int, seed: int) -> dict:
    """{scenario: {full_success, goal_success, collisions}} (``wcrl.evaluate.summarise``'s figures)."""
    env, policy, _ = load_policy(path, task_overrides=eval_task_overrides())
    try:
        env.set_seed(seed)
        out = {}
        for sc in scenarios:
            s = summarise(run_episodes(env, policy, sc, episodes, deterministic=True), env.base_env.world.name, path.name)
            out[sc] = {"full_success": s["full_success"], "goal_success": s["goal_success"], "collisions": s["collisions_per_episode"]}
    finally:
        env.close()
    return out


def rank_key(res: dict) -> tuple[float, float, float]:
    vals = list(res.values())
    return (float(np.mean([v["full_success"] for v in vals])), float(np.mean([v["goal_success"] for v in vals])),
            -float(np.mean([v["collisions"] for v in vals])))


def scan(run: Path, scenarios: list[str], episodes: int, seed: int, min_step: int = 0, include_named: bool = False) -> list[dict]:
    paths = checkpoints(run, min_step, include_named)
    cache_path = paths[0].parent / "scan.json"
    try:
        cache = json.loads(cache_path.read_text()) if cache_path.is_file() else {}
    except json.JSONDecodeError:
        print(f"{cache_path}: unreadable cache, evaluating anew")
        cache = {}
    rows = []
    for p in paths:
        st = p.stat()
        key = f"{p.name}|{st.st_size}|{st.st_mtime_ns}|{','.join(scenarios)}|{episodes}|{seed}"
        if key not in cache:
            step = int(torch.load(p, map_location="cpu", weights_only=True)["step"])
            cache[key] = {"file": p.name, "step": step, "results": scan_one(p, scenarios, episodes, seed)}
            write_text_atomic(json.dumps(cache, indent=1), cache_path)
        rows.append(cache[key])
    return rows


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path)
    ap.add_argument("--scenarios", nargs="+", default=["sc1", "sc2"])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--min-step", type=int, default=0)
    ap.add_argument("--all", action="store_true", help="also best.pt and last.pt")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    rows = scan(args.run, args.scenarios, args.episodes, args.seed, args.min_step, args.all)
    j = eval_task_overrides()
    print(f"{args.run}: {args.episodes} deterministic episodes per scenario from the starts "
          f"({j['eval_start_jitter']:g} m / {j['eval_yaw_jitter_deg']:g} deg jitter, seed {args.seed})")
    print("| checkpoint | step | " + " | ".join(f"{s} full / goals / coll" for s in args.scenarios) + " |")
    print("|---|---|" + "---|" * len(args.scenarios))
    for r in rows:
        cells = [f"{r['results'][s]['full_success']:.0%} / {r['results'][s]['goal_success']:.0%} / {r['results'][s]['collisions']:.2f}"
                 for s in args.scenarios]
        print(f"| {r['file']} | {r['step']} | " + " | ".join(cells) + " |")
    best = max(rows, key=lambda r: rank_key(r["results"]))
    print(f"best: {best['file']} (step {best['step']}): mean full success, then goal success, then collisions")
    return rows


if __name__ == "__main__":
    main()
