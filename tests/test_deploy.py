"""Real-robot deployment (issue 6): the controller core without ROS, trial mode, and the ROS 1
hardware-in-the-loop run (a real roscore, the simulated chair node, the deployment node)."""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from wcrl.deploy.controller import OK, ControllerConfig, DeploymentController, MedianFilter, load_deployment
from wcrl.deploy.trial import RunRecorder, assistance_order, load_runs

ROOT = Path(__file__).resolve().parents[1]
TINY_CKPT = ["+experiment=assist", "user=laggy", "algo=uc_sac", "train.num_envs=1", "train.buffer_size=100",
             "algo.model.hidden=[32,32]", "train.progress_bar=false"]
ENTRIES = [{"key": "sonar", "low": 0.0, "high": 3.0}, {"key": "velocity", "low": [-0.67, -1.3], "high": [0.67, 1.3]},
           {"key": "user_action", "low": -1.0, "high": 1.0}, {"key": "risk", "low": 0.0, "high": 1.0}]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A tiny untrained uc_sac checkpoint in wcrl.train's format (Trainer.state), or a shipped one."""
    shipped = sorted(ROOT.glob("policies/uc_sac_laggy*/policy.pt"))
    if shipped:
        return shipped[0]
    from wcrl.config import compose
    from wcrl.train import Trainer

    run = tmp_path_factory.mktemp("uc_sac_tiny")
    t = Trainer(compose("train", TINY_CKPT), run)
    try:
        t.save("policy.pt")
    finally:
        t.close()
    return run / "checkpoints" / "policy.pt"


def _layout():
    from wcrl.sim.robot import RobotParams
    from wcrl.sim.sensors import RangeSensorConfig, build_layout

    return build_layout("sonar", RangeSensorConfig(), RobotParams())  # the chair's RayLayout (mounts in radians)


def _ctl(policy=None, **kw):
    cfg = ControllerConfig(**kw)
    return DeploymentController(policy, ENTRIES, _layout(), 0.67, 1.3, cfg, {"min_safety_range": 0.25})


def _feed(ctl, t, ranges=2.0, v=0.0, w=0.0, user=(0.5, 0.0)):
    ranges = np.broadcast_to(np.asarray(ranges, dtype=float), (ctl.cfg.n_sonars,))
    for i, r in enumerate(ranges):
        assert ctl.update_sonar(i, r, t) is None
    assert ctl.update_odom(v, w, t, (0.0, 0.0, 0.0)) is None
    assert ctl.update_user(*user, t) is None


def test_median_filter_over_the_last_n_readings():
    f = MedianFilter(2, window=3)
    for x in (1.0, 2.9, 1.1, 1.2):  # the window drops 1.0: median of (2.9, 1.1, 1.2)
        f.add(0, x)
    assert f.value(0) == pytest.approx(1.2)
    ctl = _ctl(median_window=3)
    for k, r in enumerate((1.0, 0.05, 1.1)):  # one spurious echo is filtered out
        _feed(ctl, 0.01 * k, ranges=r)
    assert ctl.filtered_sonar() == pytest.approx(np.full(11, 1.0))
    v, w, reason = ctl.step(0.03)
    assert reason == OK
    assert ctl.last_observation[:11] == pytest.approx(np.full(11, 1.0 / 3.0))


@pytest.mark.slow
def test_passthrough_and_policy_commands_scaled_and_clipped_to_the_limits():
    ctl = _ctl(policy=lambda obs: np.array([1.0, -1.0]), max_linear_speed=0.5, max_angular_speed=0.8)
    _feed(ctl, 0.0)
    v, w, reason = ctl.step(0.01)
    assert reason == OK and (v, w) == (0.5, -0.8)
    ctl.cfg.assist = False  # no assistance: the user's command, in the training scaling
    v, w, reason = ctl.step(0.02)
    assert reason == OK and v == pytest.approx(0.5 * 0.67) and w == 0.0
    rng = np.random.default_rng(0)
    wild = DeploymentController(lambda obs: rng.uniform(-5, 5, 2), ENTRIES, _layout(), 0.67, 1.3,
                                ControllerConfig(max_linear_speed=0.4, max_reverse_speed=0.1, max_angular_speed=0.6))
    for k in range(200):
        _feed(wild, 0.05 * k, ranges=rng.uniform(0.1, 3.0, 11), v=rng.uniform(-0.7, 0.7), user=tuple(rng.uniform(-1, 1, 2)))
        v, w, _ = wild.step(0.05 * k + 0.01)
        assert -0.1 <= v <= 0.4 and -0.6 <= w <= 0.6


