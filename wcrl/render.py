"""Top-down PNG rendering of worlds, reference paths and driven trajectories (matplotlib, Agg).

``render_world`` draws a :class:`~wcrl.sim.world.World` seen from above, in metres: walls with
their thickness, boxes by kind (box, door jamb, platform, desk; the desk is semi-transparent since
the chair drives under it), cylinders, ramps shaded by height with an arrow pointing uphill and
their grade, the world's labels, each scenario's reference path (dashed; sc1 green and sc2 red as
in Fig. 3.8a) with its numbered subgoals (the WST task number of Table 3.2 when the scenario has
``tasks``) and its start pose (an arrow and the chair's outline), optional driven trajectories
(solid, with crash points and end points, and with the start pose and numbered goals of an episode
that drew its own) and an optional procedural arena layout (Fig. 4.2).

:func:`save_trajectories_png` draws episodes over the worlds they ran in, one figure per world
(:func:`scene_groups`): ``wcrl.evaluate``, ``wcrl.evaluate_shared``, the showcase and ``wcrl.drive``
write their ``trajectories.png`` (and ``trajectories_2.png``, ... for further worlds) with it.

The figure is a bare :class:`matplotlib.figure.Figure` on an Agg canvas: no pyplot state, no
screen, safe in worker processes and tests. A scenario whose subgoals all repeat earlier
scenarios' subgoals (the ``combined`` evaluation scenario of wst_train) is drawn as a thin dotted
path only, so that its subgoals are not numbered twice.
"""
from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrow, Patch, Polygon

from .sim.robot import RobotParams
from .sim.world import Box, Ramp, Scenario, World

__all__ = ["render_world", "save_world_png", "scene_groups", "save_trajectories_png"]

#: colours of the static geometry, by element kind
KIND_COLORS = {
    "wall": "#3a3a3a",
    "box": "#c9823c",
    "jamb": "#5c3a1e",
    "desk": "#8e5a9e",
    "cylinder": "#7d6bb0",
    "procedural": "#4f7fb5",
}
#: scenario colours by name (Fig. 3.8a: sc1 green, sc2 red); other scenarios take PALETTE in order
SCENARIO_COLORS = {"sc1": "#1a9e3a", "sc2": "#d62728"}
PALETTE = ["#1f5fbf", "#ff8c00", "#9b30d9", "#00a3a3", "#b8860b", "#e377c2", "#17becf", "#8c564b"]
#: colour map of drivable heights (ramps and platforms), floor = lightest
HEIGHT_CMAP = "YlGn"

_Z = {"floor": 1, "ramp": 2, "platform": 2.5, "wall": 4, "box": 4, "desk": 5, "label": 6, "arena": 4,
      "path": 7, "traj": 8, "goal": 9, "start": 9.5, "text": 10}


def _rect(center, sx: float, sy: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2], [-sx / 2, sy / 2]])
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(center, float)


def _ramp_corners(r: Ramp, t0: float = 0.0, t1: float = 1.0) -> np.ndarray:
    a, b = np.asarray(r.start, float), np.asarray(r.end, float)
    u = (b - a) / r.length
    n = np.array([-u[1], u[0]]) * r.width / 2
    p0, p1 = a + (b - a) * t0, a + (b - a) * t1
    return np.array([p0 - n, p1 - n, p1 + n, p0 + n])


def _grade_text(incline: float) -> str:
    pct = abs(incline) * 100
    return f"{pct:.0f} %" if abs(pct - round(pct)) < 0.05 else f"{pct:.1f} %"


def _inside(poly: np.ndarray, p) -> bool:
    """Point in convex polygon (counter-clockwise or clockwise)."""
    x, y = p
    sign = 0
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
        cross = (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)
        if abs(cross) < 1e-12:
            continue
        s = 1 if cross > 0 else -1
        if sign and s != sign:
            return False
        sign = s
    return True


def _scenario_colors(scenarios: Sequence[Scenario]) -> dict[str, str]:
    out, k = {}, 0
    for sc in scenarios:
        if sc.name in SCENARIO_COLORS:
            out[sc.name] = SCENARIO_COLORS[sc.name]
        else:
            out[sc.name] = PALETTE[k % len(PALETTE)]
            k += 1
    return out


def _chair_outline(x: float, y: float, yaw: float, robot: RobotParams) -> np.ndarray:
    """The chassis footprint (axle-midpoint frame, Sec. 3.3.3) at a pose."""
    cx = robot.length / 2 - robot.rear_overhang
    return _rect((x + cx * math.cos(yaw), y + cx * math.sin(yaw)), robot.length, robot.width, yaw)


