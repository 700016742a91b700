"""Planar geometry: the Algorithm 3 heading difference (Sec. 3.4.1), wrap_angle, polylines."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wcrl.geometry import heading_difference, point_along, polyline_length, wrap_angle

PI = math.pi
EPS = 1e-6


# ---------------------------------------------------------------- Algorithm 3 boundary angles
@pytest.mark.parametrize(
    "bearing, yaw, expected",
    [
        (0.0, 0.0, 0.0),  # diff = 0
        (0.3, 0.3, 0.0),
        (PI / 2, 0.0, PI / 2),  # +pi/2: turn left
        (0.0, PI / 2, -PI / 2),  # -pi/2: turn right
        (-PI / 4, PI / 4, -PI / 2),
        (PI, 0.0, PI),  # diff = +pi -> +pi
        (0.0, PI, PI),  # diff = -pi -> +pi as well (Algorithm 3's tie-break)
        (PI / 2, -PI / 2, PI),
        (-PI / 2, PI / 2, PI),
        (PI, -PI, 0.0),  # diff = +2pi -> 0
        (-PI, PI, 0.0),  # diff = -2pi -> 0
    ],
)
def test_heading_difference_boundaries(bearing, yaw, expected):
    got = heading_difference(bearing, yaw)
    assert got == pytest.approx(expected, abs=1e-12)
    assert -PI <= got <= PI


def test_heading_difference_both_pi_boundaries_give_plus_pi():
    assert heading_difference(PI, 0.0) == PI
    assert heading_difference(0.0, PI) == PI
    assert heading_difference(-PI, 0.0) == PI


def test_heading_difference_just_beyond_pi_wraps():
    # diff just above +pi: the goal is slightly to the right behind -> small negative overshoot
    got = heading_difference(PI + EPS, 0.0)
    assert got == pytest.approx(-PI + EPS, abs=1e-12)
    assert got < 0
    # diff just below -pi wraps positive
    got = heading_difference(0.0, PI + EPS)
    assert got == pytest.approx(PI - EPS, abs=1e-12)
    assert got > 0
    # and just inside the boundary it does not wrap
    assert heading_difference(PI - EPS, 0.0) == pytest.approx(PI - EPS, abs=1e-12)
    assert heading_difference(0.0, PI - EPS) == pytest.approx(-PI + EPS, abs=1e-12)


def test_heading_difference_matches_atan2_on_random_pairs():
    rng = np.random.default_rng(1234)
    pairs = rng.uniform(-PI, PI, size=(5000, 2))
    for bearing, yaw in pairs:
        diff = bearing - yaw
        ref = math.atan2(math.sin(diff), math.cos(diff))
        got = heading_difference(float(bearing), float(yaw))
        if abs(abs(ref) - PI) < 1e-9:  # the +-pi boundary: Algorithm 3 gives +pi
            assert got == pytest.approx(PI, abs=1e-9)
        else:
            assert got == pytest.approx(ref, abs=1e-9)
        assert -PI <= got <= PI


def test_heading_difference_is_turn_towards_goal():
    # robot at the origin facing +y, goal on its right (+x): a clockwise (negative) turn
    bearing = math.atan2(0.0, 1.0)
    assert heading_difference(bearing, PI / 2) == pytest.approx(-PI / 2)
    # goal on its left (-x): counter-clockwise (positive)
    assert heading_difference(math.atan2(0.0, -1.0), PI / 2) == pytest.approx(PI / 2)


# ---------------------------------------------------------------- wrap_angle
@pytest.mark.parametrize(
    "a, expected",
    [(0.0, 0.0), (PI / 2, PI / 2), (-PI / 2, -PI / 2), (2 * PI, 0.0), (-2 * PI, 0.0), (3 * PI / 2, -PI / 2),
     (-3 * PI / 2, PI / 2), (5 * PI, PI), (7.0, 7.0 - 2 * PI), (-7.0, -7.0 + 2 * PI)],
)
def test_wrap_angle(a, expected):
    got = wrap_angle(a)
    assert got == pytest.approx(expected, abs=1e-9)
    assert -PI <= got <= PI


def test_wrap_angle_pi_boundary():
    assert wrap_angle(PI) == pytest.approx(PI)
    assert wrap_angle(PI + EPS) == pytest.approx(-PI + EPS)
    assert wrap_angle(-PI + EPS) == pytest.approx(-PI + EPS)


# ---------------------------------------------------------------- polylines
def test_polyline_length():
    assert polyline_length([(0, 0), (3, 4)]) == pytest.approx(5.0)
    assert polyline_length([(0, 0), (1, 0), (1, 2), (0, 2)]) == pytest.approx(4.0)
    assert polyline_length([(0, 0)]) == 0.0
    assert polyline_length([(1, 1), (1, 1), (2, 1)]) == pytest.approx(1.0)  # repeated point


def test_point_along_interior_and_tangent():
    path = [(0.0, 0.0), (2.0, 0.0), (2.0, 3.0)]
    x, y, t = point_along(path, 0.5)
    assert (x, y, t) == pytest.approx((0.5, 0.0, 0.0))
    x, y, t = point_along(path, 2.0)  # the corner belongs to the first segment
    assert (x, y, t) == pytest.approx((2.0, 0.0, 0.0))
    x, y, t = point_along(path, 3.5)
    assert (x, y, t) == pytest.approx((2.0, 1.5, PI / 2))


def test_point_along_clamps_to_the_ends():
    path = [(0.0, 0.0), (2.0, 0.0), (2.0, 3.0)]
    assert point_along(path, -1.0) == pytest.approx((0.0, 0.0, 0.0))
    assert point_along(path, 100.0) == pytest.approx((2.0, 3.0, PI / 2))
    assert point_along(path, polyline_length(path)) == pytest.approx((2.0, 3.0, PI / 2))


def test_point_along_skips_zero_length_segments():
    path = [(0.0, 0.0), (0.0, 0.0), (0.0, -2.0)]
    assert point_along(path, 1.0) == pytest.approx((0.0, -1.0, -PI / 2))


def test_point_along_diagonal():
    path = [(1.0, 1.0), (4.0, 5.0)]
    x, y, t = point_along(path, 2.5)
    assert (x, y) == pytest.approx((1.0 + 1.5, 1.0 + 2.0))
    assert t == pytest.approx(math.atan2(4.0, 3.0))
