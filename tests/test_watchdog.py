"""Issue 20, deployment: a watchdog that no timestamp can switch off, validated settings, out-of-range
user commands as faults in every mode, and the reverse-into-contact run of the real-chair model
(hardware in the loop, ROS-free: the simulator and the controller core in lockstep)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wcrl.deploy.controller import OK, ControllerConfig, DeploymentController

ROOT = Path(__file__).resolve().parents[1]
ENTRIES = [{"key": "sonar", "low": 0.0, "high": 3.0}, {"key": "velocity", "low": [-0.67, -1.3], "high": [0.67, 1.3]},
           {"key": "user_action", "low": -1.0, "high": 1.0}, {"key": "risk", "low": 0.0, "high": 1.0}]
FORWARD = lambda obs: np.array([0.8, 0.0])  # noqa: E731


def _layout():
    from wcrl.sim.robot import RobotParams
    from wcrl.sim.sensors import RangeSensorConfig, build_layout

    return build_layout("sonar", RangeSensorConfig(), RobotParams())


def _ctl(policy=FORWARD, **kw):
    return DeploymentController(policy, ENTRIES, _layout(), 0.67, 1.3, ControllerConfig(**kw), {"min_safety_range": 0.25})


def _feed(ctl, t, stamp=None, user=(0.5, 0.0)):
    s = t if stamp is None else stamp
    for i in range(ctl.cfg.n_sonars):
        ctl.update_sonar(i, 2.0, s)
    ctl.update_odom(0.0, 0.0, s)
    ctl.update_user(*user, s)


# ------------------------------------------------------------------------------ stamps and clock
@pytest.mark.parametrize("stamp", [math.nan, math.inf, -math.inf])
def test_a_non_finite_stamp_is_an_input_fault(stamp):
    ctl = _ctl()
    _feed(ctl, 0.0)
    assert ctl.step(0.01)[2] == OK
    assert "non-finite sonar[3] stamp" in ctl.update_sonar(3, 2.0, stamp)
    v, w, reason = ctl.step(0.02)
    assert (v, w) == (0.0, 0.0) and reason.startswith("non-finite sonar[3] stamp")
    assert "non-finite odometry stamp" in ctl.update_odom(0.0, 0.0, stamp)
    assert "non-finite user input stamp" in ctl.update_user(0.1, 0.0, stamp)


@pytest.mark.parametrize("future", [1e12, 10.0, 0.2])
def test_a_future_stamp_never_counts_as_fresh(future):
    """The reported case: a far-future stamp, then 10 s of silence: "ok" with v = 0.447 before."""
    ctl = _ctl()
    _feed(ctl, 0.0)
    ctl.update_sonar(5, 2.0, future)  # the one far-future reading
    for t in [t for t in (0.01, 5.0, 9.9) if t < future - 0.06]:  # every step before that stamp: a clock fault
        v, w, reason = ctl.step(t)
        assert (v, w) == (0.0, 0.0) and "sonar[5] stamp" in reason and "after the controller clock" in reason
    later = 10.0 if future < 10.0 else 2e12
    _feed(ctl, later)  # real readings again, the future stamp now in the past
    assert ctl.step(later + 0.01)[2] == OK


def test_a_small_future_stamp_within_the_tolerance_is_accepted():
    ctl = _ctl(future_tolerance_s=0.05)
    _feed(ctl, 0.0, stamp=0.03)
    assert ctl.step(0.0)[2] == OK


@pytest.mark.parametrize("now", [math.nan, math.inf, "x", None])
def test_a_non_finite_now_is_a_fault(now):
    ctl = _ctl()
    _feed(ctl, 0.0)  # inputs 100 s old for a clock that says 100: stale; for a NaN clock: a fault, never "ok"
    v, w, reason = ctl.step(now)
    assert (v, w) == (0.0, 0.0) and "controller clock" in reason
    assert ctl.step(100.0)[2].startswith("stale")


def test_a_clock_behind_the_stamps_is_a_fault():
    ctl = _ctl()
    _feed(ctl, 50.0)
    v, w, reason = ctl.step(0.0)  # a clock 50 s behind the stamps
    assert (v, w) == (0.0, 0.0) and "50.000 s after the controller clock" in reason


# ------------------------------------------------------------------------------ settings
@pytest.mark.parametrize("setting, value, pieces", [
    ("stale_after_s", math.nan, "controller.stale_after_s"),
    ("stale_after_s", math.inf, "controller.stale_after_s"),
    ("stale_after_s", 0.0, "controller.stale_after_s"),
    ("control_period_s", math.nan, "controller.control_period_s"),
    ("control_period_s", -0.05, "controller.control_period_s"),
    ("max_linear_speed", math.nan, "controller.max_linear_speed"),
    ("max_reverse_speed", -0.1, "controller.max_reverse_speed"),
    ("max_angular_speed", math.inf, "controller.max_angular_speed"),
    ("median_window", 0, "controller.median_window"),
    ("sonar_max_range", math.nan, "controller.sonar_max_range"),
    ("future_tolerance_s", -1.0, "controller.future_tolerance_s"),
    ("assist", "yes", "controller.assist"),
    ("max_user_command_norm", 2.0, "controller.max_user_command_norm"),
])
def test_every_setting_is_validated_at_construction(setting, value, pieces):
    with pytest.raises(ValueError, match=pieces.replace(".", r"\.")) as info:
        ControllerConfig(**{setting: value})
    assert "\n" not in str(info.value)


def test_limits_within_the_robots():
    with pytest.raises(ValueError, match=r"controller.max_linear_speed: must be at most the robot's 0.67"):
        _ctl(max_linear_speed=0.9)
    with pytest.raises(ValueError, match=r"controller.max_angular_speed: must be at most the robot's 1.3"):
        _ctl(max_angular_speed=2.0)
    with pytest.raises(ValueError, match="unknown controller setting"):
        ControllerConfig.from_mapping({"stale_afer_s": 0.1})
    ctl = _ctl()
    ctl.cfg.stale_after_s = math.nan  # changed after construction: caught when a controller is made from it
    with pytest.raises(ValueError, match="stale_after_s"):
        DeploymentController(None, ENTRIES, _layout(), 0.67, 1.3, ctl.cfg)


def test_deploy_config_validation_names_the_key():
    from wcrl.config import compose
    from wcrl.validation import ConfigError, validate

    cfg = compose("deploy", ["deploy.controller.stale_after_s=.nan"])
    with pytest.raises(ConfigError, match=r"deploy.controller: controller.stale_after_s"):
        validate("deploy", cfg)
    validate("deploy", compose("deploy"))


# ------------------------------------------------------------------------------ user commands
@pytest.mark.parametrize("assist", [False, True])
def test_out_of_range_joystick_is_a_fault_in_every_mode(assist):
    ctl = _ctl(assist=assist)
    _feed(ctl, 0.0)
    reason = ctl.update_joy([1e9, -1e9], [0], 0.01)
    assert reason and "outside [-1, 1]" in reason
    v, w, why = ctl.step(0.02)
    assert (v, w) == (0.0, 0.0) and why == reason
    assert ctl.update_joy([0.0, 1.0], [0], 0.03) is None  # full stick is fine, and clears the fault
    assert ctl.step(0.04)[2] == OK
    assert ctl.update_twist(5.0, 0.0, 0.05).startswith("user command")  # 5 m/s = 7.5 x v_max


# ------------------------------------------------------------------------------ reverse guard
def test_reverse_guard_unit():
    """An assistive reverse against a forward user command is refused unless the user's command is unsafe."""
    back = lambda obs: np.array([-0.6, 0.3])  # noqa: E731
    ctl = _ctl(policy=back)
    _feed(ctl, 0.0, user=(0.4, 0.0))  # all sonars at 2 m: the user's forward command is safe
    v, w, reason = ctl.step(0.01)
    assert reason == OK and v == pytest.approx(0.4 * 0.67) and w == 0.0 and ctl.last_guard.startswith("assistive reverse refused")
    ctl.update_sonar(0, 0.15, 0.02)  # an obstacle 0.15 m straight ahead: the user's command is unsafe
    for _ in range(2):
        ctl.update_sonar(0, 0.15, 0.02)
    v, w, reason = ctl.step(0.03)
    assert reason == OK and v == pytest.approx(-0.3) and ctl.last_guard.endswith("unsafe")
    off = _ctl(policy=back, reverse_guard=False)
    _feed(off, 0.0, user=(0.4, 0.0))
    assert off.step(0.01)[0] == pytest.approx(-0.3)
    rev = _ctl(policy=back)
    _feed(rev, 0.0, user=(-0.3, 0.0))  # the user reverses: the assistant may too
    assert rev.step(0.01)[0] == pytest.approx(-0.3) and rev.last_guard is None