def _figsize(bounds) -> tuple[float, float]:
    w, h = bounds[2] - bounds[0], bounds[3] - bounds[1]
    scale = 9.0 / max(w, h)
    fw, fh = max(w * scale, 4.0), max(h * scale, 4.0)
    return fw + 3.2, fh + 0.9  # room for the legend on the right and the title


def _draw_box(ax, box: Box, color: str, *, alpha=1.0, hatch=None, lw=0.6, z=None, label=None, edge=None):
    poly = Polygon(_rect(box.center, box.size[0], box.size[1], box.yaw), closed=True, facecolor=color,
                   edgecolor=edge or "black", linewidth=lw, alpha=alpha, hatch=hatch,
                   zorder=z if z is not None else _Z["box"], label=label)
    ax.add_patch(poly)
    return poly


def render_world(
    world: World,
    path: str | Path | None = None,
    trajectories: Iterable[Mapping[str, Any]] = (),
    arena=None,
    show_paths: bool = True,
    title: str | None = None,
    dpi: int = 120,
) -> Figure:
    """Draw ``world`` from above and return the figure (also saved to ``path`` when given).

    ``trajectories``: dicts ``{"xy": (N, 2) or (N, 3) poses, "label": str, "color": optional,
    "crashes": optional (M, 2) crash points, "start": optional (x, y, yaw), "goals": optional
    [(x, y), ...]}``, drawn as solid lines with the crashes (red x) and the end point marked, and the
    start pose (an arrow and the chair's outline) and numbered goals in the trajectory's colour (an
    episode of a generated building or the arena, with ``show_paths=False``: its world's scenario is a
    placeholder). ``arena``: a :class:`wcrl.sim.procedural.ArenaLayout` drawn on top (its
    obstacles in blue). ``show_paths``: draw the scenarios' reference paths, subgoals and starts.
    """
    robot = RobotParams()
    fig = Figure(figsize=_figsize(world.bounds), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    handles: list = []

    def legend(handle):
        if handle.get_label() not in [h.get_label() for h in handles]:
            handles.append(handle)

    # -- drivable heights: ramps (strips shaded by height) and platforms
    heights = [max(r.z_from, r.z_to) for r in world.ramps] + [b.size[2] for b in world.boxes if b.kind == "platform"]
    norm = Normalize(0.0, max(heights) if heights else 1.0)
    cmap = colormaps[HEIGHT_CMAP]
    shade = lambda z: cmap(0.15 + 0.7 * norm(z))  # noqa: E731  (keep the floor end visible on white)
    ramp_texts = []
    for r in world.ramps:
        n_strips = max(2, int(math.ceil(r.length / 0.25)))
        for k in range(n_strips):
            t0, t1 = k / n_strips, (k + 1) / n_strips
            z = r.z_from + (r.z_to - r.z_from) * (t0 + t1) / 2
            ax.add_patch(Polygon(_ramp_corners(r, t0, t1), closed=True, facecolor=shade(z), edgecolor="none", zorder=_Z["ramp"]))
        outline = _ramp_corners(r)
        ax.add_patch(Polygon(outline, closed=True, fill=False, edgecolor="#2f5f2f", linewidth=0.8, zorder=_Z["ramp"]))
        a, b = np.asarray(r.start, float), np.asarray(r.end, float)
        if abs(r.z_to - r.z_from) > 1e-9:
            lo, hi = (a, b) if r.z_to > r.z_from else (b, a)
            u = (hi - lo) / r.length
            arrow_len = min(0.5 * r.length, 2.0)
            mid = (lo + hi) / 2
            tail = mid - u * arrow_len / 2
            ax.add_patch(FancyArrow(tail[0], tail[1], *(u * arrow_len), width=0.04 * r.width, head_width=0.3 * r.width,
                                    head_length=min(0.4, 0.3 * arrow_len), length_includes_head=True, color="#1d3d1d",
                                    zorder=_Z["ramp"] + 0.1))
            text = _grade_text(r.incline)
            off = mid - u * (arrow_len / 2 + 0.35)
            ax.text(off[0], off[1], text, ha="center", va="center", fontsize=8, fontweight="bold", color="#102010",
                    zorder=_Z["text"], bbox=dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.7, linewidth=0))
            ramp_texts.append((outline, text))
    if world.ramps:
        legend(Patch(facecolor=shade(norm.vmax * 0.6), edgecolor="#2f5f2f", label="ramp (arrow uphill)"))
    for b in world.boxes:
        if b.kind == "platform":
            _draw_box(ax, b, shade(b.size[2]), hatch="..", z=_Z["platform"], edge="#2f5f2f", lw=0.8)
            # the height, in the platform's lower right corner (its middle is where paths and subgoals go)
            c, s = math.cos(b.yaw), math.sin(b.yaw)
            ox, oy = 0.5 * b.size[0] - 0.05, -0.5 * b.size[1] + 0.05
            ax.text(b.center[0] + c * ox - s * oy, b.center[1] + s * ox + c * oy, f"{b.size[2]:.2f} m", ha="right", va="bottom",
                    fontsize=6, color="white", zorder=_Z["label"])
            legend(Patch(facecolor=shade(b.size[2]), edgecolor="#2f5f2f", hatch="..", label="platform (height)"))

    # -- walls (rotated rectangles of their thickness, overlapping at the corners like the builder)
    for w in world.walls:
        (x0, y0), (x1, y1) = w.start, w.end
        length = math.dist(w.start, w.end) + w.thickness
        ax.add_patch(Polygon(_rect(((x0 + x1) / 2, (y0 + y1) / 2), length, w.thickness, math.atan2(y1 - y0, x1 - x0)),
                             closed=True, facecolor=KIND_COLORS["wall"], edgecolor="none", zorder=_Z["wall"]))
    if world.walls:
        legend(Patch(facecolor=KIND_COLORS["wall"], label="wall"))

    # -- boxes by kind, cylinders
    for b in world.boxes:
        if b.kind == "platform":
            continue
        if b.kind == "desk":
            top = b.size[2] < 0.1 and b.z > 0.3  # the desk top; the legs are small posts
            _draw_box(ax, b, KIND_COLORS["desk"], alpha=0.3 if top else 0.9, hatch="//" if top else None,
                      z=_Z["desk"], edge=KIND_COLORS["desk"], lw=1.0)
            legend(Patch(facecolor=KIND_COLORS["desk"], alpha=0.3, hatch="//", edgecolor=KIND_COLORS["desk"], label="desk (drive under)"))
        elif b.kind == "jamb":
            _draw_box(ax, b, KIND_COLORS["jamb"], z=_Z["box"] + 0.1, lw=0.3)
            legend(Patch(facecolor=KIND_COLORS["jamb"], label="door jamb"))
        else:
            _draw_box(ax, b, KIND_COLORS.get(b.kind, KIND_COLORS["box"]))
            legend(Patch(facecolor=KIND_COLORS["box"], edgecolor="black", label="box"))
    for c in world.cylinders:
        ax.add_patch(Circle(c.center, c.radius, facecolor=KIND_COLORS["cylinder"], edgecolor="black", linewidth=0.6, zorder=_Z["box"]))
        legend(Patch(facecolor=KIND_COLORS["cylinder"], edgecolor="black", label="cylinder"))

    # -- procedural arena (Fig. 4.2): the sampling area and one sampled layout
    spec = world.procedural
    if spec is not None:
        x0, y0, x1, y1 = spec.area
        m = spec.boundary_margin
        ax.add_patch(Polygon([(x0 + m, y0 + m), (x1 - m, y0 + m), (x1 - m, y1 - m), (x0 + m, y1 - m)], closed=True, fill=False,
                             edgecolor="#4f7fb5", linestyle=(0, (4, 3)), linewidth=0.8, zorder=_Z["floor"]))
        legend(Line2D([], [], color="#4f7fb5", linestyle=(0, (4, 3)), linewidth=0.8, label="obstacle area (boundary margin)"))
    if arena is not None:
        for b in arena.boxes:
            _draw_box(ax, b, KIND_COLORS["procedural"], z=_Z["arena"])
        for c in arena.cylinders:
            ax.add_patch(Circle(c.center, c.radius, facecolor=KIND_COLORS["procedural"], edgecolor="black", linewidth=0.6, zorder=_Z["arena"]))
        if arena.boxes or arena.cylinders:
            legend(Patch(facecolor=KIND_COLORS["procedural"], edgecolor="black", label="sampled obstacle"))

    # -- labels (a ramp's own grade label is not repeated)
    for (x, y), text in world.labels:
        if any(_inside(poly, (x, y)) and text.replace(" ", "") == g.replace(" ", "") for poly, g in ramp_texts):
            continue
        ax.text(x, y, text, ha="center", va="center", fontsize=7.5, style="italic", color="#303030", zorder=_Z["label"],
                bbox=dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.6, linewidth=0))

    # -- scenarios: reference paths, numbered subgoals, start poses
    if show_paths:
        colors = _scenario_colors(world.scenarios)
        seen: list[tuple[float, float]] = []
        for sc in world.scenarios:
            col = colors[sc.name]
            pts = np.asarray(sc.path, float).reshape(-1, 2)
            repeat = bool(sc.subgoals) and all(any(math.dist(g, s) < 1e-6 for s in seen) for g in sc.subgoals)
            if repeat:
                line, = ax.plot(pts[:, 0], pts[:, 1], linestyle=":", linewidth=1.0, color=col, alpha=0.8, zorder=_Z["path"] - 0.5,
                                label=f"{sc.name} path (subgoals above)")
                legend(line)
                continue
            line, = ax.plot(pts[:, 0], pts[:, 1], linestyle=(0, (5, 3)), linewidth=1.8, color=col, zorder=_Z["path"],
                            label=f"{sc.name} path" + ("" if sc.train else " (eval)"))
            legend(line)
            numbers = sc.tasks if sc.tasks else tuple(range(1, len(sc.subgoals) + 1))
            for g, num in zip(sc.subgoals, numbers):
                ax.add_patch(Circle(g, 0.22, facecolor=col, edgecolor="white", linewidth=1.0, zorder=_Z["goal"]))
                ax.text(g[0], g[1], str(num), ha="center", va="center", fontsize=7, fontweight="bold", color="white", zorder=_Z["text"])
                seen.append(tuple(g))
            s = sc.start
            ax.add_patch(Polygon(_chair_outline(s.x, s.y, s.yaw, robot), closed=True, fill=False, edgecolor=col, linewidth=0.9,
                                 linestyle="-", zorder=_Z["start"]))
            ax.add_patch(FancyArrow(s.x, s.y, 0.6 * math.cos(s.yaw), 0.6 * math.sin(s.yaw), width=0.06, head_width=0.25, head_length=0.2,
                                    length_includes_head=True, color=col, zorder=_Z["start"]))
        if any(sc.subgoals for sc in world.scenarios):
            legend(Line2D([], [], marker="o", linestyle="none", markersize=8, markerfacecolor="#777777", markeredgecolor="white",
                          label="subgoal (WST task no.)" if any(sc.tasks for sc in world.scenarios) else "subgoal (order)"))
        legend(Line2D([], [], marker=r"$\rightarrow$", linestyle="none", markersize=10, color="#555555", label="start pose (chair outline)"))

    # -- driven trajectories
    for k, traj in enumerate(trajectories):
        xy = np.asarray(traj["xy"], float)
        xy = xy.reshape(-1, xy.shape[-1] if xy.ndim > 1 else 2)[:, :2]
        col = traj.get("color") or PALETTE[(k + 2) % len(PALETTE)]
        line, = ax.plot(xy[:, 0], xy[:, 1], "-", linewidth=1.4, color=col, zorder=_Z["traj"], label=str(traj.get("label", f"trajectory {k + 1}")))
        legend(line)
        if len(xy):
            ax.plot(xy[-1, 0], xy[-1, 1], marker="s", markersize=6, color=col, markeredgecolor="black", zorder=_Z["traj"] + 0.1)
        if traj.get("start") is not None:
            sx, sy, syaw = (float(v) for v in traj["start"])
            ax.add_patch(Polygon(_chair_outline(sx, sy, syaw, robot), closed=True, fill=False, edgecolor=col, linewidth=0.9,
                                 zorder=_Z["start"]))
            ax.add_patch(FancyArrow(sx, sy, 0.6 * math.cos(syaw), 0.6 * math.sin(syaw), width=0.06, head_width=0.25,
                                    head_length=0.2, length_includes_head=True, color=col, zorder=_Z["start"]))
            legend(Line2D([], [], marker=r"$\rightarrow$", linestyle="none", markersize=10, color="#555555",
                          label="start pose (chair outline)"))
        for num, g in enumerate(traj.get("goals") or (), 1):
            ax.add_patch(Circle(g, 0.22, facecolor=col, edgecolor="white", linewidth=1.0, zorder=_Z["goal"]))
            ax.text(g[0], g[1], str(num), ha="center", va="center", fontsize=7, fontweight="bold", color="white", zorder=_Z["text"])
            legend(Line2D([], [], marker="o", linestyle="none", markersize=8, markerfacecolor="#777777", markeredgecolor="white",
                          label="goal (order)"))
        crashes = traj.get("crashes")
        if crashes is not None and len(crashes):
            cr = np.asarray(crashes, float).reshape(-1, 2)
            ax.plot(cr[:, 0], cr[:, 1], "x", color="red", markersize=8, markeredgewidth=2, zorder=_Z["traj"] + 0.2)
            legend(Line2D([], [], marker="x", color="red", linestyle="none", markersize=8, markeredgewidth=2, label="crash"))

    # -- axes
    x0, y0, x1, y1 = world.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    step = 1.0 if max(x1 - x0, y1 - y0) <= 24 else 2.0
    ax.set_xticks(np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step))
    ax.set_yticks(np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step))
    ax.tick_params(labelsize=7)
    ax.grid(True, color="#cccccc", linewidth=0.5, alpha=0.6, zorder=0)
    ax.set_axisbelow(True)
    if title is None:
        title = world.name + (": " + world.description if world.description else "")
    ax.set_title("\n".join(textwrap.wrap(title, 70)), fontsize=9)
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, frameon=False, borderaxespad=0.0)
    fig.tight_layout()
    if path is not None:
        _save(fig, path, dpi)
    return fig


