"""DLAFF shared controller (Sec. 4.5.2, Eq. 4.16) on hand-built obstacle layouts.

The range readings are built from geometry, not from the simulator: obstacles are line segments
in the chassis frame (origin at the drive-axle midpoint, x forward, y left); a sonar reads the
nearest hit of 61 rays over its 50-degree cone, a LiDAR beam its single ray (as in
``wcrl.sim.sensors``). Default chair: box x in [-0.30, 0.80], y in [-0.32, 0.32], reference point
r = (0.25, 0), inner ellipse semi-axes (0.778, 0.453), outer (1.278, 0.703) at rest.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from wcrl.baselines import DLAFF, DLAFFConfig, DLAFFModule, build_dlaff
from wcrl.sim.robot import RobotParams
from wcrl.sim.sensors import RangeSensorConfig, build_layout, default_sonar_layout

ROBOT = RobotParams()
FRONT_INNER = 0.25 + math.sqrt(2) * ROBOT.length / 2  # x where the inner ellipse crosses the axis, ~1.028
FRONT_OUTER = FRONT_INNER + 0.5  # ~1.528
# commands: forward, reverse, turn left, turn right
CMDS = torch.tensor([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


@pytest.fixture(scope="module")
def sonar() -> DLAFF:
    return DLAFF.from_sensor("sonar")


@pytest.fixture(scope="module")
def lidar() -> DLAFF:
    return DLAFF.from_sensor("lidar")


# ------------------------------------------------------------------ geometry helpers
def post(x: float, y: float, half: float = 0.02) -> list[tuple[float, float, float, float]]:
    """A small square obstacle (four segments) centred at (x, y)."""
    c = [(x - half, y - half), (x + half, y - half), (x + half, y + half), (x - half, y + half)]
    return [(*c[i], *c[(i + 1) % 4]) for i in range(4)]


def cast(origins: np.ndarray, angles: np.ndarray, segments, max_range: float) -> np.ndarray:
    """Distance along each ray (origin (R, 2), angle (R,)) to the nearest segment, capped at max_range."""
    d = np.stack([np.cos(angles), np.sin(angles)], -1)
    out = np.full(len(angles), max_range)
    for x1, y1, x2, y2 in segments:
        e = np.array([x2 - x1, y2 - y1])
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        ok = np.abs(den) > 1e-12
        w = np.array([x1, y1]) - origins
        t = (w[:, 0] * (-e[1]) - w[:, 1] * (-e[0])) / np.where(ok, den, 1.0)
        s = (d[:, 0] * w[:, 1] - d[:, 1] * w[:, 0]) / np.where(ok, den, 1.0)
        hit = ok & (t >= 0) & (s >= 0) & (s <= 1)
        out = np.where(hit & (t < out), t, out)
    return out


def readings(dl: DLAFF, segments) -> torch.Tensor:
    """The sensor group's readings of an obstacle layout (sonar: nearest echo in the cone)."""
    lay = dl.layout
    m = lay.mounts
    if lay.config.kind == "sonar":
        half = math.radians(lay.config.fov_deg) / 2
        fan = np.linspace(-half, half, 61)
        r = [cast(np.tile(mi[:2], (len(fan), 1)), mi[2] + fan, segments, lay.config.max_range).min() for mi in m]
        out = np.array(r)
    else:
        out = cast(m[:, :2], m[:, 2], segments, lay.config.max_range)
    return torch.tensor(out, dtype=torch.float32)


def damp(dl: DLAFF, segments, velocity=(0.0, 0.0), cmds=CMDS):
    """Damped commands for the four test commands; returns (out [4, 2], info)."""
    r = readings(dl, segments)
    return dl.damp(cmds, r.expand(len(cmds), -1), torch.tensor(velocity).expand(len(cmds), -1), info=True)


