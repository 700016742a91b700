"""Head-control interface (Sec. 5.3): smoothing, calibration, the discrete/continuous mappings."""
from __future__ import annotations

import json
import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from wcrl.interfaces import (
    HeadCalibration,
    HeadControlConfig,
    HeadController,
    MovingAverage,
    PitchRegion,
    PitchState,
    YawRegion,
    calibrate,
    calibrate_neutral_zone,
    calibrate_yaw_range,
    continuous_yaw_rate,
)

CONF = Path(__file__).resolve().parents[1] / "conf" / "interface"

# neutral zone x, y in [45, 55]; yaw extremes at x = 20 (image left) and 80 (image right)
CAL = HeadCalibration(pitch_centre=50.0, pitch_half_width=5.0, yaw_centre=50.0, yaw_half_width=5.0,
                      yaw_low=20.0, yaw_high=80.0)
NEUTRAL, UP, DOWN = (50.0, 50.0), (50.0, 40.0), (50.0, 60.0)
LEFT, RIGHT = (60.0, 50.0), (40.0, 50.0)  # the user's left/right in a raw (un-mirrored) frame
S = PitchState


class Clock:
    """Feeds frames at a fixed period (0.25 s: exact in binary, so dwell comparisons are exact)."""

    def __init__(self, ctrl: HeadController, dt: float = 0.25):
        self.ctrl, self.dt, self.t = ctrl, dt, 0.0

    def __call__(self, nose, n: int = 1):
        out = []
        for _ in range(n):
            out.append(self.ctrl.update(self.t, nose))
            self.t += self.dt
        return out[-1] if n == 1 else out


def ctrl(**kw) -> Clock:
    kw = {"window": 1, "dwell_time": 1.0, **kw}
    return Clock(HeadController(CAL, HeadControlConfig(**kw)))


# ---------------------------------------------------------------------------------------------
# discrete state machine
# ---------------------------------------------------------------------------------------------
def test_discrete_full_cycle():
    c = ctrl()
    cmd = c(NEUTRAL)
    assert (cmd.state, cmd.v, cmd.w, cmd.pitch_region) == (S.IDLE, 0.0, 0.0, PitchRegion.NEUTRAL)
    cmd = c(UP)
    assert (cmd.state, cmd.v, cmd.pitch_region) == (S.FORWARD, 0.5, PitchRegion.ABOVE)
    for cmd in c(NEUTRAL, 5):  # back to neutral from above: forward stays latched
        assert (cmd.state, cmd.v, cmd.pitch_region) == (S.FORWARD, 0.5, PitchRegion.NEUTRAL)
    below = c(DOWN, 4)  # t_below + 0, 0.25, 0.5, 0.75: stopped, dwell running
    assert [x.state for x in below] == [S.STOPPING] * 4 and all(x.v == 0.0 for x in below)
    assert [x.dwell_remaining for x in below] == [1.0, 0.75, 0.5, 0.25]
    cmd = c(DOWN)  # dwell_time reached
    assert (cmd.state, cmd.v, cmd.dwell_remaining) == (S.REVERSE, -0.3, None)
    assert c(DOWN, 3)[-1].state is S.REVERSE
    cmd = c(UP)  # above cancels reverse and drives forward
    assert (cmd.state, cmd.v) == (S.FORWARD, 0.5)


def test_return_to_neutral_from_below_stops():
    c = ctrl()
    c(DOWN, 3)
    cmd = c(NEUTRAL)  # pending reverse cancelled
    assert (cmd.state, cmd.v, cmd.dwell_remaining) == (S.IDLE, 0.0, None)
    assert [x.state for x in c(DOWN, 4)] == [S.STOPPING] * 4  # the dwell starts over
    assert c(DOWN).state is S.REVERSE
    cmd = c(NEUTRAL)  # active reverse cancelled too (default reverse_latched=False)
    assert (cmd.state, cmd.v) == (S.IDLE, 0.0)


def test_reverse_latched_option():
    c = ctrl(reverse_latched=True)
    c(DOWN, 5)
    for cmd in c(NEUTRAL, 3):
        assert (cmd.state, cmd.v) == (S.REVERSE, -0.3)
    assert c(UP).state is S.FORWARD


