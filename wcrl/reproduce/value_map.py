"""The critic's value over poses of a world: where does a SAC agent think its task is hopeless? (issue 16)

    python -m wcrl.reproduce value_map --checkpoint policies/baseline/policy.pt --scenario sc2_from4 \\
        --region 11.4 13.8 1.9 4.0 [--step 0.1] [--heading 0 | --heading goal] [--world wst_train] [--out DIR]

For each axle position of a grid over ``--region`` (x0 x1 y0 y1, m), the chair turned to ``--heading``
(degrees in the world frame, or ``goal``: facing the scenario's first subgoal), the chair is reset there
(``task.reset_mode=eval`` and :meth:`~wcrl.tasks.navigation.NavigationTask.set_start`: no jitter) with the
scenario's subgoals ahead of it, and the checkpoint's critic (Sec. 3.4.2, the SAC twin Q networks) reads that
first observation:

- **value** = min over the twin heads of Q(s, mu(s)), mu the deterministic policy (the soft value's entropy
  term is left out: with alpha ~0.04 it is small);
- **spread** = max - min, over a 5 x 9 grid of actions (v, w in [-1, 1]), of the twin minimum: near 0 where
  every command is worth the same, so the actor's gradient there is flat (a local optimum, such as circling
  in front of the lift: docs/decisions.md "Why the chair circles in front of the lift").

Poses where the chair overlaps an obstacle (:meth:`~wcrl.sim.simulator.WheelchairSim.pose_is_free`), or where its
first reading is already a crash (bumper, or a range below ``task.crash_range``), stay blank.
Writes ``<out>/value_map.png`` and ``value_map_spread.png`` (each map over the world), ``value_map.md`` (the command, the range of both,
the value along the grid row nearest the first subgoal's y) and ``value_map.json`` (the grids).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

__all__ = ["value_map", "value_map_table", "run_value_map", "add_parser", "ACTION_GRID"]

#: the actions the spread is taken over: v in 5 steps, w in 9, both in [-1, 1] (the normalised action)
ACTION_GRID = (5, 9)


def _twin_min_q(loss, obs, actions):
    """min over the loss's Q heads of Q(obs, a) for each row of ``actions`` ([N, 2]) at one ``obs``."""
    import torch
    from tensordict import TensorDict

    td = TensorDict({"observation": obs.reshape(1, -1).expand(len(actions), -1), "action": actions}, [len(actions)])
    qs = []
    for params in loss.qvalue_network_params.unbind(0):
        with params.to_module(loss.qvalue_network):
            qs.append(loss.qvalue_network(td.clone())["state_action_value"].reshape(-1))
    return torch.stack(qs).min(0).values


def value_map(checkpoint: str, scenario: str, region, step: float = 0.1, heading="goal", world: str = "wst_train",
              seed: int = 0) -> dict:
    """``{"xs", "ys", "value", "spread", "goal", "heading", "scenario", "world"}``: ``value`` and ``spread``
    ([len(ys), len(xs)], NaN where the pose is not free) as in the module docstring."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from wcrl.config import compose
    from wcrl.eval import load_parts
    from wcrl.sim.world import Pose2D

    x0, x1, y0, y1 = (float(v) for v in region)
    if not (x1 >= x0 and y1 >= y0 and step > 0):
        raise ValueError(f"--region needs x0 <= x1 and y0 <= y1 and --step > 0, got {list(region)} and {step}")
    xs = np.round(np.arange(x0, x1 + 1e-9, step), 6)
    ys = np.round(np.arange(y0, y1 + 1e-9, step), 6)
    if len(xs) * len(ys) > 20000:
        raise ValueError(f"{len(xs)} x {len(ys)} poses: use a coarser --step or a smaller --region (20000 at most)")
    env, parts, _ = load_parts(checkpoint, compose("config", [f"world={world}"]).world, {"reset_mode": "eval"},
                               None, seed=seed)
    try:
        loss = parts.loss
        if not hasattr(loss, "qvalue_network_params"):
            raise ValueError(f"{checkpoint}: value_map reads a SAC critic (Q(s, a) of a continuous action); this "
                             f"checkpoint's loss is {type(loss).__name__}")
        base = env.base_env
        base.set_scenario(scenario)
        task = base.tasks[0]
        goal = tuple(float(v) for v in task.world.scenario(scenario).subgoals[0])
        nv, nw = ACTION_GRID
        grid = torch.stack(torch.meshgrid(torch.linspace(-1, 1, nv), torch.linspace(-1, 1, nw), indexing="ij"), -1)
        grid = grid.reshape(-1, 2)
        value = np.full((len(ys), len(xs)), np.nan)
        spread = np.full((len(ys), len(xs)), np.nan)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                yaw = math.atan2(goal[1] - y, goal[0] - x) if heading == "goal" else math.radians(float(heading))
                pose = Pose2D(float(x), float(y), yaw)
                try:
                    base.set_start(pose)  # refuses a pose that overlaps an obstacle (pose_is_free)
                except ValueError:
                    continue
                td = env.reset()
                if bool(td["contact"].any()) or float(td["clearance"].min()) < task.cfg.crash_range:
                    continue  # free, but its first reading is already a crash (a range below crash_range)
                with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                    act = parts.eval_policy(td)["action"].reshape(1, 2)
                    obs = td["observation"]
                    q = _twin_min_q(loss, obs, torch.cat([act, grid]))
                value[i, j] = float(q[0])
                spread[i, j] = float(q[1:].max() - q[1:].min())
        base.set_start(None)
    finally:
        env.close()
    return {"xs": xs.tolist(), "ys": ys.tolist(), "value": value, "spread": spread, "goal": goal,
            "heading": heading, "scenario": scenario, "world": world}


def _command(args) -> str:
    r = " ".join(f"{v:g}" for v in args.region)
    return (f"python -m wcrl.reproduce value_map --checkpoint {args.checkpoint} --world {args.world} --scenario "
            f"{args.scenario} --region {r} --step {args.step:g} --heading {args.heading}")


def value_map_table(m: dict, command: str) -> str:
    """The markdown summary of :func:`value_map`'s result."""
    v, s = m["value"], m["spread"]
    ok = np.isfinite(v)
    head = "facing the first subgoal" if m["heading"] == "goal" else f"heading {float(m['heading']):g} deg"
    lines = [f"Critic value over poses (`{command}`): {int(ok.sum())} free poses of {v.size}, {head}, goal "
             f"({m['goal'][0]:g}, {m['goal'][1]:g}) of `{m['scenario']}` on `{m['world']}`. value = min over the twin "
             f"Q heads of Q(s, mu(s)); spread = max - min of that minimum over a {ACTION_GRID[0]} x {ACTION_GRID[1]} "
             "grid of actions (near 0: every command worth the same). Figures: value_map.png, value_map_spread.png.", ""]
    if ok.any():
        lines += [f"- value: {np.nanmin(v):.1f} to {np.nanmax(v):.1f} (median {np.nanmedian(v):.1f})",
                  f"- spread: {np.nanmin(s):.1f} to {np.nanmax(s):.1f}; below 2.0 at {np.mean(s[ok] < 2.0):.0%} of the poses", ""]
        i = int(np.argmin(np.abs(np.asarray(m["ys"]) - m["goal"][1])))
        row = [(x, v[i, j], s[i, j]) for j, x in enumerate(m["xs"]) if np.isfinite(v[i, j])]
        if row:
            lines += [f"Along y = {m['ys'][i]:g} (the row nearest the goal's y):", "",
                      "| x (m) | " + " | ".join(f"{x:g}" for x, _, _ in row) + " |",
                      "|---|" + "---|" * len(row),
                      "| value | " + " | ".join(f"{a:.1f}" for _, a, _ in row) + " |",
                      "| spread | " + " | ".join(f"{b:.1f}" for _, _, b in row) + " |", ""]
    return "\n".join(lines)


