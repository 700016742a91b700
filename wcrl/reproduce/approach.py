"""From where along the track does a policy do a segment? Rollouts from poses on the reference path.

    python -m wcrl.reproduce approach --checkpoint <ckpt> --scenario sc2 --subgoal 4 \\
        --arcs -0.6 -0.4 -0.2 0 0.3 0.6 [--episodes 6] [--lateral 0.05] [--yaw 10] [--max-steps 800] [--out DIR]

Sec. 3.5.1 trains segment ``k`` (1-based: the ``k``-th subgoal of ``--scenario``) from starts on the
reference path between subgoal ``k - 1`` and 1 m before subgoal ``k``
(:meth:`wcrl.tasks.navigation.NavigationTask.train_start`). Evaluation hands the segment over earlier: when
the chair enters subgoal ``k - 1``'s goal radius (0.5 m), still on the way to it. This puts the chair at
arc offsets ``--arcs`` (m along the path from subgoal ``k - 1``'s arc: negative before it, where the
hand-over happens; 0 where the training starts begin), moved sideways by up to ``--lateral`` m and turned
by up to ``--yaw`` deg off the path's tangent (seeded, uniform; a drawn pose that overlaps an obstacle is
drawn again, up to 20 times), with ``<scenario>_from<k>``'s subgoals ahead
(:meth:`~wcrl.tasks.navigation.NavigationTask.set_start`), and drives the checkpoint's policy with its mean action
(or, with ``--stochastic``, sampled actions: what training explores with) until it reaches subgoal ``k`` (reached), crashes (crash or overturn), is stopped by the stall rule (stuck)
or runs out of ``--max-steps`` (timeout). Writes ``<out>/approach.md`` (per offset: the pose, reached with
its 95 % Wilson interval, the other endings) and ``approach.json``.

Used for the lift (docs/decisions.md "Why the chair circles in front of the lift"): whether a policy that
enters from its training starts also enters from where the track hands it the lift's goal. ``--subgoal 1`` is the
scenario's first segment, from poses along the path after its start (Sc.2's door: docs/decisions.md "Where the
lift is handed over").
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from .common import RESULTS
from .stats import rate_ci
from .training_starts import OUTCOMES, outcome_of

__all__ = ["approach_poses", "measure_approach", "approach_table", "run_approach", "add_parser"]


def approach_poses(task, scenario: str, subgoal: int, arcs, episodes: int, lateral: float, yaw_deg: float,
                   rng: np.random.Generator) -> dict:
    """``{arc: {"path_pose": (x, y, heading_deg), "poses": [Pose2D | None, ...]}}``: per arc offset the
    point of ``scenario``'s reference path ``arc`` m after subgoal ``subgoal - 1`` (1-based ``subgoal``;
    the scenario's start for ``subgoal`` 1) and ``episodes`` free poses around it (None: no free draw)."""
    from wcrl.geometry import point_along, polyline_length
    from wcrl.sim.world import Pose2D

    sc = task.world.scenario(scenario)
    if not 1 <= int(subgoal) <= len(sc.subgoals):
        raise ValueError(f"--subgoal {subgoal}: {scenario!r} has subgoals 1..{len(sc.subgoals)}")
    path = list(sc.path)
    _, _, s_prev = task._start_range(sc, int(subgoal) - 1)
    length = float(polyline_length(path))
    out = {}
    for arc in arcs:
        s = s_prev + float(arc)
        if not 0.0 <= s <= length:
            raise ValueError(f"--arcs {arc:g}: arc length {s:.2f} m lies outside {scenario!r}'s path (0..{length:.2f} m)")
        x, y, tangent = point_along(path, s)
        poses = []
        for _ in range(int(episodes)):
            pose = None
            for _ in range(20):
                lat = float(rng.uniform(-1, 1)) * lateral
                yaw = tangent + math.radians(float(rng.uniform(-1, 1)) * yaw_deg)
                cand = Pose2D(x - math.sin(tangent) * lat, y + math.cos(tangent) * lat, yaw)
                if task.sim.pose_is_free(cand):
                    pose = cand
                    break
            poses.append(pose)
        out[float(arc)] = {"path_pose": (round(x, 3), round(y, 3), round(math.degrees(tangent), 1)), "poses": poses}
    return out


