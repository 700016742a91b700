"""Where the episode reward of Eq. 3.18 comes from, for the scripted driver on each scenario.

The thesis does not give l_d, l_s, l_g (THESIS_NOTES 3); this script shows what a choice of them
means. The privileged path follower (``wcrl.policies.PathFollower``, as ``python -m wcrl.drive``)
drives each scenario once; every step's reward inputs are recorded and the episode reward is split
into its terms (Eq. 3.19-3.21, ``wcrl.tasks.rewards``):

    progress  l_d * sum(-delta_d over the steps that got closer)
    stall     l_d * alpha * (steps whose goal-distance change over the window is below d_min)
    danger    l_s * (beta1 * steps below 1.5 s_min + beta2 * steps below 2.5 s_min)
    goals     l_g * goal_reward * subgoals reached
    time      t_p * steps
    crash     crash_reward replaces a crash step's reward

Then the same episodes' totals under other (l_d, l_s) pairs (``--grid``), next to the thesis's
Table 3.5 rewards of its RL agent (Sc.1 503.4 in 1070 steps, Sc.2 297.9 in 1588 steps): if a
scenario driven perfectly scores below a crash at its start (about crash_reward), the reward tells
the agent not to drive it.

    python scripts/reward_budget.py [--world wst_train] [--scenarios sc1 sc2] [--grid 5,1 1,0.25]
                                    [overrides ...]   # e.g. task.reward.l_d=1 task.reward.l_s=0.25
"""
from __future__ import annotations

import argparse
from unittest import mock

import torch

from wcrl.config import compose
from wcrl.drive import run_episode
from wcrl.envs import make_env
from wcrl.policies import PathFollower
from wcrl.tasks import navigation
from wcrl.tasks.rewards import RewardConfig, autonomous_reward, distance_reward, sensor_reward

THESIS = {"sc1": (503.4, 1070), "sc2": (297.9, 1588)}  # Table 3.5 baseline: reward, steps


def budget(steps: list[tuple], cfg: RewardConfig) -> dict[str, float]:
    """Split the reward of recorded steps (``autonomous_reward``'s arguments) into its terms."""
    out = dict.fromkeys(("progress", "stall", "danger", "goals", "time", "crash"), 0.0)
    for delta_d, window, clearance, goal, crashed in steps:
        if crashed:
            out["crash"] += cfg.crash_reward
            continue
        stalled = window is not None and abs(window) < cfg.d_min  # distance_reward's alpha branch
        out["stall" if stalled else "progress"] += cfg.l_d * distance_reward(delta_d, window, cfg)
        out["danger"] += cfg.l_s * sensor_reward(clearance, cfg)
        out["goals"] += cfg.l_g * (cfg.goal_reward if goal else 0.0)
        out["time"] += cfg.time_penalty
    out["total"] = sum(out.values())
    return out


def drive_and_record(env, scenario: str) -> tuple[dict, list[tuple]]:
    """One scripted episode of ``scenario``; its metrics row and every step's reward inputs."""
    sc = env.base_env.world.scenario(scenario)
    driver = PathFollower(list(sc.path) if len(sc.path) > 1 else [(sc.start.x, sc.start.y)])
    steps: list[tuple] = []

    def spy(delta_d, window, clearance, goal, crashed, rcfg):
        steps.append((delta_d, window, clearance, goal, crashed))
        return autonomous_reward(delta_d, window, clearance, goal, crashed, rcfg)

    with mock.patch.object(navigation, "autonomous_reward", spy), torch.no_grad():
        row, _ = run_episode(env, scenario, driver)
    return row, steps


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="wst_train")
    ap.add_argument("--scenarios", nargs="*", default=None, help="default: the world's training scenarios")
    ap.add_argument("--grid", nargs="*", default=["5,1", "2,0.5", "1,0.5", "1,0.25"],
                    help="l_d,l_s pairs whose totals to print for the same episodes")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the drive config (task.reward.*)")
    args = ap.parse_args(argv)
    cfg = compose("drive", [f"world={args.world}", *args.overrides])
    rcfg = RewardConfig.from_mapping(cfg.task.reward)
    if rcfg.mode != "autonomous":
        raise SystemExit(f"task.reward.mode={rcfg.mode!r}: this script splits the autonomous reward (Eq. 3.18)")
    grid = []
    for pair in args.grid:
        try:
            l_d, l_s = (float(v) for v in pair.split(","))
        except ValueError:
            raise SystemExit(f"--grid takes l_d,l_s pairs like 1,0.25; got {pair!r}") from None
        grid.append((l_d, l_s))
    env = make_env(cfg)
    names = args.scenarios or [s.name for s in env.base_env.world.scenarios if s.train]
    result = {}
    print(f"reward terms of the scripted driver (l_d {rcfg.l_d}, l_s {rcfg.l_s}, l_g {rcfg.l_g}, alpha {rcfg.alpha}, "
          f"s_min {rcfg.s_min}) on {args.world}")
    head = "| scenario | end | steps | goals | progress | stall | danger | goals r | time | crash | total | env total |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    try:
        recorded = {name: drive_and_record(env, name) for name in names}
    finally:
        env.close()
    for name, (row, steps) in recorded.items():
        b = budget(steps, rcfg)
        totals = {pair: budget(steps, RewardConfig(**{**vars(rcfg), "l_d": pair[0], "l_s": pair[1]}))["total"] for pair in grid}
        result[name] = {"row": row, "budget": b, "grid": totals}
        print(f"| {name} | {row['end']} | {row['steps']} | {row['goals_reached']}/{row['n_goals']} | {b['progress']:.1f} | "
              f"{b['stall']:.1f} | {b['danger']:.1f} | {b['goals']:.1f} | {b['time']:.1f} | {b['crash']:.1f} | "
              f"{b['total']:.1f} | {row['reward']:.1f} |")
    print()
    print("| scenario | " + " | ".join(f"l_d={a:g}, l_s={s:g}" for a, s in grid) + " | thesis RL agent (Table 3.5) |")
    print("|" + "---|" * (len(grid) + 2))
    for name, res in result.items():
        ref = THESIS.get(name) if args.world == "wst_train" else None
        print(f"| {name} | " + " | ".join(f"{res['grid'][p]:.1f}" for p in grid) + " | "
              + (f"{ref[0]} in {ref[1]} steps" if ref else "-") + " |")
    return result


if __name__ == "__main__":
    main()
