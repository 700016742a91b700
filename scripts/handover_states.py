"""Where a policy hands over from one subgoal to the next in whole-scenario runs, and what it does from there.

In a whole-scenario episode (Sec. 3.5.1: a scenario's subgoals in order) subgoal k becomes current
where the chair enters subgoal k-1's 0.5 m circle: a *hand-over state*, which can lie off the
reference path, mid-turn, close to a wall. This script runs ``--episodes`` deterministic
whole-scenario episodes from the scenario start (the tables' 0.1 m / 5 deg start jitter) and prints,
per subgoal reached, the hand-over poses and their clearance (nearest range reading from the
chassis), and where and how the episodes ended. With ``--from-handover M`` it then starts M
deterministic episodes from those recorded poses (at rest; ``task.handover_start_p=1`` with the
poses as the pool) for each later subgoal and counts how often the chair reaches it ("reached"),
crashes ("crash") or neither within ``--max-steps`` ("other"): the skill that
``task.task.handover_start_p`` trains, measured where the policy itself arrives.

    python scripts/handover_states.py policies/sac_wst_rbudget_2m/policy.pt [--scenario sc2] [--episodes 10]
                                      [--from-handover 12] [--max-steps 600] [--seed 3]
    python scripts/handover_states.py <checkpoint> --from-pose 14.88,2.74,-10 --from-pose 14.88,2.78,90 --subgoal 4

With ``--from-pose`` (repeatable) it skips the whole runs and starts the episodes for ``--subgoal``
from the given poses instead (e.g. the lift's turn point at the start and in the middle of the turn).
``--scripted`` drives the episodes from poses with the privileged path follower (ground-truth pose,
``wcrl.policies.PathFollower``) along the reference path from subgoal k-1 on instead of the policy:
a spot the scripted driver cannot leave either is a hard spot, not an unlearnt skill.
"""
from __future__ import annotations

import argparse
import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from wcrl.evaluate import eval_task_overrides, load_checkpoint, load_policy, policy_config, run_episodes, run_segment
from wcrl.demos import FollowerPolicy
from wcrl.sim.world import load_world_config


def whole_runs(checkpoint: str, scenario: str, episodes: int, seed: int) -> tuple[list[dict], int]:
    """One dict per episode (``wcrl.evaluate.run_episodes``, deterministic): ``handovers``
    [(k, step, x, y, yaw, clearance)] (k = the subgoal that became current), ``end`` (x, y, yaw),
    ``outcome`` (success | crash | stopped: stuck or out of time), ``goals``; and the scenario's number of
    subgoals."""
    env, policy, _ = load_policy(checkpoint, task_overrides=eval_task_overrides())
    try:
        env.set_seed(seed)
        rows = run_episodes(env, policy, scenario, episodes, deterministic=True)
    finally:
        env.close()
    out = []
    for r in rows:
        tr, n_goals = r["trace"], r["n_goals"]
        idx = tr["subgoal_index"]
        steps = [int(s) for s in np.flatnonzero(np.diff(idx, prepend=0)) if idx[s] < n_goals]
        out.append({"handovers": [(int(idx[s]), s, *(float(v) for v in tr["pose"][s]), float(tr["clearance"][s]))
                                  for s in steps],
                    "end": tuple(float(v) for v in tr["pose"][-1]), "goals": r["goals_reached"],
                    "outcome": "success" if r["success"] else "crash" if r["collisions"] else "stopped"})
    return out, rows[0]["n_goals"]


def _start_then_path_from(scenario, k: int, start_xy) -> list[tuple]:
    """The scripted driver's path (``--scripted``): the start, then the reference path's vertices from
    subgoal k-1's (the nearest vertex) on."""
    path = [tuple(map(float, p)) for p in scenario.path]
    prev = scenario.subgoals[k - 1]
    i = min(range(len(path)), key=lambda j: (path[j][0] - prev[0]) ** 2 + (path[j][1] - prev[1]) ** 2)
    return [(float(start_xy[0]), float(start_xy[1]))] + path[i:]


def from_handover(checkpoint: str, scenario: str, n_goals: int, k: int, poses: list[tuple], episodes: int,
                  max_steps: int, seed: int, scripted: bool = False) -> dict:
    """Deterministic episodes for subgoal k of ``n_goals`` started (at rest) from the given hand-over poses in
    turn: rates of reached / crash / other. ``scripted``: driven by the privileged path follower instead of
    the checkpoint's policy (same env, same starts), which tells a hard spot from an unlearnt one."""
    weights = [0.0] * n_goals
    weights[k] = 1.0
    env, policy, _ = load_policy(checkpoint, task_overrides={
        "reset_mode": "train", "train_scenario_weights": {scenario: 1.0}, "train_subgoal_weights": {scenario: weights},
        "train_scenario_start_p": 0.0, "handover_start_p": 1.0, "max_steps": max_steps})
    try:
        env.set_seed(seed)
        task = env.base_env.tasks[0]
        counts = {"reached": 0, "crash": 0, "other": 0}
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for ep in range(episodes):
                pool = task.handover_pool(scenario, k)  # this episode's pose only
                pool.clear()
                pool.append(poses[ep % len(poses)])
                driver = FollowerPolicy(env, path_from=_start_then_path_from, use_ranges=False) if scripted else policy
                out, _ = run_segment(env, driver, k, max_steps)
                counts[out] += 1
        return {n_: c / episodes for n_, c in counts.items()} | {"episodes": episodes, "from_pool": task.handover_starts}
    finally:
        env.close()


