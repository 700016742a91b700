"""Scenario segments: a scenario from one of its subgoals on, started where the chair is handed that goal.

``<scenario>_from<k>`` (e.g. ``sc2_from4``) names, in any world whose scenario has a reference path,
that scenario from its k-th subgoal (1-based, k >= 2) on: the start is the hand-over state of a chair
that drives the reference path, the last point of the path ``goal_radius`` from subgoal k-1 (where that
subgoal counts as reached, Sec. 3.5.1) facing along the path there; the subgoals are k ... n, the path
the rest of the reference path. ``python -m wcrl.evaluate eval.scenarios=[sc2_from4]`` or
``train.eval_scenarios=[sc1,sc2,sc2_from2]`` evaluate a segment like any scenario; it is never drawn by
training resets (``train: false``). A whole-scenario failure then says which segment fails: a policy
that cannot do Sc.2's first door scores 0 on Sc.2 whatever it does at the lift.
"""
from __future__ import annotations

import math
import re

from ..geometry import point_along, polyline_length

__all__ = ["SEGMENT_NAME", "segment_scenario", "subgoal_vertices"]

#: ``<base>_from<k>``
SEGMENT_NAME = re.compile(r"^(?P<base>.+)_from(?P<k>\d+)$")


def subgoal_vertices(path, subgoals) -> list[int]:
    """Index of each subgoal's vertex on ``path``, in order (the nearest vertex at or after the previous
    subgoal's: a path that comes back on itself, like Sc.1's ramp round trip, is matched in order)."""
    out, i = [], 0
    for g in subgoals:
        i = min(range(i, len(path)), key=lambda j: math.dist(path[j], g))
        out.append(i)
    return out


def segment_scenario(scenario, k: int, goal_radius: float):
    """``scenario`` from its subgoal ``k`` (1-based) on, started at the hand-over to subgoal k (module docstring)."""
    from .world import Pose2D, Scenario

    n = len(scenario.subgoals)
    if not 2 <= k <= n:
        raise KeyError(f"{scenario.name}_from{k}: {scenario.name!r} has subgoals 1-{n}; a segment starts at 2-{n}")
    path = [tuple(map(float, p)) for p in scenario.path]
    if len(path) < 2:
        raise KeyError(f"{scenario.name}_from{k}: {scenario.name!r} has no reference path to start the segment on")
    i = subgoal_vertices(path, scenario.subgoals)[k - 2]  # the vertex of subgoal k-1
    goal = tuple(map(float, scenario.subgoals[k - 2]))
    arc = polyline_length(path[:i + 1])
    # back along the path from the vertex until the subgoal is goal_radius away (chord <= arc); a subgoal
    # off its vertex (the lift's, past the turn spot) is reached before the vertex
    s = max(0.0, arc - max(0.0, goal_radius - math.dist(path[i], goal)))
    while s > 0.0 and math.dist(point_along(path, s)[:2], goal) < goal_radius:
        s = max(0.0, s - 0.005)
    x, y, yaw = point_along(path, s)
    return Scenario(
        name=f"{scenario.name}_from{k}", start=Pose2D(x, y, yaw), subgoals=tuple(scenario.subgoals[k - 1:]),
        path=((x, y),) + tuple(path[i:]), tasks=tuple(scenario.tasks[k - 1:]), train=False)