def _corridor_a(reverse_guard: bool, steps: int = 100):
    """The real-chair model, assistance on, joystick held forward at 0.4 from the start of wst_train's
    corridor A for 5 s: the simulator and the controller core in lockstep at 20 Hz (the HIL loop)."""
    from wcrl.deploy.controller import load_deployment
    from wcrl.deploy.sim_node import make_sim

    ctl, _ = load_deployment(ROOT / "policies" / "uc_sac_laggy_dr" / "policy.pt",
                             ControllerConfig(median_window=3, assist=True, reverse_guard=reverse_guard))
    env, sim = make_sim("wst_train")
    try:
        reading = sim.reset(env.world.scenarios[0].start)
        r = sim.robot
        cmds, contacts, t = [], 0, 0.0
        for _ in range(steps):
            for i, x in enumerate(reading["sonar"]):
                ctl.update_sonar(i, float(x), t)
            ctl.update_odom(*(float(x) for x in reading["velocity"]), t, tuple(float(x) for x in reading["odom_pose"]))
            ctl.update_joy([0.0, 0.4], [0, 0, 0, 0], t)
            v, w, reason = ctl.step(t + 0.001)
            assert reason == OK
            cmds.append((v, w))
            reading = sim.step(np.clip([v / r.max_linear_speed, w / r.max_angular_speed], -1.0, 1.0))
            contacts += bool(reading["contact"][0])
            t += 0.05
        return np.array(cmds), contacts, reading["true_pose"], ctl
    finally:
        env.close()


@pytest.mark.skipif(not (ROOT / "policies" / "uc_sac_laggy_dr" / "policy.pt").exists(), reason="no shipped uc_sac_laggy_dr")
@pytest.mark.slow
def test_hil_corridor_a_forward_with_assistance_no_contact():
    """The shipped real-chair model in the HIL loop, joystick forward in corridor A: the chair drives forward
    through it without contact, with the reverse guard and without. (The 100k-step model of 2026-12-12 reversed
    at every step into the wall behind the start without the guard; the guard itself: test_reverse_guard_unit.)"""
    for guard in (False, True):
        cmds, contacts, pose, ctl = _corridor_a(reverse_guard=guard)
        assert contacts == 0 and np.all(cmds[:, 0] > 0), guard
        assert pose[0] - 1.0 > 1.0 and abs(pose[1] - 0.75) < 0.2, guard  # > 1 m along corridor A, still centred
        if guard:
            assert ctl.guard_count == 0  # the model never wanted to reverse against the user's forward command
