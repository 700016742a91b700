"""Per-segment success of a policy: how often it reaches each subgoal from training starts.

For each subgoal k of a scenario, ``--episodes`` deterministic episodes start as training episodes
do before that subgoal (``task.reset_mode=train`` with the training resets forced to this scenario
and subgoal: ``train_scenario_weights`` / ``train_subgoal_weights``; random start along the
reference path, lateral and yaw jitter) and run until the chair reaches subgoal k ("reached"),
crashes ("crash") or neither within ``--max-steps`` / the episode's end ("other": stuck, circling,
timed out). A whole-scenario evaluation (``wcrl.evaluate``) stops at the first failing segment;
this shows every segment's skill, which is what the training curriculum options act on.
``--draw DIR`` also writes ``DIR/segment_<k>.png``: those episodes' trajectories on the map (end
point marked, crashes as red x), which shows *how* a segment fails (circling, parked behind a wall).

    python scripts/segment_success.py policies/sac_wst/policy.pt [--scenario sc2] [--episodes 30]
                                      [--max-steps 600] [--seed 1] [--draw DIR]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from wcrl.evaluate import load_policy, run_segment


def segment_success(checkpoint: str, scenario: str, episodes: int, max_steps: int = 600, seed: int = 1,
                    draw: Path | None = None) -> list[dict]:
    """One row per subgoal: {subgoal, task, episodes, reached, crash, other} (rates); with ``draw``, the
    trajectories of each subgoal's episodes in ``draw/segment_<k>.png``."""
    env, policy, _ = load_policy(checkpoint, task_overrides={"reset_mode": "train"})
    try:
        world = env.base_env.world
        sc = world.scenario(scenario)
        if not sc.train:
            raise SystemExit(f"scenario {scenario!r} is not a training scenario of {world.name!r}: no training starts")
    finally:
        env.close()
    rows = []
    for k in range(len(sc.subgoals)):
        weights = [0.0] * len(sc.subgoals)
        weights[k] = 1.0
        env, policy, _ = load_policy(checkpoint, task_overrides={
            "reset_mode": "train", "train_scenario_weights": {scenario: 1.0},
            "train_subgoal_weights": {scenario: weights}, "train_scenario_start_p": 0.0})
        env.set_seed(seed)
        counts = {"reached": 0, "crash": 0, "other": 0}
        trajs = []
        try:
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                for ep in range(episodes):
                    out, xy = run_segment(env, policy, k, max_steps)
                    counts[out] += 1
                    trajs.append({"xy": xy, "label": f"#{ep} {out}", "crashes": xy[-1:] if out == "crash" else None})
            task = sc.tasks[k] if k < len(sc.tasks) else None
            if draw is not None:
                from wcrl.render import render_world

                Path(draw).mkdir(parents=True, exist_ok=True)
                render_world(env.base_env.world, Path(draw) / f"segment_{k}.png", trajectories=trajs,
                             title=f"{Path(checkpoint).parent.name}: {scenario} subgoal {k} (task {task}), training starts")
        finally:
            env.close()
        rows.append({"subgoal": k, "task": task, "episodes": episodes, **{n: c / episodes for n, c in counts.items()}})
    return rows


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--scenario", default="sc2")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--max-steps", type=int, default=600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--draw", type=Path, default=None, metavar="DIR", help="write DIR/segment_<k>.png (trajectories)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    rows = segment_success(args.checkpoint, args.scenario, args.episodes, args.max_steps, args.seed, args.draw)
    print(f"{args.checkpoint}: {args.scenario}, {args.episodes} training starts per subgoal, deterministic")
    print("| subgoal | WST task | reached | crash | other |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['subgoal']} | {r['task'] if r['task'] is not None else '-'} | {r['reached']:.0%} | {r['crash']:.0%} | {r['other']:.0%} |")
    return rows


if __name__ == "__main__":
    main()
