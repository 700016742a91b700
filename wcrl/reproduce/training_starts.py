"""Can the training starts be recovered from? The scripted driver from the thesis protocol's starts (issue 16).

    python -m wcrl.reproduce training_starts [--world wst_train] [--starts 20] [--seed 0] [--out docs/results]

Sec. 3.5.1 trains from random starts along the track: a random scenario and subgoal, a point of the
reference path before that subgoal, moved sideways by up to ``task.start_lateral_jitter`` (0.15 m) and
turned by up to ``task.start_yaw_jitter_deg`` (30 deg)
(:meth:`wcrl.tasks.navigation.NavigationTask.train_start`). In a 0.9 m door the side clearance is
0.13 m, so a start can be one that no driver recovers from, and a policy would then learn only that
the spot crashes. For every training scenario and subgoal of ``--world``, this draws ``--starts``
starts with the task's own sampler (seeded) and drives the scripted
:class:`~wcrl.drivers.PathFollower` (the settings of ``python -m wcrl.drive``) from each, along the
reference path from the start's arc length on, until it reaches the subgoal (recovered), crashes
(bumper or a range below ``task.crash_range``: the training crash rule) or runs out of
``--max-steps``. Writes ``<out>/training_starts.md`` (recovered per subgoal with its 95 % Wilson
interval, the failed starts' poses) and ``training_starts.json``.

The follower is a privileged driver (ground-truth pose); a start it recovers from is feasible, one it
fails may still be feasible for a better driver, so the recovered share is a lower bound.

    python -m wcrl.reproduce training_starts --checkpoint <ckpt> [--episodes 220] [--stochastic]

With ``--checkpoint`` the policy drives instead, in its own training distribution: ``--episodes``
training resets of ``--world`` (``task.reset_mode=train``: a random scenario, subgoal and start, as
Sec. 3.5.1 draws them, with the checkpoint's stored config), deterministic actions unless
``--stochastic`` (what training explores with). Per scenario and start subgoal: the share of episodes
that reach that first subgoal, and how the others ended (crash, stuck, or still moving at
``--max-steps``: :func:`episode_outcome`).
Whether a policy has learnt a segment from the starts it trains on, before asking whether it
chains the segments: writes ``<out>/policy_starts.md`` / ``.json``.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from .common import RESULTS
from .stats import rate_ci

__all__ = ["drive_from", "measure", "training_starts_table", "measure_policy", "episode_outcome", "outcome_of", "policy_starts_table",
           "run_training_starts", "add_parser"]


def drive_from(sim, task, scenario, k: int, pose, s: float, max_steps: int) -> str:
    """``'recovered'``, ``'crash'`` or ``'timeout'``: the scripted follower from ``pose`` (at arc length
    ``s`` of ``scenario``'s reference path) toward subgoal ``k``."""
    from wcrl.drivers import PathFollower, front_slice

    follower = PathFollower(list(scenario.path))
    follower.start_at(s)
    key = task.range_keys[0]
    front = front_slice(key)
    goal = scenario.subgoals[k]
    reading = sim.reset(pose)
    for _ in range(max_steps):
        reading = sim.step(follower.act(reading["true_pose"], reading[key][front]))
        if bool(reading["contact"][0]) or float(reading["clearance"][0]) < task.cfg.crash_range:
            return "crash"
        if math.dist(goal, reading["true_pose"][:2]) < task.world.goal_radius:
            return "recovered"
    return "timeout"


def measure(world: str = "wst_train", starts: int = 20, seed: int = 0, max_steps: int = 1200) -> dict:
    """{scenario: [{subgoal, n, recovered, crash, timeout, failed: [[x, y, yaw_deg, outcome], ...]}, ...]}."""
    from wcrl.config import compose
    from wcrl.envs import make_env

    env = make_env(compose("train", [f"world={world}"]), seed=seed, num_envs=1)
    try:
        task, sim = env.base_env.task, env.base_env.sim
        out: dict = {}
        for scenario in task._train_scenarios:
            rows = []
            for k in range(len(scenario.subgoals)):
                counts = {"recovered": 0, "crash": 0, "timeout": 0}
                failed = []
                for _ in range(starts):
                    pose, s = task.train_start(scenario, k)
                    outcome = drive_from(sim, task, scenario, k, pose, s, max_steps)
                    counts[outcome] += 1
                    if outcome != "recovered":
                        failed.append([round(pose.x, 2), round(pose.y, 2), round(math.degrees(pose.yaw)), outcome])
                rows.append({"subgoal": k + 1, "n": starts, **counts, "failed": failed})
                print(f"{world} {scenario.name} subgoal {k + 1}: {counts['recovered']}/{starts} recovered", flush=True)
            out[scenario.name] = rows
        return out
    finally:
        env.close()


def measure_policy(checkpoint: str, world: str = "wst_train", episodes: int = 220, seed: int = 0,
                   max_steps: int = 1200, stochastic: bool = False, num_envs: int = 4) -> dict:
    """{scenario: {subgoal (1-based): {n, reached, crash, stuck, timeout, closest}}}: ``checkpoint``'s policy
    from ``episodes`` training resets of ``world``; ``reached`` = the episode reached its first subgoal;
    ``closest``: over the episodes that did not, the median of their closest approach to it (m), or None."""
    from torchrl.envs.utils import ExplorationType

    from wcrl.config import compose
    from wcrl.eval import load_policy, run_episodes

    wcfg = compose("config", [f"world={world}"]).world
    env, policy, _ = load_policy(checkpoint, wcfg, {"reset_mode": "train", "max_steps": int(max_steps)},
                                 num_envs=int(num_envs), seed=int(seed))
    try:
        env.set_seed(int(seed))
        etype = ExplorationType.RANDOM if stochastic else ExplorationType.DETERMINISTIC
        eps = run_episodes(env, policy, int(episodes), exploration=etype)
    finally:
        env.close()
    out: dict = {}
    for ep in eps:
        first = int(ep.next["subgoal_index"].reshape(-1)[0])  # after the first step: the start subgoal (1 m or more
        #   away, not reached in one step)
        row = out.setdefault(ep.scenario.name, {}).setdefault(first + 1, {"n": 0, **{k: 0 for k in OUTCOMES}, "missed": []})
        row["n"] += 1
        outcome = episode_outcome(ep, int(max_steps))
        row[outcome] += 1
        if outcome != "reached":
            gx, gy = ep.scenario.subgoals[first]
            row["missed"].append(float(np.hypot(ep.xy[:, 0] - gx, ep.xy[:, 1] - gy).min()))
    for rows in out.values():
        for row in rows.values():
            missed = row.pop("missed")
            row["closest"] = round(float(np.median(missed)), 2) if missed else None
    return {name: dict(sorted(rows.items())) for name, rows in sorted(out.items())}


OUTCOMES = ("reached", "crash", "stuck", "timeout")


def episode_outcome(ep, max_steps: int) -> str:
    """How a training-start episode ended, one of :data:`OUTCOMES`: ``reached`` its first subgoal, else
    :func:`wcrl.eval.end_reason`'s reason with crash and overturn as ``crash``, ``stuck`` (the stall rule
    ended it) and ``max_steps`` as ``timeout`` (still moving at the step limit)."""
    import math

    from wcrl.eval import end_reason

    idx = ep.next["subgoal_index"].reshape(-1)
    if int(idx[-1]) > int(idx[0]):
        return "reached"
    tilt = math.degrees(float(ep.next["imu"].reshape(ep.steps, -1)[-1, :2].abs().max()))
    reason = end_reason(bool(ep.next["crash"].any()), ep.terminated, 0, ep.n_goals, ep.steps, max_steps, tilt)
    return outcome_of(reason)


def outcome_of(reason: str) -> str:
    """:func:`wcrl.eval.end_reason`'s reason for an episode that did not reach its subgoal, as one of
    :data:`OUTCOMES`: crash and overturn are ``crash``, ``stuck`` stays, the rest is ``timeout``."""
    return {"crash": "crash", "overturn": "crash", "stuck": "stuck"}.get(reason, "timeout")


def policy_starts_table(results: dict, checkpoint: str, world: str, episodes: int, seed: int, max_steps: int,
                        stochastic: bool) -> str:
    flag = " --stochastic" if stochastic else ""
    lines = [f"`{checkpoint}` from its own training starts on `{world}` (`python -m wcrl.reproduce training_starts "
             f"--checkpoint {checkpoint} --world {world} --episodes {episodes} --seed {seed} --max-steps {max_steps}{flag}`): "
             f"training resets (Sec. 3.5.1), {'stochastic' if stochastic else 'deterministic'} actions; an episode counts "
             "as reached when it reaches its first subgoal; stuck = ended by the stall rule (no motion for "
             "`task.stuck_steps`), timeout = still moving at the step limit; closest = the median over the episodes "
             "that did not reach it of their closest approach to it (the world's goal radius counts as reached).", "",
             "| scenario | start subgoal | episodes | reached [95 % CI] | crash | stuck | timeout | closest m |",
             "|---|---|---|---|---|---|---|---|"]
    total = n = 0
    for name, rows in results.items():
        for k, r in rows.items():
            total += r["reached"]
            n += r["n"]
            lines.append(f"| {name} | {k} | {r['n']} | {r['reached']}/{r['n']} {rate_ci(r['reached'], r['n'])} | "
                         f"{r['crash']} | {r['stuck']} | {r['timeout']} | {'-' if r['closest'] is None else r['closest']} |")
    lines += ["", f"All: {total}/{n} reached, {rate_ci(total, n)}.", ""]
    return "\n".join(lines)


def training_starts_table(results: dict, world: str, starts: int, seed: int, max_steps: int) -> str:
    lines = [f"Training starts on `{world}` the scripted driver recovers from (`python -m wcrl.reproduce training_starts "
             f"--world {world} --starts {starts} --seed {seed} --max-steps {max_steps}`): {starts} starts per subgoal drawn "
             "by the task's sampler (Sec. 3.5.1: +-0.15 m lateral, +-30 deg), the path follower driving from each to "
             "its subgoal; crash is the training rule. A lower bound on the feasible share.", "",
             "| scenario | subgoal | recovered [95 % CI] | crash | timeout | failed starts (x, y, yaw deg) |",
             "|---|---|---|---|---|---|"]
    total = n = 0
    for name, rows in results.items():
        for r in rows:
            total += r["recovered"]
            n += r["n"]
            failed = "; ".join(f"({x}, {y}, {yaw}) {o}" for x, y, yaw, o in r["failed"]) or "-"
            lines.append(f"| {name} | {r['subgoal']} | {r['recovered']}/{r['n']} {rate_ci(r['recovered'], r['n'])} | "
                         f"{r['crash']} | {r['timeout']} | {failed} |")
    lines += ["", f"All subgoals: {total}/{n} recovered, {rate_ci(total, n)}.", ""]
    return "\n".join(lines)


def run_training_starts(args: argparse.Namespace) -> dict:
    if getattr(args, "checkpoint", None):
        if args.episodes < 1 or args.max_steps < 1:
            raise SystemExit("error: --episodes and --max-steps must be >= 1")
        results = measure_policy(args.checkpoint, args.world, args.episodes, args.seed, args.max_steps,
                                 args.stochastic, args.num_envs)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        text = policy_starts_table(results, args.checkpoint, args.world, args.episodes, args.seed, args.max_steps,
                                   args.stochastic)
        (out / "policy_starts.md").write_text(text)
        (out / "policy_starts.json").write_text(json.dumps({"checkpoint": args.checkpoint, "world": args.world,
                                                            "episodes": args.episodes, "seed": args.seed,
                                                            "max_steps": args.max_steps, "stochastic": args.stochastic,
                                                            "results": results}, indent=1))
        print(text)
        return results
    if args.starts < 1 or args.max_steps < 1:
        raise SystemExit("error: --starts and --max-steps must be >= 1")
    results = measure(args.world, args.starts, args.seed, args.max_steps)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = training_starts_table(results, args.world, args.starts, args.seed, args.max_steps)
    (out / "training_starts.md").write_text(text)
    (out / "training_starts.json").write_text(json.dumps({"world": args.world, "starts": args.starts, "seed": args.seed,
                                                          "max_steps": args.max_steps, "results": results}, indent=1))
    print(text)
    return results


def add_parser(sub) -> None:
    p = sub.add_parser("training_starts", help="the share of Sec. 3.5.1 training starts the scripted driver recovers from (issue 16)")
    p.add_argument("--world", default="wst_train", help="a world with reference paths (default wst_train)")
    p.add_argument("--starts", type=int, default=20, help="starts per subgoal (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=1200, help="steps per start before it counts as a timeout (default 1200 = 60 s)")
    p.add_argument("--checkpoint", default=None,
                   help="drive this policy from its own training resets instead of the scripted follower (policy_starts.md)")
    p.add_argument("--episodes", type=int, default=220, help="with --checkpoint: training-reset episodes (default 220)")
    p.add_argument("--stochastic", action="store_true", help="with --checkpoint: sampled actions (default deterministic)")
    p.add_argument("--num-envs", type=int, default=4, help="with --checkpoint: chairs stepped together (default 4)")
    p.add_argument("--out", default=str(RESULTS), help="where training_starts.md and .json go (default docs/results)")
