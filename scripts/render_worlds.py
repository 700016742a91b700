"""Render every shipped world to docs/worlds/<name>.png, and optionally check its reference paths.

    python scripts/render_worlds.py                   # all worlds -> docs/worlds/*.png
    python scripts/render_worlds.py --check-paths     # ... and report the free fraction of each path
    python scripts/render_worlds.py --worlds arena --out /tmp/w
    python scripts/render_worlds.py --procedural 4    # also 4 generated buildings -> docs/worlds/procedural_<seed>.png
    python scripts/render_worlds.py --procedural 2 --worlds --prefix corridors --generator room_p=0.0 ...  # other generator keys

The arena (Fig. 4.2) has no fixed layout: its figure shows one layout sampled by the simulator
(``WheelchairSim(world, seed=0).respawn_arena()``) with a start pose and goals drawn the way the
navigation task draws them (``sample_free_point`` with the task's ``arena_clearance``).

``--check-paths`` places the chair every ``--step`` metres along each scenario's reference path
(and at every path vertex, heading along the segment that arrives there), heading along the
path, and asks the simulator whether it touches anything (``WheelchairSim.pose_is_free``). The
check is run twice: against the simulator's own obstacle bodies and against a reference copy of
the geometry built one PyBullet body per element; a difference between the two means the
simulator's build lost geometry. Before each query the chair is parked far away, because
``WheelchairSim.ground_height`` casts its downward ray against every body, the chair included.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml
import pybullet as pb

from wcrl.geometry import point_along, polyline_length
from wcrl.render import render_world
from wcrl.sim.builder import add_box, add_cylinder, wall_box
from wcrl.sim.procedural import sample_free_point
from wcrl.sim.simulator import WheelchairSim
from wcrl.sim.world import Pose2D, World, available_worlds, load_world
from wcrl.tasks.navigation import TaskConfig

ROOT = Path(__file__).resolve().parents[1]


def path_samples(path, step: float = 0.1) -> list[tuple[float, float, float]]:
    """(x, y, heading) every ``step`` m along a polyline, plus every vertex with the heading of the
    segment arriving there (the pose in which the chair reaches a subgoal)."""
    length = polyline_length(path)
    n = int(math.floor(length / step + 1e-9))
    out = [point_along(path, k * step) for k in range(n + 1)]
    prev = path[0]
    for p in path[1:]:
        if math.dist(p, prev) > 1e-9:
            out.append((p[0], p[1], math.atan2(p[1] - prev[1], p[0] - prev[0])))
            prev = p
    return out


def _park(sim: WheelchairSim) -> None:
    x0, y0 = sim.world.bounds[:2]
    pb.resetBasePositionAndOrientation(sim.robot_id, [x0 - 100.0, y0 - 100.0, 1.0], [0, 0, 0, 1], physicsClientId=sim.client)


def reference_sim(world: World) -> WheelchairSim:
    """A simulator whose obstacles are rebuilt one body per wall, box and cylinder."""
    sim = WheelchairSim(world)
    c = sim.client
    for body in sim.built.obstacle_ids:
        pb.removeBody(body, physicsClientId=c)
    ids = [add_box(c, wall_box(w), False) for w in world.walls]
    ids += [add_box(c, b, False) for b in world.boxes if b.kind != "platform"]
    ids += [add_cylinder(c, cyl, False) for cyl in world.cylinders]
    sim.built.obstacle_ids = ids
    return sim


def blocked_samples(sim: WheelchairSim, path, step: float = 0.1):
    """(number of samples, the blocked ones as (x, y, heading_deg))."""
    samples = path_samples(path, step)
    bad = []
    for x, y, h in samples:
        _park(sim)
        if not sim.pose_is_free(Pose2D(x, y, h)):
            bad.append((round(x, 2), round(y, 2), round(math.degrees(h))))
    return len(samples), bad


def check_paths(world: World, step: float = 0.1, verbose: bool = True) -> dict[str, tuple[float, float]]:
    """Free fraction of every scenario's path: (with the simulator's bodies, with reference bodies)."""
    sims = {"sim": WheelchairSim(world), "ref": reference_sim(world)}
    out = {}
    try:
        for sc in world.scenarios:
            fr = {}
            for key, sim in sims.items():
                n, bad = blocked_samples(sim, sc.path, step)
                fr[key] = (n - len(bad)) / n
                if key == "ref" and verbose:
                    print(f"  {world.name}/{sc.name}: {n - len(bad)}/{n} samples free ({fr['ref']:.3f}); "
                          f"with the simulator's own bodies {fr['sim']:.3f}")
                    for b in bad:
                        print(f"      blocked at ({b[0]}, {b[1]}) heading {b[2]} deg")
            if verbose and abs(fr["sim"] - fr["ref"]) > 1e-9:
                print(f"  WARNING: {world.name}/{sc.name}: the simulator's obstacle bodies miss geometry "
                      f"({fr['sim']:.3f} free vs {fr['ref']:.3f} with one body per element)")
            out[sc.name] = (fr["sim"], fr["ref"])
    finally:
        for sim in sims.values():
            sim.close()
    return out


def render_arena(world: World, path: Path, n_goals: int | None = None, seed: int = 0, dpi: int = 120) -> None:
    """One sampled layout of the arena with a start pose and goals, as the task draws them."""
    sim = WheelchairSim(world, seed=seed)
    try:
        layout = sim.respawn_arena()
    finally:
        sim.close()
    spec = world.procedural
    rng = np.random.default_rng(seed)
    clearance = TaskConfig().arena_clearance
    start = sample_free_point(spec, layout, clearance, rng)
    goals: list[tuple[float, float]] = []
    for _ in range(n_goals or spec.n_goals):
        goals.append(sample_free_point(spec, layout, clearance, rng, avoid=[start] + goals, min_distance=spec.goal_min_distance))
    yaw = float(rng.uniform(-math.pi, math.pi))
    fig = render_world(world, arena=layout, show_paths=False, dpi=dpi,
                       title=f"{world.name}: {world.description} (one sampled layout, seed {seed})")
    ax = fig.axes[0]
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, FancyArrow

    ax.add_patch(FancyArrow(start[0], start[1], 0.6 * math.cos(yaw), 0.6 * math.sin(yaw), width=0.06, head_width=0.25,
                            head_length=0.2, length_includes_head=True, color="black", zorder=9.5))
    ax.add_patch(Circle(start, clearance, fill=False, linestyle=":", edgecolor="black", linewidth=0.8, zorder=9))
    for k, g in enumerate(goals, 1):
        ax.add_patch(Circle(g, world.goal_radius, facecolor="#ffd700", edgecolor="black", alpha=0.9, linewidth=0.8, zorder=9))
        ax.text(g[0], g[1], str(k), ha="center", va="center", fontsize=8, fontweight="bold", zorder=10)
    handles = list(ax.get_legend().legend_handles)
    handles += [
        Line2D([], [], marker="o", linestyle="none", markersize=10, markerfacecolor="#ffd700", markeredgecolor="black",
               label=f"sampled goal, in order (r {world.goal_radius} m)"),
        Line2D([], [], marker=r"$\rightarrow$", linestyle="none", markersize=10, color="black",
               label=f"sampled start ({clearance} m clearance)"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, frameon=False, borderaxespad=0.0)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.1)


def render_generated(seed: int, path: Path, dpi: int = 120, generator: dict | None = None) -> None:
    """One generated building (``world=procedural``'s generator, seed ``seed``; ``generator``: its keys
    changed, as ``world.generator.<key>=<value>`` would) with one episode's start pose and goals, drawn
    as a scenario."""
    from dataclasses import replace

    from wcrl.envs.factory import _generator_config
    from wcrl.sim.generator import GeneratorConfig, generate_world

    cfg = _generator_config({})
    if generator:
        cfg = GeneratorConfig.from_mapping({**cfg.to_dict(), **generator})
    gen = generate_world(cfg, np.random.default_rng(seed))
    sim = WheelchairSim(gen.world)
    try:
        scenario, _ = gen.episode(np.random.default_rng(seed), sim.pose_is_free)
    finally:
        sim.close()
    world = replace(gen.world, scenarios=(scenario,))
    render_world(world, path=path, dpi=dpi, title=f"procedural (seed {seed}): {gen.world.description}")
    print(f"procedural seed {seed}: wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "worlds", help="output folder (default docs/worlds)")
    ap.add_argument("--worlds", nargs="*", default=None, help="world names or .yaml paths (default: every shipped world)")
    ap.add_argument("--check-paths", action="store_true", help="report the free fraction of every reference path")
    ap.add_argument("--step", type=float, default=0.1, help="sample spacing along the paths, m")
    ap.add_argument("--seed", type=int, default=0, help="seed of the arena layout")
    ap.add_argument("--dpi", type=int, default=120)
    ap.add_argument("--procedural", type=int, default=0, metavar="N",
                    help="also draw N generated buildings (seeds 0..N-1, conf/world/procedural.yaml) with an episode each")
    ap.add_argument("--generator", nargs="*", default=[], metavar="KEY=VALUE",
                    help="with --procedural: generator keys changed (YAML values), e.g. room_p=0.0 corridor_width=[1.0,1.5]")
    ap.add_argument("--prefix", default="procedural", help="with --procedural: file names <prefix>_<seed>.png")
    args = ap.parse_args(argv)
    generator = {}
    for item in args.generator:
        key, sep, value = item.partition("=")
        if not sep or not key:
            ap.error(f"--generator: expected KEY=VALUE, got {item!r}")
        generator[key] = yaml.safe_load(value)
    for seed in range(args.procedural):
        render_generated(seed, args.out / f"{args.prefix}_{seed}.png", args.dpi, generator)
    names = available_worlds() if args.worlds is None else args.worlds  # --worlds with no names: none
    for name in names:
        world = load_world(name)
        png = args.out / f"{world.name}.png"
        if world.procedural is not None:
            render_arena(world, png, seed=args.seed, dpi=args.dpi)
        else:
            render_world(world, path=png, dpi=args.dpi)
        print(f"{world.name}: wrote {png}")
        if args.check_paths and world.procedural is None:
            check_paths(world, step=args.step)
    return 0


if __name__ == "__main__":
    sys.exit(main())