# ------------------------------------------------------------------ clear readings
@pytest.mark.parametrize("mode", ["sonar", "lidar"])
def test_clear_readings_pass_the_command_through_exactly(mode, sonar, lidar):
    dl = {"sonar": sonar, "lidar": lidar}[mode]
    g = torch.Generator().manual_seed(0)
    act = torch.rand(5, 3, 2, generator=g) * 2 - 1
    vel = (torch.rand(5, 3, 2, generator=g) * 2 - 1) * torch.tensor([0.67, 1.3])
    ranges = torch.full((5, 3, dl.n_readings), dl.max_range)
    out = dl.damp(act, ranges, vel)
    assert out.shape == act.shape and out.dtype == act.dtype
    assert torch.equal(out, act)
    res = dl({"action": act, mode: ranges, "velocity": vel})
    assert torch.equal(res["action"], act) and torch.equal(res["dlaff_force"], torch.zeros(5, 3, 4))
    # an obstacle beyond the outer ellipse changes nothing either
    out, info = damp(dl, post(FRONT_OUTER + 0.1, 0.0))
    assert torch.equal(out, CMDS) and float(info["force"].max()) == 0.0


# ------------------------------------------------------------------ in front
@pytest.mark.parametrize("mode", ["sonar", "lidar"])
def test_front_obstacle_at_inner_ellipse_stops_forward_motion(mode, sonar, lidar):
    dl = {"sonar": sonar, "lidar": lidar}[mode]
    for x in (FRONT_INNER - 0.01, FRONT_INNER - 0.1):
        out, info = damp(dl, post(x + 0.02, 0.0))  # front face at x
        assert out[0, 0].item() == 0.0  # forward: full stop
        assert torch.equal(out[1], CMDS[1])  # reverse: untouched
        assert torch.equal(out[2:], CMDS[2:])  # straight ahead: turning in place is free
        assert info["force"][0].max().item() == 1.0
    # at speed the inner ellipse grows in the direction of travel: the stop comes earlier
    x = FRONT_INNER + 0.25 * 0.5 - 0.01  # inner_gain_v 0.25 s at 0.5 m/s
    assert damp(dl, post(x + 0.02, 0.0), velocity=(0.5, 0.0))[0][0, 0].item() == 0.0
    assert damp(dl, post(x + 0.02, 0.0), velocity=(0.0, 0.0))[0][0, 0].item() > 0.0
    # ... and reversing at speed grows the rear, not the front
    assert damp(dl, post(x + 0.02, 0.0), velocity=(-0.5, 0.0))[0][0, 0].item() > 0.0


def test_partial_damping_is_monotone_in_distance_and_lidar_agrees(sonar, lidar):
    xs = np.linspace(FRONT_INNER + 0.01, FRONT_OUTER - 0.01, 12)
    v_sonar = np.array([damp(sonar, post(x + 0.02, 0.0))[0][0, 0].item() for x in xs])
    v_lidar = np.array([damp(lidar, post(x + 0.02, 0.0))[0][0, 0].item() for x in xs])
    for v in (v_sonar, v_lidar):
        assert np.all((v > 0) & (v < 1)), v  # partial damping between the ellipses
        assert np.all(np.diff(v) > 0), v  # farther -> less damping
    assert v_sonar == pytest.approx(v_lidar, abs=0.02)  # same obstacle, same field
    # the field follows Eq. 4.16 normalised to 1 on the inner ellipse, along the axis
    k, x = 0.2, xs[5]
    expected = 1 - (1 - math.exp(-(FRONT_OUTER - x) / k)) / (1 - math.exp(-0.5 / k))
    assert v_sonar[5] == pytest.approx(expected, abs=1e-4)
    # faster -> bigger ellipses -> more damping for the same obstacle
    slow = damp(sonar, post(xs[6] + 0.02, 0.0), velocity=(0.1, 0.0))[0][0, 0].item()
    fast = damp(sonar, post(xs[6] + 0.02, 0.0), velocity=(0.6, 0.0))[0][0, 0].item()
    assert fast < slow < 1


def test_unnormalised_eq_4_16_steps_to_full_stop_at_the_inner_ellipse():
    dl = DLAFF.from_sensor("sonar", {"normalize": False})
    inside = damp(dl, post(FRONT_INNER - 0.01 + 0.02, 0.0))[0][0, 0].item()
    just_out = damp(dl, post(FRONT_INNER + 0.01 + 0.02, 0.0))[1]["force"][0, 0].item()
    assert inside == 0.0
    assert just_out == pytest.approx(1 - math.exp(-(FRONT_OUTER - FRONT_INNER - 0.01) / 0.2), abs=1e-4)