def save_value_map_png(m: dict, world, path: Path, title: str, key: str = "value") -> Path:
    """One map (``key``: value or spread) over the world drawn by :func:`wcrl.render.render_world`, cropped to the grid."""
    from wcrl.render import render_world

    xs, ys = np.asarray(m["xs"]), np.asarray(m["ys"])
    step = float(xs[1] - xs[0]) if len(xs) > 1 else 0.1
    extent = (xs[0] - step / 2, xs[-1] + step / 2, ys[0] - step / 2, ys[-1] + step / 2)
    label = "value: min Q(s, mu(s))" if key == "value" else "spread of min Q over the action grid"
    fig = render_world(world, show_paths=False, title=f"{title}\n{label}")
    ax = fig.axes[0]
    im = ax.imshow(m[key], origin="lower", extent=extent, cmap="viridis" if key == "value" else "magma",
                   zorder=1.5, interpolation="nearest", alpha=0.9)
    fig.colorbar(im, ax=ax, shrink=0.6)
    ax.plot(*m["goal"], marker="*", color="red", ms=14, zorder=6)
    lim = (extent[0] - 0.5, extent[1] + 0.5, extent[2] - 0.5, extent[3] + 0.5)
    ax.set_xlim(*lim[:2])
    ax.set_ylim(*lim[2:])
    for t in list(ax.texts):  # the world's labels outside the crop would stretch the saved figure
        x, y = t.get_position()
        if not (lim[0] <= x <= lim[1] and lim[2] <= y <= lim[3]):
            t.remove()
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    w, h = lim[1] - lim[0], lim[3] - lim[2]
    fig.set_size_inches(min(12.0, 1.6 * w + 3.0), min(10.0, 1.6 * h + 1.5))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    return path


def run_value_map(args: argparse.Namespace) -> dict:
    from wcrl.sim.world import load_world

    heading = args.heading if args.heading == "goal" else float(args.heading)
    m = value_map(args.checkpoint, args.scenario, args.region, args.step, heading, args.world, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = value_map_table(m, _command(args))
    (out / "value_map.md").write_text(text)
    (out / "value_map.json").write_text(json.dumps(
        {**{k: m[k] for k in ("xs", "ys", "goal", "heading", "scenario", "world")},
         "value": np.where(np.isfinite(m["value"]), np.round(m["value"], 3), None).tolist(),
         "spread": np.where(np.isfinite(m["spread"]), np.round(m["spread"], 3), None).tolist(),
         "command": _command(args)}, indent=1))
    world = load_world(args.world)
    for key, name in (("value", "value_map.png"), ("spread", "value_map_spread.png")):
        save_value_map_png(m, world, out / name, f"{args.checkpoint}: {args.scenario}", key)
    print(text)
    return m


def add_parser(sub) -> None:
    p = sub.add_parser("value_map", help="a SAC critic's value over poses of a world (where the agent gives up)")
    p.add_argument("--checkpoint", required=True, help="a SAC checkpoint (policy.pt, or a training state)")
    p.add_argument("--scenario", required=True, help="its subgoals are the goals, e.g. sc2_from4 (the lift's segment)")
    p.add_argument("--region", type=float, nargs=4, required=True, metavar=("X0", "X1", "Y0", "Y1"))
    p.add_argument("--step", type=float, default=0.1, help="grid step, m (default 0.1)")
    p.add_argument("--heading", default="goal", help="degrees in the world frame, or goal (facing the first subgoal)")
    p.add_argument("--world", default="wst_train")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="docs/results/value_map", help="where value_map.md/.json/.png go")