def test_stale_inputs_give_zero_within_the_watchdog_time():
    ctl = _ctl(policy=lambda obs: np.array([0.8, 0.2]))
    assert ctl.cfg.stale_s == pytest.approx(0.1)  # two control periods by default
    v, w, reason = ctl.step(0.0)
    assert (v, w) == (0.0, 0.0) and reason.startswith("no sonar[0]")
    _feed(ctl, 0.0)
    assert ctl.step(0.05)[2] == OK
    for i in range(11):  # sonar 4 stops, the rest keep coming (stamps never after the clock: that is a fault)
        if i != 4:
            ctl.update_sonar(i, 2.0, 0.1)
    ctl.update_odom(0.0, 0.0, 0.1)
    ctl.update_user(0.5, 0.0, 0.1)
    assert ctl.step(0.1)[2] == OK
    v, w, reason = ctl.step(0.1001)
    assert (v, w) == (0.0, 0.0) and reason.startswith("stale sonar[4]")
    for inp, feed in (("odometry", lambda t: ctl.update_odom(0, 0, t)), ("user input", lambda t: ctl.update_user(0.1, 0, t))):
        _feed(ctl, 1.0)
        assert ctl.step(1.05)[2] == OK
        for i in range(11):
            ctl.update_sonar(i, 2.0, 1.1)
        (ctl.update_user(0.1, 0, 1.1) if inp == "odometry" else ctl.update_odom(0, 0, 1.1))
        v, w, reason = ctl.step(1.11)
        assert (v, w) == (0.0, 0.0) and reason.startswith(f"stale {inp}")


@pytest.mark.parametrize("bad, expect", [(float("nan"), "NaN sonar"), (-0.2, "negative sonar"), (3.5, "out-of-range sonar"),
                                         ("abc", "malformed sonar"), (float("-inf"), "negative sonar")])
def test_invalid_sonar_readings_give_zero_and_a_reason(bad, expect):
    ctl = _ctl(policy=lambda obs: np.array([0.8, 0.0]))
    _feed(ctl, 0.0)
    reason = ctl.update_sonar(3, bad, 0.01)
    assert reason is not None and reason.startswith(expect)
    v, w, why = ctl.step(0.02)
    assert (v, w) == (0.0, 0.0) and why == reason
    ctl.update_sonar(3, 2.0, 0.03)  # the next valid reading of that sensor clears the fault
    assert ctl.step(0.04)[2] == OK
    assert ctl.update_sonar(3, float("inf"), 0.05) is None  # REP 117: +inf = no echo = max range
    assert ctl.update_sonar(3, 3.03, 0.05) is None  # within the tolerance: clamped to max range


def test_malformed_odometry_and_user_input_give_zero():
    ctl = _ctl(policy=lambda obs: np.array([0.8, 0.0]))
    cases = [lambda: ctl.update_odom(float("nan"), 0.0, 0.01), lambda: ctl.update_odom(0.1, 0.0, 0.01, (1.0, 2.0)),
             lambda: ctl.update_user(0.2, float("nan"), 0.01), lambda: ctl.update_user(3.0, 0.0, 0.01),
             lambda: ctl.update_joy([0.5], [], 0.01, axis_linear=1), lambda: ctl.update_twist("x", 0.0, 0.01)]
    for bad in cases:
        _feed(ctl, 0.0)
        reason = bad()
        assert reason
        v, w, why = ctl.step(0.02)
        assert (v, w) == (0.0, 0.0) and why == reason
    _feed(ctl, 0.0)  # Joy mapping: axes, dead zone, deadman
    assert ctl.update_joy([0.02, -0.5], [0], 0.0, axis_linear=1, axis_angular=0, scale_linear=-1.0) is None
    assert ctl.user_action.tolist() == [0.5, 0.0]
    ctl.update_joy([0.3, 0.5], [0], 0.0, deadman_button=0)
    assert ctl.user_action.tolist() == [0.0, 0.0]
    ctl.update_twist(0.335, -0.65, 0.0)
    assert ctl.user_action == pytest.approx([0.5, -0.5])