# ------------------------------------------------------------------ direction of damping per quadrant
def test_front_left_obstacle_damps_left_turns_not_right_turns(sonar, lidar):
    wall = [(0.45, 0.44, 0.70, 0.44)]  # 12 cm beside the front-left of the chassis
    out, info = damp(sonar, wall)
    assert info["force"][0, 0].item() > 0.5 and info["force"][0, 1:].max().item() == 0.0  # front-left only
    assert out[2, 1].item() < 0.5  # turning left swings the front toward it: damped
    assert torch.equal(out[3], CMDS[3])  # turning right: untouched
    assert out[0, 0].item() < 1.0 and torch.equal(out[1], CMDS[1])  # forward damped, reverse not
    # mirrored: front-right obstacle damps right turns
    out_r, _ = damp(sonar, [(0.45, -0.44, 0.70, -0.44)])
    assert torch.equal(out_r[2], CMDS[2]) and out_r[3, 1].item() == pytest.approx(-out[2, 1].item(), abs=1e-6)
    # the front LiDAR cannot see beside the chassis (Sec. 4.5.2): no damping at all
    out_l, info_l = damp(lidar, wall)
    assert torch.equal(out_l, CMDS) and float(info_l["force"].max()) == 0.0


def test_front_left_diagonal_obstacle_seen_by_both_sensors(sonar, lidar):
    obst = post(1.05, 0.45)  # ahead-left of the front-left corner
    for dl in (sonar, lidar):
        out, info = damp(dl, obst)
        assert info["force"][0, 0].item() > 0 and info["force"][0, 1:].max().item() == 0.0
        assert 0 <= out[0, 0].item() < 1.0 and torch.equal(out[1], CMDS[1])
        # it lies outside the circle the chassis sweeps turning in place: neither turn damped,
        # in particular not a right turn (the natural way around it)
        assert out[2, 1].item() >= -out[3, 1].item() and torch.equal(out[3], CMDS[3])


def test_rear_obstacles_damp_reversing_only(sonar):
    # directly behind, seen by an extra rear-facing sonar (the default layout has no rear coverage)
    mounts = [list(m) for m in default_sonar_layout(ROBOT)]
    mounts.append([-ROBOT.rear_overhang, 0.0, 180.0])
    rear = DLAFF(build_layout("sonar", RangeSensorConfig(mounts=mounts), ROBOT), robot=ROBOT)
    out, info = damp(rear, post(-0.50, 0.0))
    assert info["force"][0, 2:].max().item() > 0.5 and info["force"][0, :2].max().item() == 0.0
    assert torch.equal(out[0], CMDS[0])  # forward untouched
    assert out[1, 0].item() > -0.5  # reverse damped
    assert torch.equal(out[2:], CMDS[2:])  # straight behind: turning in place untouched
    # beside the rear overhang (default rear side sonars): reversing damped, forward not; the turn
    # that swings the rear toward it (right turn for a rear-left obstacle) is damped, the other not
    out, info = damp(sonar, [(-0.30, 0.42, -0.05, 0.42)])
    assert info["force"][0, 2].item() > 0.5 and info["force"][0, [0, 1, 3]].max().item() == 0.0
    assert torch.equal(out[0], CMDS[0]) and out[1, 0].item() > -1.0
    assert torch.equal(out[2], CMDS[2]) and out[3, 1].item() > -1.0


def test_damping_never_reverses_the_command(sonar):
    g = torch.Generator().manual_seed(1)
    act = torch.rand(64, 2, generator=g) * 2 - 1
    ranges = torch.rand(64, 11, generator=g) * 1.2
    vel = (torch.rand(64, 2, generator=g) * 2 - 1) * torch.tensor([0.67, 1.3])
    out = sonar.damp(act, ranges, vel)
    assert torch.all(out * act >= 0) and torch.all(out.abs() <= act.abs())