def from_poses(ap: argparse.ArgumentParser, args) -> dict:
    """``--from-pose``: success for ``--subgoal`` from the given poses (no whole-scenario runs)."""
    try:
        poses = [tuple(float(v) for v in p.split(",")) for p in args.from_pose]
    except ValueError:
        ap.error(f"--from-pose takes X,Y,YAW_DEG, got {args.from_pose}")
    if any(len(p) != 3 for p in poses):
        ap.error(f"--from-pose takes X,Y,YAW_DEG, got {args.from_pose}")
    world = load_world_config(policy_config(load_checkpoint(args.checkpoint)).world)
    n_goals = len(world.scenario(args.scenario).subgoals)
    if args.subgoal is None or not 0 < args.subgoal < n_goals:
        ap.error(f"--from-pose needs --subgoal K with 0 < K < {n_goals} ({args.scenario}'s subgoals)")
    poses = [(x, y, float(np.radians(yaw))) for x, y, yaw in poses]
    m = args.from_handover or 6
    row = from_handover(args.checkpoint, args.scenario, n_goals, args.subgoal, poses, m, args.max_steps, args.seed,
                        args.scripted)
    who = "scripted path follower" if args.scripted else "policy"
    print(f"{args.checkpoint}: {args.scenario} subgoal {args.subgoal} from {len(poses)} pose(s), {who}, {m} deterministic "
          f"episodes: reached {row['reached']:.0%}, crash {row['crash']:.0%}, other {row['other']:.0%}")
    return {"from_pose": row}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--scenario", default="sc2")
    ap.add_argument("--episodes", type=int, default=10, help="whole-scenario episodes")
    ap.add_argument("--from-handover", type=int, default=0, metavar="M",
                    help="then M episodes from the recorded hand-over poses for each later subgoal")
    ap.add_argument("--max-steps", type=int, default=600)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--from-pose", action="append", default=[], metavar="X,Y,YAW_DEG",
                    help="(repeatable) skip the whole runs: --from-handover M (default 6) episodes for --subgoal "
                         "from these poses in turn, e.g. the lift's turn point 14.88,2.74,-10")
    ap.add_argument("--subgoal", type=int, default=None, metavar="K", help="with --from-pose: the subgoal to reach")
    ap.add_argument("--scripted", action="store_true",
                    help="episodes from poses driven by the privileged scripted path follower instead of the policy")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if args.from_pose:
        return from_poses(ap, args)
    runs, n_goals = whole_runs(args.checkpoint, args.scenario, args.episodes, args.seed)
    print(f"{args.checkpoint}: {args.scenario}, {args.episodes} whole-scenario episodes, deterministic")
    print("| subgoal k (current from) | hand-overs | mean pose (x, y, yaw deg) | clearance min / mean (m) |")
    print("|---|---|---|---|")
    by_k: dict[int, list[tuple]] = {}
    for r in runs:
        for h in r["handovers"]:
            by_k.setdefault(h[0], []).append(h)
    for k in sorted(by_k):
        hs = np.asarray([h[2:] for h in by_k[k]])
        print(f"| {k} | {len(hs)} | ({hs[:, 0].mean():.2f}, {hs[:, 1].mean():.2f}, {np.degrees(hs[:, 2]).mean():.0f}) "
              f"| {hs[:, 3].min():.3f} / {hs[:, 3].mean():.3f} |")
    print("\n| episode | goals | outcome | end pose (x, y, yaw deg) |")
    print("|---|---|---|---|")
    for i, r in enumerate(runs):
        x, y, yaw = r["end"]
        print(f"| {i} | {r['goals']}/{n_goals} | {r['outcome']} | ({x:.2f}, {y:.2f}, {np.degrees(yaw):.0f}) |")
    result = {"runs": runs, "from_handover": {}}
    if args.from_handover > 0:
        print(f"\nfrom the recorded hand-over poses (at rest), {args.from_handover} deterministic episodes per subgoal:")
        print("| subgoal k | reached | crash | other |")
        print("|---|---|---|---|")
        for k in sorted(by_k):
            if k == 0:
                continue
            poses = [tuple(h[2:5]) for h in by_k[k]]
            row = from_handover(args.checkpoint, args.scenario, n_goals, k, poses, args.from_handover, args.max_steps, args.seed,
                                args.scripted)
            result["from_handover"][k] = row
            print(f"| {k} | {row['reached']:.0%} | {row['crash']:.0%} | {row['other']:.0%} |")
    return result


if __name__ == "__main__":
    main()
