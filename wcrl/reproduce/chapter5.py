"""Sec. 5.5 in simulation: the head-control interface with and without assistance.

    python -m wcrl.reproduce table5_5 [--episodes 10] [--assist uc_sac_laggy_dr] [--out docs/results/ch5]
    python -m wcrl.reproduce table5_5 --assist policies/ch4_u4650k/<run>/checkpoints/best.pt   # any checkpoint

The simulated head-control user (``user=head_control``, ``envs/head_user.py``: the autonomous
policy's intent through the head interface's limits: constant forward speed, continuous yaw within
the calibrated range, smoothing lag, occasional large head movements) drives the real-world
circuit (``world=real_circuit``) unassisted and assisted by each shipped model of ``--assist``
(``policies/manifest.yaml`` names, or checkpoint paths: a row named by the checkpoint's run folder). Writes ``table5_5.md`` next to the thesis's numbers
(docs/thesis_notes.md §5: collisions 4.77 -> 0.38 per run, time 159.4 -> 135.4 s, clearance 31.8 -> 36.8 cm,
agreeability 0.74). In simulation a collision ends the episode, so "collisions per run" is the
crash rate (at most 1); the thesis's trials went on after a collision.
"""
from __future__ import annotations

import json
from pathlib import Path

from .chapter4 import counts, fmt, sr_ci
from .common import ROOT, load_manifest
from .stats import frac_ci

THESIS = {"unassisted": (4.77, 159.4, 31.8, None), "assisted": (0.38, 135.4, 36.8, 0.74)}


def table_5_5(rows: list[dict], episodes: int, seed: int) -> str:
    lines = ["| head control | collisions per run [95 % CI] (thesis) | completion time s (thesis) | episode time s | "
             "clearance cm (thesis) | agreeability (thesis) | success rate [95 % CI] |", "|---|---|---|---|---|---|---|"]
    for s in rows:
        ref = THESIS["unassisted" if s["assist"] == "unassisted" else "assisted"]
        n = int(s["episodes"])
        crashes = int(s["crash_episodes"]) if "crash_episodes" in s else round(float(s["crash_rate"]) * n)
        lines.append(f"| {s['assist']} | {frac_ci(crashes, n)} ({fmt(ref[0])}) | {fmt(s['time_s'], 1)} ({fmt(ref[1], 1)}) "
                     f"| {fmt(s['episode_time_s'], 1)} | {fmt(100 * s['clearance_m'], 1)} ({fmt(ref[2], 1)}) "
                     f"| {fmt(s['agreeability'])} ({fmt(ref[3])}) | {sr_ci(s, n_goals=s.get('n_goals', 1))} |")
    return (f"{episodes} episodes each on real_circuit with the simulated head-control user, seed {seed}; "
            "the thesis's real-chair numbers (Sec. 5.5) in brackets. A simulated collision ends the episode, so "
            "collisions per run is the crash rate (its 95 % Wilson interval over the episodes in square brackets); "
            "success rate = reached goals / all goals, its interval over the goals of all episodes.\n\n"
            + "\n".join(lines) + "\n")


def assist_row(name: str, manifest: dict) -> tuple[str, str]:
    """``(row label, checkpoint)`` of one ``--assist`` entry: ``none``, a ``policies/manifest.yaml`` name,
    or a checkpoint file (labelled by its run folder: ``<run>/checkpoints/best.pt`` -> ``<run>``)."""
    if name == "none":
        return name, "none"
    if name in manifest:
        return name, str(ROOT / manifest[name])
    path = Path(name)
    if path.is_file():
        run = path.parent.parent if path.parent.name == "checkpoints" else path.parent
        return run.name or path.stem, str(path)
    raise SystemExit(f"--assist {name!r}: neither a policies/manifest.yaml entry nor a checkpoint file")


def run_table5_5(args) -> str:
    from ..config import compose
    from ..evaluate_shared import evaluate_user

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    rows = []
    for name, ckpt in [assist_row(a.strip(), manifest) for a in ["none", *args.assist.split(",")] if a.strip()]:
        cfg = compose("evaluate_shared", [f"assist={ckpt}", "world=real_circuit", "eval.scenario=circuit",
                                          f"eval.episodes={args.episodes}", f"eval.num_envs={args.num_envs}",
                                          f"seed={args.seed}", "eval.draw_episodes=0"])
        s, eps = evaluate_user(cfg, "head_control")
        s["assist"] = "unassisted" if name == "none" else name
        s.update(counts(eps))
        rows.append(s)
        print(json.dumps(s), flush=True)
    text = table_5_5(rows, args.episodes, args.seed)
    (out / "table5_5.md").write_text(text)
    (out / "table5_5.json").write_text(json.dumps(rows, indent=2))
    print(text)
    return text