def test_above_cancels_pending_reverse():
    c = ctrl()
    c(DOWN, 3)
    assert c(UP).state is S.FORWARD
    assert [x.state for x in c(DOWN, 4)] == [S.STOPPING] * 4  # timer restarted, not resumed
    assert c(DOWN).state is S.REVERSE


def test_zero_dwell_reverses_at_once():
    c = ctrl(dwell_time=0.0)
    assert c(DOWN).state is S.REVERSE


def test_pitch_direction_option():
    c = ctrl(pitch_up_is_forward=False)
    assert c(DOWN).state is S.FORWARD
    assert c(UP).state is S.STOPPING


def test_yaw_only_while_held():
    c = ctrl()
    cmd = c(LEFT)  # idle: turn on the spot
    assert (cmd.state, cmd.v, cmd.w, cmd.yaw_region) == (S.IDLE, 0.0, 0.5, YawRegion.LEFT)
    assert c(NEUTRAL).w == 0.0
    cmd = c(RIGHT)
    assert (cmd.w, cmd.yaw_region) == (-0.5, YawRegion.RIGHT)
    cmd = c((60.0, 40.0))  # up and left
    assert (cmd.state, cmd.v, cmd.w) == (S.FORWARD, 0.5, 0.5)
    cmd = c(NEUTRAL)  # turning is not latched, forward is
    assert (cmd.state, cmd.v, cmd.w, cmd.yaw_region) == (S.FORWARD, 0.5, 0.0, YawRegion.NEUTRAL)
    cmd = c((40.0, 50.0))
    assert (cmd.v, cmd.w) == (0.5, -0.5)
    c(DOWN, 5)
    cmd = c((60.0, 60.0))  # reversing and turning
    assert (cmd.state, cmd.v, cmd.w) == (S.REVERSE, -0.3, 0.5)
    on_edge = c((55.0, 50.0))  # on the edge is still neutral
    assert on_edge.w == 0.0 and on_edge.yaw_region is YawRegion.NEUTRAL


def test_mirror_flips_yaw():
    c = ctrl(mirror=True)
    assert c(LEFT).w == -0.5 and c(RIGHT).w == 0.5


def test_face_lost_halts_and_clears_latch():
    c = ctrl()
    c(UP)
    cmd = c(None)
    assert (cmd.state, cmd.v, cmd.w, cmd.halted, cmd.smoothed) == (S.NO_FACE, 0.0, 0.0, True, None)
    cmd = c(NEUTRAL)  # forward latch gone
    assert (cmd.state, cmd.v) == (S.IDLE, 0.0)
    c(DOWN, 5)
    assert c((60.0, 60.0)).state is S.REVERSE
    assert c(None).v == 0.0
    assert c(NEUTRAL).state is S.IDLE
    c(DOWN, 3)  # dwell timer is cleared too
    c(None)
    assert [x.state for x in c(DOWN, 4)] == [S.STOPPING] * 4


@pytest.mark.parametrize("bad", [(math.nan, 50.0), (50.0, math.nan), (50.0, math.inf), (120.0, 50.0), (50.0, -1.0)])
def test_invalid_pose_halts(bad):
    c = ctrl()
    c(UP)
    cmd = c(bad)
    assert (cmd.state, cmd.v, cmd.w) == (S.NO_FACE, 0.0, 0.0)
    assert c(NEUTRAL).state is S.IDLE


def test_face_reacquired_waits_for_full_window():
    c = ctrl(window=4)
    states = [x.state for x in c(UP, 5)]
    assert states == [S.ACQUIRING] * 3 + [S.FORWARD] * 2
    c(None)
    cmds = c(NEUTRAL, 4)
    assert [x.state for x in cmds] == [S.ACQUIRING] * 3 + [S.IDLE]
    assert all(x.v == 0.0 and x.w == 0.0 for x in cmds)
    assert cmds[0].smoothed == NEUTRAL  # the window was emptied: old UP frames are gone