def _save(fig: Figure, path: str | Path, dpi: int) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.1)


def save_world_png(world: World, path: str | Path, **kwargs) -> Path:
    """Render ``world`` (keyword arguments as :func:`render_world`) to the PNG ``path``, creating
    its parent folders, and release the figure. Returns the path."""
    kwargs.pop("path", None)
    dpi = kwargs.get("dpi", 120)
    fig = render_world(world, **kwargs)
    try:
        _save(fig, path, dpi)
    finally:
        fig.clf()
    return Path(path)


def _same_scene(a, b) -> bool:
    """The same world (or arena layout) for a picture: the same object, or equal geometry (a world file
    that two envs loaded each, the layout two envs of one seed sampled: ``wcrl.evaluate_shared`` builds
    one env per user)."""
    from .sim.procedural import ArenaLayout

    if a is b:
        return True
    if isinstance(a, ArenaLayout) and isinstance(b, ArenaLayout):
        return a.boxes == b.boxes and a.cylinders == b.cylinders
    return isinstance(a, World) and a == b


def scene_groups(rows: Iterable[Mapping[str, Any]], world: World | None = None) -> list[tuple]:
    """``rows`` grouped by the world they ran in: ``(world, arena, rows)`` per distinct ``row["scene"]``
    (the :class:`~wcrl.sim.world.World` and arena layout of :class:`wcrl.eval.Episode`: the same objects
    for the episodes of one world, a generated building and an arena layout each its own; equal ones,
    such as one world file loaded by two envs, are one), in the order of first use. A row without a
    scene ran in ``world``."""
    groups: list[tuple] = []
    for r in rows:
        w, a = r.get("scene") or (world, None)
        for gw, ga, members in groups:
            if _same_scene(gw, w) and _same_scene(ga, a):
                members.append(r)
                break
        else:
            groups.append((w, a, [r]))
    return groups


