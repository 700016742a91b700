"""Pin the simulated physics and sensors (docs/thesis_notes.md §1): ranges, speeds, limits, odometry,
crash, ramps, the 90 cm door, seeding and domain randomisation.

Small hand-built worlds (``parse_world``); each test builds its own simulator (~50 ms), because a
simulator's state after one test must not leak into the next (see
``test_reset_does_not_depend_on_the_previous_episode``).
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
import torch

from wcrl.envs import WheelchairEnv, make_env
from wcrl.config import compose
from wcrl.sim.robot import RobotParams, cuboid_inertia
from wcrl.sim.sensors import default_sonar_layout
from wcrl.sim.simulator import RandomizationConfig, WheelchairSim
from wcrl.sim.world import Pose2D, parse_world

ROBOT = RobotParams()
FRONT = ROBOT.length - ROBOT.rear_overhang  # 0.80 m: front edge ahead of the axle
HALF_W = ROBOT.width / 2  # 0.32 m
DT = 0.05
FWD = np.array([1.0, 0.0])
TURN = np.array([0.0, 1.0])
# reset poses stay clear of the world origin, where the chair is loaded (see
# test_first_reset_at_world_origin_lands_on_the_floor)
SPOT = Pose2D(2.0, 2.0, 0.0)


def _world(name="t", bounds=(-6, -6, 12, 6), start=(0.0, 0.0, 0.0), subgoals=((10.0, 0.0),), **elements):
    data = {
        "name": name, "bounds": list(bounds),
        "scenarios": [{"name": "s", "start": {"x": start[0], "y": start[1], "yaw_deg": start[2]},
                       "subgoals": [list(g) for g in subgoals]}],
    }
    data.update(elements)
    return parse_world(data)


@pytest.fixture
def open_sim():
    sim = WheelchairSim(_world("open"))
    yield sim
    sim.close()


def _drive(sim, action, n):
    r = None
    for _ in range(n):
        r = sim.step(action)
    return r


# ---------------------------------------------------------------- sonars
# one wall along y at x = 5 (centre line), 0.1 m thick: its face is at x = 4.95
WALL_FACE = 4.95


@pytest.fixture(scope="module")
def wall_sim():
    sim = WheelchairSim(_world("wall", walls=[[[5.0, -4.0], [5.0, 4.0]]]))
    yield sim
    sim.close()


def test_sonar_layout_front_sonar_on_front_edge():
    x, y, yaw = default_sonar_layout(ROBOT)[0]
    assert (x, y, yaw) == pytest.approx((0.80, 0.0, 0.0))


@pytest.mark.parametrize("distance", [0.5, 1.2, 2.5])
def test_front_sonar_reads_wall_distance(wall_sim, distance):
    r = wall_sim.reset(Pose2D(WALL_FACE - FRONT - distance, 0.0, 0.0))
    assert r["sonar"].shape == (11,)
    assert r["sonar"][0] == pytest.approx(distance, abs=0.02)
    # the sonar's cone reads the nearest echo: +-30 deg sonars, 0.12 m off-centre, see the wall
    # along their cone edge (25 degrees from the wall normal at the closest)
    assert r["sonar"][1] == pytest.approx(distance / math.cos(math.radians(5.0)), abs=0.02)
    # the side sonars (yaw +-90 deg, cones 65-115 deg) see the wall ahead along their front cone
    # edge, 25 deg off their own axis: (distance to the wall along x) / cos(65 deg), capped at 3 m
    for i, (mx, _, myaw) in enumerate(default_sonar_layout(ROBOT)):
        if abs(myaw) == 90.0:
            along = distance + FRONT - mx
            assert r["sonar"][i] == pytest.approx(min(3.0, along / math.cos(math.radians(65.0))), abs=0.02)


def test_side_sonar_reads_wall_distance(wall_sim):
    # left side (+y) facing the wall: yaw -90 deg puts the chassis +y axis along world +x
    d = 1.0
    r = wall_sim.reset(Pose2D(WALL_FACE - HALF_W - d, 0.0, -math.pi / 2))
    left = [i for i, m in enumerate(default_sonar_layout(ROBOT)) if m[2] == 90.0]
    right = [i for i, m in enumerate(default_sonar_layout(ROBOT)) if m[2] == -90.0]
    assert len(left) == 3 and len(right) == 3
    for i in left:
        assert r["sonar"][i] == pytest.approx(d, abs=0.02)
    for i in right:
        assert r["sonar"][i] == 3.0


def test_sonar_out_of_range_reads_max_range(wall_sim):
    r = wall_sim.reset(Pose2D(WALL_FACE - FRONT - 3.5, 0.0, 0.0))
    assert np.all(r["sonar"] == 3.0)
    r = wall_sim.reset(Pose2D(-2.0, 0.0, math.pi))  # facing away from the only wall
    assert np.all(r["sonar"] == 3.0)


# ---------------------------------------------------------------- drive
def test_straight_drive_reaches_commanded_speed(open_sim):
    sim = open_sim
    r = sim.reset(Pose2D(-4.0, 0.0, 0.0))
    r = _drive(sim, FWD, 40)  # 2 s: accelerated (0.67 / 0.8 = 0.84 s)
    p0 = r["true_pose"].copy()
    odo = []
    for _ in range(20):  # measure over 1 s
        r = sim.step(FWD)
        odo.append(r["velocity"][0])
    v_true = math.hypot(*(r["true_pose"][:2] - p0[:2])) / (20 * DT)
    assert v_true == pytest.approx(0.67, rel=0.03)
    assert np.mean(odo) == pytest.approx(0.67, rel=0.03)
    assert abs(np.mean([r["velocity"][1]])) < 0.05  # no turning
    # straight: after ~1.7 m the lateral drift and the heading error are small
    assert abs(r["true_pose"][1]) < 0.03
    assert abs(r["true_pose"][2]) < math.radians(1.0)


def test_turn_in_place_rate(open_sim):
    sim = open_sim
    sim.reset(SPOT)
    r = _drive(sim, TURN, 40)  # 2 s: accelerated (1.3 / 2.0 = 0.65 s)
    yaw0, p0 = r["true_pose"][2], r["true_pose"][:2].copy()
    odo, turned = [], 0.0
    for _ in range(40):
        prev = r["true_pose"][2]
        r = sim.step(TURN)
        turned += math.remainder(r["true_pose"][2] - prev, 2 * math.pi)
        odo.append(r["velocity"][1])
    w_true = turned / (40 * DT)
    assert math.hypot(*(r["true_pose"][:2] - p0)) < 0.05  # axle midpoint nearly still
    assert math.hypot(r["true_pose"][0] - SPOT.x, r["true_pose"][1] - SPOT.y) < 0.05
    assert np.mean(odo) == pytest.approx(1.3, rel=0.05)
    assert w_true == pytest.approx(1.3, rel=0.05)


def test_turn_in_place_rough_rate_and_axle_still(open_sim):
    """The part of the turn test that holds today: odometry 1.3 rad/s within 5%, the true rate
    within 10%, the axle midpoint within 5 cm of where it started."""
    sim = open_sim
    sim.reset(SPOT)
    r = _drive(sim, TURN, 40)
    odo, turned = [], 0.0
    for _ in range(40):
        prev = r["true_pose"][2]
        r = sim.step(TURN)
        turned += math.remainder(r["true_pose"][2] - prev, 2 * math.pi)
        odo.append(r["velocity"][1])
    assert np.mean(odo) == pytest.approx(1.3, rel=0.05)
    assert turned / (40 * DT) == pytest.approx(1.3, rel=0.10)
    assert math.hypot(r["true_pose"][0] - SPOT.x, r["true_pose"][1] - SPOT.y) < 0.05
    assert abs(np.mean([r["velocity"][0]])) < 0.05


def test_acceleration_limit_first_step(open_sim):
    sim = open_sim
    r0 = sim.reset(SPOT)
    r1 = sim.step(FWD)
    a = ROBOT.max_linear_accel
    # the wheel command ramps at max_linear_accel: a * 0.05 = 0.04 m/s at the end of the step
    # (measured: the velocity motors lag it slightly, 0.029-0.032 m/s rim speed)
    wheels = pb.getJointStates(sim.robot_id, sim.wheel_joints, physicsClientId=sim.client)
    rim_speed = np.array([s[1] for s in wheels]) * ROBOT.wheel_radius
    assert np.all((0.6 * a * DT < rim_speed) & (rim_speed < 1.1 * a * DT))
    # the chassis moved like a linear ramp: s = a t^2 / 2 = 1 mm, mean speed a t / 2 = 0.02 m/s
    moved = r1["true_pose"][0] - r0["true_pose"][0]
    assert moved == pytest.approx(0.5 * a * DT**2, rel=0.25)
    assert 0.0 < r1["velocity"][0] < a * DT * 1.25  # far below the 0.67 m/s target
    # second step: the mean speed over it is 1.5 a dt = 0.06 m/s
    p1 = r1["true_pose"][0]
    r2 = sim.step(FWD)
    assert (r2["true_pose"][0] - p1) / DT == pytest.approx(1.5 * a * DT, rel=0.25)


def test_angular_acceleration_limit_first_step(open_sim):
    sim = open_sim
    r0 = sim.reset(SPOT)
    r1 = sim.step(TURN)
    turned = r1["true_pose"][2] - r0["true_pose"][2]
    # the command ramps at 2 rad/s^2: 0.0025 rad over the first step, never near 1.3 * 0.05
    assert 0.0 < turned < 1.5 * 0.5 * ROBOT.max_angular_accel * DT**2
    assert r1["velocity"][1] < 0.2


def test_odometry_tracks_true_pose_over_3m(open_sim):
    sim = open_sim
    r = sim.reset(Pose2D(-4.0, 1.0, 0.0))
    assert r["odom_pose"] == pytest.approx(r["true_pose"], abs=1e-9)
    for _ in range(200):
        r = sim.step(FWD)
        if r["true_pose"][0] >= -1.0:
            break
    assert r["true_pose"][0] >= -1.0  # 3 m driven
    err = math.hypot(*(r["odom_pose"][:2] - r["true_pose"][:2]))
    assert err < 0.04
    assert abs(math.remainder(r["odom_pose"][2] - r["true_pose"][2], 2 * math.pi)) < math.radians(1.0)


def test_reset_does_not_depend_on_the_previous_episode(open_sim):
    sim = open_sim
    fresh = sim.reset(Pose2D(-4.0, 0.0, 0.0))
    _drive(sim, TURN, 40)
    again = sim.reset(Pose2D(-4.0, 0.0, 0.0))
    wheels = pb.getJointStates(sim.robot_id, sim.wheel_joints, physicsClientId=sim.client)
    assert max(abs(s[1]) for s in wheels) < 0.1  # wheels at rest after a reset
    assert again["true_pose"] == pytest.approx(fresh["true_pose"], abs=1e-4)


def test_first_reset_at_world_origin_lands_on_the_floor():
    sim = WheelchairSim(_world("open"))
    try:
        r = sim.reset(Pose2D(0.0, 0.0, 0.0))
        assert abs(r["z"][0]) < 0.01
        assert sim.ground_height(0.2, 0.0) == pytest.approx(0.0, abs=1e-6)
    finally:
        sim.close()


def test_reset_away_from_origin_lands_on_the_floor(open_sim):
    for pose in (SPOT, Pose2D(-3.0, 1.0, 2.0), SPOT):
        r = open_sim.reset(pose)
        assert abs(r["z"][0]) < 0.01
        assert abs(r["imu"][0]) < 0.01 and abs(r["imu"][1]) < 0.01
        assert r["true_pose"] == pytest.approx([pose.x, pose.y, pose.yaw], abs=2e-3)
        assert not r["contact"][0]


# ---------------------------------------------------------------- crash through the env
def test_driving_into_wall_is_a_crash():
    # chair at x = -2 facing a wall whose face is 1 m ahead of its front edge; goal behind it
    wall_x = -2.0 + FRONT + 1.0 + 0.05
    world = _world("crash", start=(-2.0, 0.0, 0.0), subgoals=((4.0, 0.0),), walls=[[[wall_x, -3.0], [wall_x, 3.0]]])
    env = WheelchairEnv(world=world, task={"reset_mode": "eval"}, seed=0)
    try:
        td = env.reset()
        assert td["sonar"][0].item() == pytest.approx(1.0, abs=0.02)
        action = torch.tensor([1.0, 0.0])
        for step in range(200):
            td["action"] = action
            td = env.step(td)
            nxt = td["next"]
            if nxt["done"].item():
                break
            assert nxt["reward"].item() > -100.0
            td = nxt
        assert nxt["terminated"].item() is True
        assert nxt["truncated"].item() is False
        assert nxt["crash"].item() is True
        assert nxt["reward"].item() == -100.0
        assert nxt["subgoal_index"].item() == 0
        # about 1 m at up to 0.67 m/s: 1.5 - 3 s
        assert 25 <= step <= 70
        # the front edge stopped at the wall (bumper or crash range), not beyond it
        assert nxt["true_pose"][0].item() + FRONT < wall_x + 0.01
    finally:
        env.close()


# ---------------------------------------------------------------- ramps
def _ramp_pitch(z_to):
    world = _world(
        "ramp", ramps=[{"from": [0.0, 0.0], "to": [4.0, 0.0], "width": 1.4, "z_from": 0.0, "z_to": z_to}],
        platforms=[{"center": [5.0, 0.0], "size": [2.0, 1.4], "height": z_to}],
    )
    sim = WheelchairSim(world)
    try:
        r = sim.reset(Pose2D(-2.0, 0.0, 0.0))
        flat, mid = [], []
        for _ in range(200):
            r = sim.step(FWD)
            x = r["true_pose"][0]
            if -1.6 < x < -0.8:  # casters still on the flat (they sit 0.62 m ahead of the axle)
                flat.append(r["imu"][1])
            if 1.0 < x < 2.5:  # all four wheels on the slope
                mid.append(r["imu"][1])
            if x > 2.5:
                break
        return np.asarray(flat), np.asarray(mid), r
    finally:
        sim.close()


@pytest.mark.parametrize("grade", [0.10, 0.05])
def test_ramp_pitch(grade):
    flat, mid, r = _ramp_pitch(4.0 * grade)
    assert len(flat) > 5 and len(mid) > 10
    expected = math.degrees(math.atan(grade))  # 5.71 deg for 10%, 2.86 deg for 5%
    assert np.degrees(np.abs(flat)).max() < 0.5
    assert np.degrees(mid.mean()) == pytest.approx(expected, abs=0.5)
    assert np.degrees(np.abs(mid - math.atan(grade))).max() < 0.5  # nose-up positive, steady
    assert r["z"][0] == pytest.approx(grade * r["true_pose"][0], abs=0.03)  # climbed
    assert r["velocity"][0] > 0.6  # the motors hold the speed uphill


# ---------------------------------------------------------------- the 90 cm door
def _door_env(lateral):
    # 1.5 m corridor along x; a wall across it at x = 3 with a 0.9 m door centred on y = 0;
    # start 2 m before the door, facing it, offset ``lateral``; subgoal 2 m beyond the door
    world = _world(
        "door", bounds=(-2, -2, 8, 2), start=(1.0, lateral, 0.0), subgoals=((5.0, lateral),),
        walls=[[[-1.0, 0.8], [7.0, 0.8]], [[-1.0, -0.8], [7.0, -0.8]]],
        doors=[{"from": [3.0, -0.8], "to": [3.0, 0.8], "width": 0.9}],
    )
    return WheelchairEnv(world=world, task={"reset_mode": "eval"}, seed=0)


def _drive_env(env, action, max_steps):
    td = env.reset()
    a = torch.as_tensor(action, dtype=torch.float32)
    nexts = []
    for _ in range(max_steps):
        td["action"] = a
        td = env.step(td)
        nexts.append(td["next"].clone())
        if td["next", "done"].item():
            break
        td = td["next"]
    return torch.stack(nexts)


@pytest.mark.slow
def test_door_centred_pass_without_contact():
    env = _door_env(0.0)
    try:
        traj = _drive_env(env, [0.5, 0.0], 400)
        last = traj[-1]
        assert not traj["contact"].any()
        assert not traj["crash"].any()
        assert last["terminated"].item() and last["goal_reached"].item()
        assert last["subgoal_index"].item() == 1
        assert last["reward"].item() > 99.0
        # passing the door, the side sonars saw the frame at about the 13-cm side clearance
        assert traj["clearance"].min().item() == pytest.approx(0.9 / 2 - HALF_W, abs=0.04)
        assert traj["true_pose"][:, 1].abs().max().item() < 0.05
    finally:
        env.close()


@pytest.mark.parametrize("lateral", [0.25, -0.25])
def test_door_offset_hits_frame(lateral):
    env = _door_env(lateral)
    try:
        traj = _drive_env(env, [0.5, 0.0], 400)
        last = traj[-1]
        assert last["terminated"].item() and last["crash"].item()
        assert last["reward"].item() == -100.0
        assert not traj["goal_reached"].any()
        # it crashed at the door, with the front edge at the wall (x = 3 - 0.05 - jamb depth)
        assert 3.0 - 0.2 < last["true_pose"][0].item() + FRONT < 3.1
    finally:
        env.close()


# ---------------------------------------------------------------- seeding
def _fixed_actions(n=50):
    g = torch.Generator().manual_seed(7)
    a = torch.rand(n, 2, generator=g) * 2 - 1
    a[:, 0] = a[:, 0].abs() * 0.6  # mostly forward, some turning
    return a


def _rollout(env, actions):
    first = env.reset()
    td = first
    outs = []
    for a in actions:
        td["action"] = a.clone()
        td = env.step(td)
        outs.append(td["next"].clone())
        td = td["next"]
        if td["done"].item():
            td = env.reset()
    return first, torch.stack(outs)


@pytest.fixture(scope="module")
def wst_cfg():
    return compose("config")


@pytest.mark.slow
def test_same_seed_bit_identical_rollouts(wst_cfg):
    actions = _fixed_actions()
    env_a, env_b = make_env(wst_cfg, seed=3), make_env(wst_cfg, seed=3)
    try:
        first_a, ta = _rollout(env_a, actions)
        first_b, tb = _rollout(env_b, actions)
        assert ta["observation"].shape == (50, 16)
        assert torch.equal(first_a["observation"], first_b["observation"])
        assert torch.equal(first_a["true_pose"], first_b["true_pose"])
        assert torch.equal(ta["observation"], tb["observation"])
        assert torch.equal(ta["reward"], tb["reward"])
        assert torch.equal(ta["true_pose"], tb["true_pose"])
        assert torch.equal(ta["done"], tb["done"])
    finally:
        env_a.close()
        env_b.close()


def test_different_seed_different_first_reset(wst_cfg):
    envs = [make_env(wst_cfg, seed=s) for s in (3, 4)]
    try:
        a, b = (e.reset() for e in envs)
        assert not torch.equal(a["true_pose"], b["true_pose"])
        assert not torch.equal(a["observation"], b["observation"])
        # successive train resets of one env differ too
        assert not torch.equal(envs[0].reset()["true_pose"], a["true_pose"])
    finally:
        for e in envs:
            e.close()


def test_set_seed_restarts_the_reset_sequence():
    world = _world("open")
    env = WheelchairEnv(world=world, seed=11)
    try:
        first = env.reset()["true_pose"].clone()
        env.reset()
        env.set_seed(11)
        assert torch.equal(env.reset()["true_pose"], first)
    finally:
        env.close()


# ---------------------------------------------------------------- domain randomisation
def test_mass_randomisation_changes_chassis_mass():
    rz = RandomizationConfig(mass_range=(100.0, 140.0), resample_every=1)
    sim = WheelchairSim(_world("open"), randomization=rz, seed=5)
    try:
        masses = []
        for _ in range(5):
            sim.reset(SPOT)
            m = sim.chassis_mass
            assert 100.0 <= m <= 140.0
            info = pb.getDynamicsInfo(sim.robot_id, -1, physicsClientId=sim.client)
            assert info[0] == pytest.approx(m + ROBOT.user_mass)
            # inertia recomputed with Eq. 3.16 for the new total mass
            assert info[2] == pytest.approx(cuboid_inertia(m + ROBOT.user_mass, ROBOT.length, ROBOT.width, ROBOT.height))
            masses.append(m)
        assert len(set(masses)) == 5
        assert ROBOT.chassis_mass not in masses
    finally:
        sim.close()


def test_mass_resample_every_n_episodes():
    rz = RandomizationConfig(mass_range=(100.0, 140.0), resample_every=3)
    sim = WheelchairSim(_world("open"), randomization=rz, seed=5)
    try:
        masses = []
        for _ in range(6):
            sim.reset(SPOT)
            masses.append(sim.chassis_mass)
        assert masses[0] == masses[1] == masses[2] != masses[3] == masses[4] == masses[5]
    finally:
        sim.close()


def test_period_jitter():
    rz = RandomizationConfig(period_jitter_mean=0.01)
    sim = WheelchairSim(_world("open"), randomization=rz, seed=2)
    try:
        r = sim.reset(SPOT)
        assert r["dt"][0] == pytest.approx(0.05)
        dts = np.array([sim.step(np.zeros(2))["dt"][0] for _ in range(60)])
        assert np.all(dts >= 0.05 - 1e-12)
        assert dts.mean() > 0.052
        assert dts.mean() == pytest.approx(0.06, abs=0.006)
        ts = sim.physics.time_step
        assert np.allclose(np.round(dts / ts) * ts, dts)  # whole physics steps
    finally:
        sim.close()


def test_no_jitter_by_default(open_sim):
    open_sim.reset(SPOT)
    assert all(open_sim.step(np.zeros(2))["dt"][0] == pytest.approx(0.05) for _ in range(5))