def test_smoothing_ignores_a_single_spike():
    c = ctrl(window=5)
    c(NEUTRAL, 5)
    assert c((50.0, 30.0)).state is S.IDLE  # mean y = 50 - 20/5 = 46: still neutral
    assert c((50.0, 30.0)).state is S.FORWARD  # held: (3 * 50 + 2 * 30) / 5 = 42 < 45


def test_bad_calls_raise():
    c = ctrl()
    c(NEUTRAL)
    with pytest.raises(ValueError, match="pair"):
        c.ctrl.update(10.0, (1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="pair"):
        c.ctrl.update(10.0, "ab")
    with pytest.raises(ValueError, match="backwards"):
        c.ctrl.update(0.0, NEUTRAL)
    with pytest.raises(ValueError, match="finite"):
        c.ctrl.update(math.nan, NEUTRAL)


def test_command_output():
    c = ctrl(forward_speed=1.0, turn_rate=1.0)
    cmd = c((60.0, 40.0))
    assert cmd.action.dtype == np.float32 and cmd.action.tolist() == [1.0, 1.0]
    assert cmd.label == "FORWARD LEFT" and cmd.mode == "discrete" and cmd.t == 0.0
    c(DOWN)
    assert c(DOWN).label == "STOPPING (reverse in 0.8 s)"
    assert c(None).label == "NO FACE"


# ---------------------------------------------------------------------------------------------
# continuous mode (Eq. 5.1)
# ---------------------------------------------------------------------------------------------
def eq51(y, nb, b, w_max=0.5, a=0.3):
    return 0.0 if y <= nb else w_max if y > b else a * w_max + (1 - a) * w_max * (y - nb) / (b - nb)


def test_continuous_yaw_rate_function():
    assert continuous_yaw_rate(5.0, 5.0, 30.0, 0.5, 0.3) == 0.0
    assert continuous_yaw_rate(5.0 + 1e-9, 5.0, 30.0, 0.5, 0.3) == pytest.approx(0.15)
    assert continuous_yaw_rate(30.0, 5.0, 30.0, 0.5, 0.3) == pytest.approx(0.5)
    assert continuous_yaw_rate(99.0, 5.0, 30.0, 0.5, 0.3) == 0.5
    assert continuous_yaw_rate(17.5, 5.0, 30.0, 0.5, 0.3) == pytest.approx(0.325)
    with pytest.raises(ValueError, match="outer boundary"):
        continuous_yaw_rate(10.0, 5.0, 5.0, 0.5, 0.3)


@pytest.mark.parametrize("mirror", [False, True])
def test_continuous_mapping(mirror):
    # asymmetric range: image-left extreme at 30 (20 from the centre), image-right at 90 (40)
    cal = replace(CAL, yaw_low=30.0, yaw_high=90.0)
    cfg = HeadControlConfig(mode="continuous", window=1, alpha=0.3, turn_rate=0.5, mirror=mirror)
    clock = Clock(HeadController(cal, cfg), dt=0.1)
    ctl = clock.ctrl

    def w(x):
        return clock((x, 50.0)).w

    for side, edge in ((+1, 90.0), (-1, 30.0)):  # side +1: image right, -1: image left
        s = side * (-1.0 if mirror else 1.0)  # sign of w: + for the user's left (raw frame: image right)
        # neutral edge -> 0 (Eq. 5.1: y <= nb); just beyond it -> a * w_max; calibrated edge -> w_max
        assert w(50.0 + side * 5.0) == 0.0
        assert w(50.0 + side * (5.0 + 1e-6)) == pytest.approx(s * 0.15, abs=1e-6)
        assert w(edge) == pytest.approx(s * 0.5)
        assert w(edge + side * 5.0) == pytest.approx(s * 0.5)  # beyond: clipped
        assert w(100.0 if side > 0 else 0.0) == pytest.approx(s * 0.5)
        b = abs(edge - 50.0)
        ds = np.linspace(5.01, b, 17)
        got = np.array([w(50.0 + side * d) for d in ds])
        np.testing.assert_allclose(got, [s * eq51(d, 5.0, b) for d in ds], atol=1e-12)
        assert np.allclose(np.diff(got, 2), 0.0, atol=1e-12)  # linear in between
    # the pitch logic is the discrete one
    assert clock(UP).state is S.FORWARD and clock(NEUTRAL).v == 0.5


def test_continuous_needs_yaw_range():
    with pytest.raises(ValueError, match="yaw range"):
        HeadController(replace(CAL, yaw_low=None, yaw_high=None), HeadControlConfig(mode="continuous"))
    HeadController(replace(CAL, yaw_low=None, yaw_high=None), HeadControlConfig(mode="discrete"))


# ---------------------------------------------------------------------------------------------
# moving average (Sec. 5.3.1)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [1, 3, 7])
def test_moving_average_matches_naive(k):
    rng = np.random.default_rng(k)
    xs = rng.uniform(0, 100, size=(300, 2))
    avg = MovingAverage(k)
    prev = None
    for i, x in enumerate(xs):
        m = avg.push(x)
        np.testing.assert_allclose(m, xs[max(0, i - k + 1):i + 1].mean(axis=0), rtol=0, atol=1e-9)
        if i >= k:  # incremental form: mean_{n+1} = mean_n + (p_{n+1} - p_{n-k+1}) / k
            np.testing.assert_allclose(m, prev + (x - xs[i - k]) / k, rtol=0, atol=1e-9)
        prev = m
        assert len(avg) == min(i + 1, k) and avg.full == (i + 1 >= k)
    avg.reset()
    assert len(avg) == 0 and avg.mean is None
    np.testing.assert_allclose(avg.push(xs[0]), xs[0])


def test_moving_average_is_incremental():
    """O(1) a sample: a push reads only the sample that drops out, never re-sums the window."""
    k = 5
    avg = MovingAverage(k)
    for x in range(12):
        prev = avg.push([x, -x])
    dropped = avg._buf[avg._next].copy()
    keep = [i for i in range(k) if i != avg._next]
    avg._buf[keep] = 1e9  # scribble over the samples that stay: a re-sum would see them
    m = avg.push([12.0, -12.0])
    np.testing.assert_allclose(m, prev + (np.array([12.0, -12.0]) - dropped) / k)
    np.testing.assert_allclose(m, [10.0, -10.0])


def test_moving_average_resync(monkeypatch):
    monkeypatch.setattr(MovingAverage, "RESYNC", 2)
    rng = np.random.default_rng(0)
    xs = rng.normal(size=(200, 1)) * 1e6
    avg = MovingAverage(4, dim=1)
    for i, x in enumerate(xs):
        m = avg.push(x)
    np.testing.assert_allclose(m, xs[-4:].mean(axis=0), rtol=1e-12)
    with pytest.raises(ValueError, match="finite"):
        avg.push([math.nan])
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="window"):
            MovingAverage(bad)