def measure_approach(checkpoint: str, scenario: str, subgoal: int, arcs, episodes: int = 6, lateral: float = 0.05,
                     yaw_deg: float = 10.0, max_steps: int = 800, seed: int = 0, world: str = "wst_train",
                     stochastic: bool = False) -> dict:
    """``{"rows": {arc: {path_pose, n, reached, crash, stuck, timeout, no_free_pose}}, "goal", "segment"}``:
    the policy of ``checkpoint`` (its mean action, or sampled with ``stochastic``: what training explores
    with) from :func:`approach_poses`."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

    from wcrl.config import compose
    from wcrl.eval import end_reason, load_parts

    # the first segment is the scenario itself (its start, then subgoal 1); later ones are its _from<k> segments
    segment = scenario if int(subgoal) == 1 else f"{scenario}_from{int(subgoal)}"
    env, parts, _ = load_parts(checkpoint, compose("config", [f"world={world}"]).world,
                                 {"reset_mode": "eval", "max_steps": int(max_steps)}, None, seed=int(seed))
    try:
        base = env.base_env
        base.set_scenario(segment)
        task = base.tasks[0]
        goal = tuple(float(v) for v in task.world.scenario(scenario).subgoals[int(subgoal) - 1])
        plan = approach_poses(task, scenario, subgoal, arcs, episodes, lateral, yaw_deg, np.random.default_rng(seed))
        overturn = float(task.cfg.overturn_deg)
        rows = {}
        for arc, p in plan.items():
            row = {"path_pose": p["path_pose"], "n": 0, **{k: 0 for k in OUTCOMES}, "no_free_pose": 0}
            for pose in p["poses"]:
                if pose is None:
                    row["no_free_pose"] += 1
                    continue
                base.set_start(pose)
                td = env.reset()
                outcome = "timeout"
                etype = ExplorationType.RANDOM if stochastic else ExplorationType.DETERMINISTIC
                with torch.no_grad(), set_exploration_type(etype):
                    for t in range(int(max_steps)):
                        td = env.step(parts.eval_policy(td))
                        nx = td["next"]
                        if bool(nx["goal_reached"].any()):
                            outcome = "reached"
                            break
                        if bool(nx["done"].any()):
                            tilt = math.degrees(float(nx["imu"].reshape(-1)[:2].abs().max()))
                            reason = end_reason(bool(nx["crash"].any()), bool(nx["terminated"].any()), 0, 1, t + 1,
                                                int(max_steps), tilt, overturn)
                            outcome = outcome_of(reason)
                            break
                        td = step_mdp(td)
                row["n"] += 1
                row[outcome] += 1
            rows[arc] = row
        base.set_start(None)
    finally:
        env.close()
    return {"rows": rows, "goal": goal, "segment": segment, "stochastic": bool(stochastic)}


def _command(args) -> str:
    arcs = " ".join(f"{a:g}" for a in args.arcs)
    return (f"python -m wcrl.reproduce approach --checkpoint {args.checkpoint} --world {args.world} --scenario "
            f"{args.scenario} --subgoal {args.subgoal} --arcs {arcs} --episodes {args.episodes} --lateral "
            f"{args.lateral:g} --yaw {args.yaw:g} --max-steps {args.max_steps} --seed {args.seed}"
            + (" --stochastic" if args.stochastic else ""))


def approach_table(m: dict, command: str) -> str:
    """The markdown table of :func:`measure_approach`'s result."""
    lines = [f"Segment `{m['segment']}` (goal ({m['goal'][0]:g}, {m['goal'][1]:g})) from poses on the reference path "
             f"(`{command}`): arc = m along the path from the previous subgoal (negative: before it, where evaluation "
             "hands the segment over on entering its goal radius; 0: where the segment's training starts begin), "
             f"{'stochastic' if m.get('stochastic') else 'deterministic'} actions; stuck = ended by the stall rule, timeout = still moving at the step limit.", "",
             "| arc (m) | path pose (x, y, heading) | episodes | reached [95 % CI] | crash | stuck | timeout |",
             "|---|---|---|---|---|---|---|"]
    for arc, r in m["rows"].items():
        x, y, h = r["path_pose"]
        n = r["n"]
        reached = f"{r['reached']}/{n} {rate_ci(r['reached'], n)}" if n else "-"
        extra = f" ({r['no_free_pose']} without a free pose)" if r["no_free_pose"] else ""
        lines.append(f"| {arc:+g} | ({x:g}, {y:g}, {h:g} deg) | {n}{extra} | {reached} | {r['crash']} | {r['stuck']} | "
                     f"{r['timeout']} |")
    return "\n".join(lines) + "\n"


def run_approach(args: argparse.Namespace) -> dict:
    m = measure_approach(args.checkpoint, args.scenario, args.subgoal, args.arcs, args.episodes, args.lateral, args.yaw,
                         args.max_steps, args.seed, args.world, args.stochastic)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = approach_table(m, _command(args))
    (out / "approach.md").write_text(text)
    (out / "approach.json").write_text(json.dumps(
        {"segment": m["segment"], "goal": m["goal"], "stochastic": m["stochastic"], "command": _command(args),
         "rows": [{"arc": a, **r} for a, r in m["rows"].items()]}, indent=1))
    print(text)
    return m


def add_parser(sub) -> None:
    p = sub.add_parser("approach", help="a segment from poses along the reference path (the hand-over against the "
                                        "training starts)")
    p.add_argument("--checkpoint", required=True, help="a checkpoint (policy.pt, or a training state)")
    p.add_argument("--scenario", default="sc2")
    p.add_argument("--subgoal", type=int, required=True, help="1-based: the segment toward this subgoal")
    p.add_argument("--arcs", type=float, nargs="+", required=True, help="m along the path from the previous subgoal")
    p.add_argument("--episodes", type=int, default=6, help="per arc offset")
    p.add_argument("--lateral", type=float, default=0.05, help="m, uniform sideways offset (each side)")
    p.add_argument("--yaw", type=float, default=10.0, help="deg, uniform heading offset (each side)")
    p.add_argument("--max-steps", type=int, default=800)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world", default="wst_train")
    p.add_argument("--stochastic", action="store_true", help="sampled actions (what training explores with)")
    p.add_argument("--out", default=str(RESULTS / "approach"))
    p.set_defaults(func=run_approach)