# ------------------------------------------------------------------ interfaces
def test_tensordict_module_reads_user_action_and_writes_action(sonar):
    r = readings(sonar, post(FRONT_INNER - 0.05, 0.0))
    td = TensorDict({"user_action": torch.tensor([[1.0, 0.3], [-1.0, 0.3]]), "sonar": r.expand(2, -1).clone(),
                     "velocity": torch.zeros(2, 2)}, batch_size=[2])
    DLAFFModule(sonar, write_info=True)(td)
    assert td["action"][0, 0].item() == 0.0 and td["action"][1].tolist() == pytest.approx([-1.0, 0.3])
    assert td["dlaff_force"].shape == (2, 4) and td["dlaff_damping"].shape == (2, 2)
    td2 = TensorDict({"action": torch.tensor([1.0, 0.0]), "sonar": r, "velocity": torch.zeros(2)}, batch_size=[])
    assert DLAFFModule(sonar)(td2)["action"][0].item() == 0.0
    # numpy inputs, broadcast velocity
    out = sonar.damp(np.array([[1.0, 0.0]] * 3, np.float32), r.numpy(), np.zeros(2, np.float32))
    assert out.shape == (3, 2) and torch.all(out[:, 0] == 0.0)


@pytest.mark.parametrize("key", ["sonar", "velocity", "user_action"])
def test_nan_input_raises_naming_the_key(sonar, key):
    data = {"user_action": torch.zeros(2), "sonar": torch.full((11,), 3.0), "velocity": torch.zeros(2)}
    data[key] = data[key].clone()
    data[key][0] = float("nan")
    with pytest.raises(ValueError, match=key):
        sonar(data)


def test_nan_lidar_and_bad_shape_raise(lidar):
    r = torch.full((91,), 5.6)
    r[10] = float("nan")
    with pytest.raises(ValueError, match="lidar"):
        lidar({"action": torch.zeros(2), "lidar": r, "velocity": torch.zeros(2)})
    with pytest.raises(ValueError, match="lidar"):
        lidar.damp(torch.zeros(2), torch.full((11,), 5.6), torch.zeros(2))
    with pytest.raises(KeyError, match="lidar"):
        lidar({"action": torch.zeros(2), "sonar": torch.full((11,), 3.0), "velocity": torch.zeros(2)})


@pytest.mark.parametrize("bad, match", [
    ({"k": 0.0}, "k"), ({"k": float("nan")}, "k"), ({"outer_margin_x": 0.0}, "outer_margin_x"),
    ({"inner_margin": -0.1}, "inner_margin"), ({"inner_gain_v": 1.0, "outer_gain_v": 0.5}, "outer_gain"),
    ({"full_linear_angle_deg": 90.0}, "full_linear_angle_deg"), ({"normalize": "yes"}, "normalize"),
    ({"full_swing_lever": -1.0}, "full_swing_lever"), ({"bogus": 1}, "bogus"),
])
def test_config_validation(bad, match):
    with pytest.raises(ValueError, match=match):
        DLAFFConfig.from_mapping(bad)


def test_inner_ellipse_must_contain_the_chassis():
    with pytest.raises(ValueError, match="contain"):
        DLAFF.from_sensor("sonar", {"inner_a": 0.6, "inner_b": 0.40})
    DLAFF.from_sensor("sonar", {"inner_a": 0.80, "inner_b": 0.45})  # (0.55/0.8)^2 + (0.32/0.45)^2 < 1


@pytest.mark.slow
def test_hydra_configs_build_and_match_the_defaults():
    from dataclasses import asdict

    from wcrl.config import compose

    cfg = compose("config", ["+baseline=dlaff_sonar"])
    dl = build_dlaff(cfg.baseline, cfg.robot, cfg.sensors.range_sensors)
    assert dl.sensor_key == "sonar" and dl.n_readings == 11 and asdict(dl.config) == asdict(DLAFFConfig())
    cfg = compose("config", ["sensors=lidar", "+baseline=dlaff_lidar"])
    dl = build_dlaff(cfg.baseline, cfg.robot, cfg.sensors.range_sensors)
    assert dl.sensor_key == "lidar" and dl.n_readings == 91 and dl.max_range == 5.6
    assert asdict(dl.config) == asdict(DLAFFConfig())
    with pytest.raises(ValueError, match="sensors=lidar"):
        build_dlaff(cfg.baseline, cfg.robot, {"sonar": {}})
