"""Planar geometry shared by the task, the renderers and the baselines."""
from __future__ import annotations

import math


def heading_difference(goal_bearing: float, yaw: float) -> float:
    """Heading difference between robot and goal, Algorithm 3 (Sec. 3.4.1), line by line.

    ``goal_bearing`` (h_t) is the angle of the vector robot -> goal, ``yaw`` (theta) the robot's
    heading, both in radians. Returns how far the robot must turn (positive = counter-clockwise)
    to face the goal, in [-pi, pi]; both boundary cases diff = +-pi give +pi. As in the thesis,
    the inputs are expected in [-pi, pi] (so diff lies in [-2 pi, 2 pi]); outside that the
    printed algorithm's sign rule does not hold.
    """
    diff = goal_bearing - yaw
    d = abs(diff) % (2 * math.pi)
    dd = 2 * math.pi - d if d > math.pi else d
    if (0 < diff <= math.pi) or (-2 * math.pi <= diff <= -math.pi):
        sign = 1.0
    else:
        sign = -1.0
    return dd * sign


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def polyline_length(points) -> float:
    return sum(math.dist(a, b) for a, b in zip(points[:-1], points[1:]))


def point_along(points, s: float) -> tuple[float, float, float]:
    """(x, y, tangent heading) at arc length ``s`` along a polyline (clamped to its ends)."""
    s = max(0.0, s)
    for a, b in zip(points[:-1], points[1:]):
        seg = math.dist(a, b)
        if seg < 1e-12:
            continue
        if s <= seg:
            t = s / seg
            return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), math.atan2(b[1] - a[1], b[0] - a[0]))
        s -= seg
    a, b = points[-2], points[-1]
    return (b[0], b[1], math.atan2(b[1] - a[1], b[0] - a[0]))