def save_trajectories_png(rows: Sequence[Mapping[str, Any]], path: str | Path, label: Callable[[Mapping], str],
                          title: str | Callable[[World], str], world: World | None = None) -> list[Path]:
    """Draw each episode of ``rows`` over the world it ran in, one figure per world (:func:`scene_groups`):
    ``path`` (``trajectories.png``) for the first, ``<stem>_2.png``, ... for further ones. A world file is
    one world (one figure, as always); with ``world=procedural`` every chair has its own generated
    building, redrawn every ``regenerate_every`` episodes, and ``world=arena`` re-samples its obstacles
    every ``respawn_every`` episodes (drawn with them): drawing every episode over one of them would show
    trajectories through walls and crashes in open space. An episode that drew its own start and goals
    (``row["route"]``: :attr:`wcrl.eval.Episode.route`) is drawn with them, its world's placeholder
    scenario without.

    ``rows``: dicts with ``xy``, ``crash_xy``, optional ``scene`` (world, arena; none: ``world``) and
    ``route``; ``label(row)``: its legend entry; ``title``: a string or ``title(world)``, with several
    worlds followed by which world of how many it is. No rows: ``world`` alone (None: no figure). Returns
    the paths written."""
    path = Path(path)
    groups = scene_groups(rows, world) or ([(world, None, [])] if world is not None else [])
    paths = []
    for k, (w, arena, members) in enumerate(groups, 1):
        trajs = [{"xy": r["xy"], "label": label(r), "crashes": r["crash_xy"], **(r.get("route") or {})} for r in members]
        text = title(w) if callable(title) else title
        if len(groups) > 1:
            text += f" (world {k} of {len(groups)}: {w.description or w.name})"
        out = path if k == 1 else path.with_name(f"{path.stem}_{k}{path.suffix}")
        own = any(r.get("route") for r in members)  # then the world's scenarios are placeholders: not drawn
        paths.append(save_world_png(w, out, trajectories=trajs, arena=arena, title=text, show_paths=not own))
    return paths