def test_estop_latches_until_reset():
    ctl = _ctl(policy=lambda obs: np.array([0.8, 0.0]))
    _feed(ctl, 0.0)
    assert ctl.step(0.01)[2] == OK
    ctl.set_estop(True)
    ctl.set_estop(False)  # releasing the button does not release the latch
    _feed(ctl, 0.02)
    v, w, reason = ctl.step(0.03)
    assert (v, w) == (0.0, 0.0) and reason.startswith("e-stop")
    ctl.reset_estop()
    assert ctl.step(0.04)[2] == OK


def test_safety_filter_option():
    ctl = _ctl(policy=lambda obs: np.array([0.8, 0.0]), safety=True, safety_range=0.25)
    _feed(ctl, 0.0, ranges=[0.2] + [2.0] * 10)  # front sonar below the safety range, driving forward
    v, w, reason = ctl.step(0.01)
    assert (v, w) == (0.0, 0.0) and reason.startswith("safety stop")
    ctl.policy = lambda obs: np.array([-0.5, 0.0])  # backing away is allowed
    assert ctl.step(0.02)[2] == OK


def test_refuses_an_autonomous_observation():
    with pytest.raises(ValueError, match="not available on the robot"):
        DeploymentController(None, ENTRIES + [{"key": "goal", "low": 0, "high": 1}], _layout(), 0.67, 1.3)