# ---------------------------------------------------------------------------------------------
# calibration
# ---------------------------------------------------------------------------------------------
def neutral_stream(rng, n=200):
    pts = np.column_stack([rng.normal(48.0, 0.5, n), rng.normal(52.0, 1.0, n)])
    stream = [tuple(p) for p in pts]
    stream[10], stream[50], stream[90] = None, (math.nan, 50.0), (150.0, 50.0)  # lost / invalid frames
    valid = np.delete(pts, [10, 50, 90], axis=0)
    return stream, valid


def test_calibrate_neutral_zone():
    stream, valid = neutral_stream(np.random.default_rng(1))
    cal = calibrate_neutral_zone(stream, k_std=3.0, min_half_width=2.0)
    assert cal.yaw_centre == pytest.approx(valid[:, 0].mean())
    assert cal.pitch_centre == pytest.approx(valid[:, 1].mean())
    assert cal.yaw_half_width == 2.0  # 3 * 0.5 < the 2 % floor
    assert cal.pitch_half_width == pytest.approx(3.0 * valid[:, 1].std())
    assert not cal.has_yaw_range
    x0, y0, x1, y1 = cal.neutral_box()
    assert x1 - x0 == pytest.approx(4.0) and y0 < 52.0 < y1
    with pytest.raises(ValueError, match="at least 10"):
        calibrate_neutral_zone([NEUTRAL] * 5 + [None] * 20)


