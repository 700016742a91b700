"""Sec. 5.5 in simulation: the head-control interface with and without assistance.

    python scripts/table5_5.py [--episodes 10] [--assist uc_sac_laggy_wst,uc_sac_laggy_dr] [--out docs/results/ch5]

The simulated head-control user (``user=head_control``, ``envs/head_user.py``: the autonomous
policy's intent through the head interface's limits: constant forward speed, continuous yaw within
the calibrated range, smoothing lag, occasional large head movements) drives the real-world
circuit (``world=real_circuit``) unassisted and assisted by each shipped model of ``--assist``
(``policies/manifest.yaml`` names). Writes ``table5_5.md`` next to the thesis's numbers
(docs/thesis_notes.md §5: collisions 4.77 -> 0.38 per run, time 159.4 -> 135.4 s, clearance 31.8 -> 36.8 cm,
agreeability 0.74). In simulation a collision ends the episode, so "collisions per run" is the
crash rate (at most 1); the thesis's trials went on after a collision.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from wcrl.config import compose
from wcrl.evaluate_shared import evaluate_user
from wcrl.reproduce import load_manifest
from wcrl.reproduce_shared import fmt

ROOT = Path(__file__).resolve().parents[1]
THESIS = {"unassisted": (4.77, 159.4, 31.8, None), "assisted": (0.38, 135.4, 36.8, 0.74)}


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--num-envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--assist", default="uc_sac_laggy_wst,uc_sac_laggy_dr")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "ch5"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    rows = []
    for name in ["none"] + [a.strip() for a in args.assist.split(",") if a.strip()]:
        ckpt = "none" if name == "none" else str(ROOT / manifest[name])
        cfg = compose("evaluate_shared", [f"assist={ckpt}", "world=real_circuit", "eval.scenario=circuit",
                                          f"eval.episodes={args.episodes}", f"eval.num_envs={args.num_envs}",
                                          f"seed={args.seed}", "eval.draw_episodes=0"])
        s, _ = evaluate_user(cfg, "head_control")
        s["assist"] = "unassisted" if name == "none" else name
        rows.append(s)
        print(json.dumps(s), flush=True)
    lines = ["| head control | collisions per run (thesis) | completion time s (thesis) | episode time s | "
             "clearance cm (thesis) | agreeability (thesis) | success rate |", "|---|---|---|---|---|---|---|"]
    for s in rows:
        ref = THESIS["unassisted" if s["assist"] == "unassisted" else "assisted"]
        lines.append(f"| {s['assist']} | {fmt(s['crash_rate'])} ({fmt(ref[0])}) | {fmt(s['time_s'], 1)} ({fmt(ref[1], 1)}) "
                     f"| {fmt(s['episode_time_s'], 1)} | {fmt(100 * s['clearance_m'], 1)} ({fmt(ref[2], 1)}) "
                     f"| {fmt(s['agreeability'])} ({fmt(ref[3])}) | {fmt(s['success_rate'])} |")
    text = (f"{args.episodes} episodes each on real_circuit with the simulated head-control user, seed {args.seed}; "
            "the thesis's real-chair numbers (Sec. 5.5) in brackets. A simulated collision ends the episode.\n\n"
            + "\n".join(lines) + "\n")
    (out / "table5_5.md").write_text(text)
    (out / "table5_5.json").write_text(json.dumps(rows, indent=2))
    print(text)
    return text


if __name__ == "__main__":
    main()