@pytest.mark.slow
def test_observation_and_action_equal_training(checkpoint):
    """Same readings -> the observation the shared-control env's ObservationAssembler gives (with
    risk), and the deployed action equals the TorchRL policy's deterministic action."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from wcrl.evaluate import load_policy

    ctl, info = load_deployment(checkpoint, ControllerConfig(median_window=3))
    assert info["obs_dim"] == 17 and info["algo"] == "uc_sac"
    env, policy, _ = load_policy(checkpoint)
    try:
        env.set_seed(3)
        td = env.reset()
        g = torch.Generator().manual_seed(0)
        for k in range(25):
            td["action"] = torch.rand(2, generator=g) * 2 - 1
            td = env.step(td)["next"]
            t = 0.05 * k
            for _ in range(3):  # a full median window of the same readings
                for i, r in enumerate(td["sonar"].tolist()):
                    assert ctl.update_sonar(i, r, t) is None
            ctl.update_odom(*td["velocity"].tolist(), t)
            ctl.update_user(*td["user_action"].tolist(), t)
            v, w, reason = ctl.step(t + 0.01)
            assert reason == OK
            np.testing.assert_allclose(ctl.last_observation, td["observation"].numpy(), atol=1e-6)
            np.testing.assert_allclose(ctl.last_risk, td["risk"].numpy(), atol=1e-6)
            with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
                a = policy(td.clone())["action"].numpy()
            np.testing.assert_allclose(ctl.last_action, a, atol=1e-5)
            if td["done"].item():
                td = env.reset()
    finally:
        env.close()


def test_trial_order_and_recorded_run_in_the_evaluation_format(tmp_path):
    assert assistance_order(1) == [True, False] and assistance_order(2) == [False, True]
    assert assistance_order(3, 4) == [True, False, True, False]
    for p, run in ((1, 0), (1, 1), (2, 0)):
        rec = RunRecorder(p, run, assistance_order(p)[run], course="circuit")
        for k in range(40):
            rec.bumper(k in (10, 11, 30), 0.05 * k)
            rec.record(0.05 * k, (0.01 * k, 0.0, 0.0), (0.2, 0.0), (0.5, 0.0), (0.3, 0.0), OK if k % 10 else "stale sonar[1]", 1.0 + 0.01 * k)
        rec.finish(tmp_path)
    import csv

    from wcrl.evaluate import SUMMARY_COLUMNS

    with open(tmp_path / "eval_summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == SUMMARY_COLUMNS and [r["policy"] for r in rows] == ["assist", "none"]
    assert float(rows[0]["collisions_per_episode"]) == 2.0  # two rising edges per run
    ep = [r["row"] for r in load_runs(tmp_path)]
    assert ep[0]["min_clearance_m"] == pytest.approx(1.0) and ep[0]["time_s"] == pytest.approx(1.95)
    assert ep[0]["zero_commands"] == 4 and 0 < ep[0]["agreeability"] <= 1
    assert (tmp_path / "eval_summary.md").exists() and (tmp_path / "runs" / "p001_run0.csv").exists()


# ---------------------------------------------------------------------- ROS 1 integration
def _ros_missing() -> str | None:
    if shutil.which("roscore") is None:
        return "roscore is not installed (Debian ros-core; scripts/setup.sh installs it as root)"
    try:
        import rosgraph  # noqa: F401
        import rospy  # noqa: F401
        from geometry_msgs.msg import Twist  # noqa: F401
        from nav_msgs.msg import Odometry  # noqa: F401
        from sensor_msgs.msg import Joy, Range  # noqa: F401
    except ImportError as exc:
        return f"rospy / ROS messages are not importable ({exc}); scripts/setup.sh installs them as root"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kill(p: subprocess.Popen, sig=signal.SIGINT, wait: float = 10.0) -> None:
    if p.poll() is not None:
        return
    try:
        os.killpg(p.pid, sig)
        p.wait(wait)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        pass
    if p.poll() is None:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(5)


@pytest.fixture
def ros_master(tmp_path):
    missing = _ros_missing()
    if missing:
        pytest.skip(missing)
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", ROS_HOME=str(tmp_path / "ros_home"),
               ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    procs: list[subprocess.Popen] = []
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=open(tmp_path / "roscore.log", "w"),
                            stderr=subprocess.STDOUT, start_new_session=True)
    procs.append(core)
    try:
        import xmlrpc.client

        deadline = time.monotonic() + 30
        while True:
            try:
                xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getPid("/test")
                break
            except OSError:
                if time.monotonic() > deadline or core.poll() is not None:
                    raise RuntimeError("roscore did not start: " + (tmp_path / "roscore.log").read_text()[-2000:])
                time.sleep(0.2)
        yield SimpleNamespace(env=env, procs=procs, tmp=tmp_path)
    finally:
        for p in reversed(procs):  # nodes first, roscore (and its rosmaster / rosout children) last
            _kill(p)


def _start(ros, name: str, args: list[str]) -> subprocess.Popen:
    log = open(ros.tmp / f"{name}.log", "w")
    p = subprocess.Popen([sys.executable, "-m", *args, f"hydra.run.dir={ros.tmp / ('hydra_' + name)}"], env=ros.env, cwd=ROOT,
                         stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    ros.procs.append(p)  # killed (reversed) before roscore
    return p


@pytest.mark.slow
def test_ros_hardware_in_the_loop_course_and_sonar_loss(ros_master, checkpoint):
    """roscore + the simulated chair + the deployment node (trial mode, participant 2 run 0 =
    no assistance): the scripted joystick drives a short course, the run is recorded; the sonar
    publishers stop mid-run and every cmd_vel after the watchdog time is zero."""
    ros = ros_master
    stop_at, duration = 3.0, 4.5
    joystick = "[[0.0,0.5,0.0],[1.0,0.4,0.25],[1.8,0.4,-0.25],[2.6,0.5,0.0]]"  # wst_train corridor A: a lane change
    sim = _start(ros, "sim", ["wcrl.deploy.sim_node", "deploy.sim.world=wst_train", f"deploy.sim.duration_s={duration}",
                              f"deploy.sim.sonar_stop_after_s={stop_at}", f"deploy.sim.joystick={joystick}",
                              f"deploy.sim.log={ros.tmp / 'sim_log.json'}"])
    node = _start(ros, "deploy", ["wcrl.deploy.node", "deploy=real_robot", f"deploy.checkpoint={checkpoint}",
                                  "deploy.trial.enabled=true", "deploy.trial.participant=2", "deploy.trial.run=0",
                                  f"deploy.trial.out_dir={ros.tmp / 'trial'}"])
    try:
        sim.wait(timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("the sim node did not finish its run:\n" + (ros.tmp / "sim.log").read_text()[-3000:]
                    + "\n--- deploy:\n" + (ros.tmp / "deploy.log").read_text()[-3000:])
    _kill(node)  # SIGINT: the node commands zero and writes the trial run
    logs = "\n--- sim:\n" + (ros.tmp / "sim.log").read_text()[-3000:] + "\n--- deploy:\n" + (ros.tmp / "deploy.log").read_text()[-3000:]
    assert sim.returncode == 0, logs
    log = json.loads((ros.tmp / "sim_log.json").read_text())
    assert log["t_start"] is not None, "the chair never got a non-zero command" + logs
    # the course: the chair drove forward and turned (odometry and ground truth)
    xy = np.array(log["true_pose"])
    moved = np.linalg.norm(xy[-1, :2] - xy[0, :2])
    assert moved > 0.5, f"chair moved {moved:.2f} m" + logs
    assert np.abs(np.remainder(xy[:, 2] - xy[0, 2] + np.pi, 2 * np.pi) - np.pi).max() > 0.1  # it turned
    assert not any(log["contact"]), "the scripted course hit a wall" + logs
    cmds = np.array(log["cmd_received"])
    assert np.all(cmds[:, 1] <= 0.67 + 1e-9) and np.all(np.abs(cmds[:, 2]) <= 1.3 + 1e-9)
    # the watchdog: zero within stale_after (0.1 s) + one period + scheduling slack of the last sonar
    t_last = log["sonar_last_published"]
    limit = t_last + 0.1 + 0.05 + 0.1
    after = cmds[cmds[:, 0] > limit]
    assert len(after) >= 5, logs
    assert np.all(after[:, 1:] == 0.0), f"non-zero cmd_vel after the sonars stopped: {after[after[:, 1] != 0][:5]}" + logs
    before = cmds[(cmds[:, 0] < t_last) & (cmds[:, 0] > t_last - 1.0)]
    assert np.any(before[:, 1] > 0.2), "the chair was not driving before the sonars stopped" + logs
    # the recorded trial run, in wcrl.evaluate's format
    runs = load_runs(ros.tmp / "trial")
    assert len(runs) == 1, logs
    row, steps = runs[0]["row"], runs[0]["steps"]
    assert row["assistance"] is False and row["participant"] == 2 and row["steps"] > 40
    assert row["collisions"] == 0 and row["success"] is True
    assert any(s["reason"].startswith("stale sonar") for s in steps)
    assert max(s["x"] for s in steps) - min(s["x"] for s in steps) + max(s["y"] for s in steps) - min(s["y"] for s in steps) > 0.5
    ok = [s for s in steps if s["reason"] == OK]
    assert ok and all(s["cmd_v"] == pytest.approx(s["user_v"] * 0.67, abs=1e-6) for s in ok)  # no assistance: the user's command
    assert math.isfinite(row["min_clearance_m"]) and (ros.tmp / "trial" / "eval_summary.csv").exists()


@pytest.mark.slow
def test_ros_hardware_in_the_loop_corridor_a_forward_with_assistance(ros_master):
    """Issue 20: the real-chair model (uc_sac_laggy_dr), assistance on, joystick held forward at 0.4 from the
    start of wst_train's corridor A for 5 s. It used to command reverse at every step (v in [-0.3, 0]) into
    the wall behind the start; the reverse guard (controller.reverse_guard, default on) sends the user's
    command when the assistive action would reverse blind against a safe forward command."""
    ckpt = ROOT / "policies" / "uc_sac_laggy_dr" / "policy.pt"
    if not ckpt.exists():
        pytest.skip("no shipped uc_sac_laggy_dr")
    ros = ros_master
    sim = _start(ros, "sim", ["wcrl.deploy.sim_node", "deploy.sim.world=wst_train", "deploy.sim.duration_s=5.0",
                              "deploy.sim.joystick=[[0.0,0.4,0.0]]", f"deploy.sim.log={ros.tmp / 'sim_log.json'}"])
    node = _start(ros, "deploy", ["wcrl.deploy.node", "deploy=real_robot", f"deploy.checkpoint={ckpt}"])
    try:
        sim.wait(timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("the sim node did not finish its run:\n" + (ros.tmp / "sim.log").read_text()[-3000:]
                    + "\n--- deploy:\n" + (ros.tmp / "deploy.log").read_text()[-3000:])
    _kill(node)
    logs = "\n--- sim:\n" + (ros.tmp / "sim.log").read_text()[-3000:] + "\n--- deploy:\n" + (ros.tmp / "deploy.log").read_text()[-3000:]
    assert sim.returncode == 0, logs
    log = json.loads((ros.tmp / "sim_log.json").read_text())
    assert log["t_start"] is not None, "the chair never got a non-zero command" + logs
    cmds = np.array(log["cmd_received"])
    assert np.all(cmds[:, 1] >= 0.0), f"reverse commands: {cmds[cmds[:, 1] < 0][:5]}" + logs
    assert not any(log["contact"]), "contact in corridor A" + logs
    xy = np.array(log["true_pose"])
    assert xy[-1, 0] - xy[0, 0] > 1.0 and np.abs(xy[:, 1] - 0.75).max() < 0.2, xy[-1]