def test_calibrate_yaw_range():
    base = HeadCalibration(50.0, 5.0, 50.0, 5.0)
    ramp = lambda a, b: [(x, 50.0) for x in np.linspace(a, b, 10)]  # noqa: E731
    stream = ramp(50, 85) + [(85.0, 50.0)] * 8 + [(99.0, 50.0)] + [(85.0, 50.0)] * 8 + ramp(85, 50) + [None] \
        + ramp(50, 15) + [(15.0, 50.0)] * 8 + ramp(15, 50)
    cal = calibrate_yaw_range(stream, base, window=5)
    assert cal.yaw_high == pytest.approx(85.0 + 14.0 / 5)  # the one-frame spike at 99 is smoothed
    assert cal.yaw_low == pytest.approx(15.0)
    raw = calibrate_yaw_range(stream, base, window=1)
    assert (raw.yaw_low, raw.yaw_high) == (15.0, 99.0)
    with pytest.raises(ValueError, match="yaw_low"):  # never left the neutral zone on the image-left side
        calibrate_yaw_range(ramp(50, 85), base, window=1)
    with pytest.raises(ValueError, match="consecutive"):
        calibrate_yaw_range([LEFT, None, LEFT, None], base, window=2)


def test_calibration_dict_round_trip(tmp_path):
    stream, _ = neutral_stream(np.random.default_rng(2))
    extremes = [(80.0, 50.0)] * 12 + [(20.0, 50.0)] * 12
    cal = calibrate(stream, extremes, HeadControlConfig(window=10))
    assert (cal.yaw_low, cal.yaw_high) == (20.0, 80.0)
    for c in (cal, replace(cal, yaw_low=None, yaw_high=None)):
        f = tmp_path / "cal.json"
        f.write_text(json.dumps(c.to_dict()))
        assert HeadCalibration.from_dict(json.loads(f.read_text())) == c
    with pytest.raises(ValueError, match="colour"):
        HeadCalibration.from_dict({**cal.to_dict(), "colour": 1})
    with pytest.raises(ValueError, match="pitch_half_width"):
        HeadCalibration.from_dict({k: v for k, v in cal.to_dict().items() if k != "pitch_half_width"})
    with pytest.raises(ValueError, match="pitch_half_width"):
        replace(cal, pitch_half_width=0.0)
    with pytest.raises(ValueError, match="both"):
        replace(cal, yaw_low=None)
    # drive with it: the user's left (image right in a raw frame) at the calibrated edge -> w_max
    ctl = HeadController(cal, HeadControlConfig(mode="continuous", window=1))
    assert ctl.update(0.0, (80.0, cal.pitch_centre)).w == pytest.approx(0.5)


# ---------------------------------------------------------------------------------------------
# config
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("field,value", [
    ("mode", "joystick"), ("forward_speed", 0.0), ("forward_speed", 1.5), ("forward_speed", "fast"),
    ("reverse_speed", -0.1), ("turn_rate", math.nan), ("turn_rate", True), ("dwell_time", -1.0),
    ("dwell_time", math.inf), ("window", 0), ("window", 2.5), ("window", True), ("alpha", 1.0),
    ("alpha", -0.1), ("mirror", "yes"), ("pitch_up_is_forward", 1), ("reverse_latched", None),
    ("wait_full_window", "false"),
])
def test_invalid_config_names_field(field, value):
    with pytest.raises(ValueError, match=field):
        HeadControlConfig(**{field: value})
    with pytest.raises(ValueError, match=field):
        HeadControlConfig.from_mapping({field: value})


def test_unknown_config_key():
    with pytest.raises(ValueError, match="dwel_time"):
        HeadControlConfig.from_mapping({"dwel_time": 1.0})


@pytest.mark.parametrize("name,mode", [("head_discrete", "discrete"), ("head_continuous", "continuous")])
def test_yaml_holds_the_defaults(name, mode):
    d = yaml.safe_load((CONF / f"{name}.yaml").read_text())
    assert set(d) == {f.name for f in fields(HeadControlConfig)}
    assert HeadControlConfig.from_mapping(d) == replace(HeadControlConfig(), mode=mode)
