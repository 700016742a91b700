"""Hardware in the loop: the PyBullet chair as a ROS 1 node on the real robot's topics.

    python -m wcrl.deploy.sim_node deploy=real_robot [deploy.sim.world=real_circuit]

Runs :class:`wcrl.sim.simulator.WheelchairSim` (PyBullet DIRECT) in real time at ``deploy.rate_hz``
(one control period per tick) and publishes what the chair's drivers publish: the 11 sonar
``sensor_msgs/Range`` topics, ``nav_msgs/Odometry`` from the simulated encoder odometry (pose and
twist), the bumper (``std_msgs/Bool``); it consumes ``cmd_vel`` (``geometry_msgs/Twist``; older than
``sim.cmd_timeout_s`` -> the chair stops, as a motor controller's own timeout). For tests:
``sim.joystick`` publishes a scripted ``sensor_msgs/Joy`` on the user topic (:class:`ScriptedJoystick`),
``sim.sonar_stop_after_s`` stops the sonar publishers mid-run (the watchdog test), ``sim.duration_s``
ends the node, ``sim.log`` writes a JSON log (wall-clock time, commands received, true poses,
contacts, whether sonars were published) when it ends. These three times run on the *run clock*,
which starts at the first non-zero ``cmd_vel`` (0 before it): a deployment node that takes a while
to load its policy still sees the whole script.
"""
from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Sequence

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from wcrl.config import CONFIG_PATH, register_resolvers

register_resolvers()


class ScriptedJoystick:
    """Piecewise-constant joystick axes: ``[[t_from_s, axis_linear, axis_angular], ...]`` (sorted by time)."""

    def __init__(self, script: Sequence[Sequence[float]], axis_linear: int = 1, axis_angular: int = 0, n_axes: int = 2):
        self.script = sorted((float(t), float(a), float(b)) for t, a, b in script)
        self.axis_linear, self.axis_angular = int(axis_linear), int(axis_angular)
        self.n_axes = max(int(n_axes), self.axis_linear + 1, self.axis_angular + 1)

    def axes(self, t: float) -> list[float]:
        lin = ang = 0.0
        for t0, a, b in self.script:
            if t >= t0:
                lin, ang = a, b
        axes = [0.0] * self.n_axes
        axes[self.axis_linear], axes[self.axis_angular] = lin, ang
        return axes


def make_sim(world: str, overrides: Sequence[str] = ()):
    """(env, sim, start pose): a WheelchairEnv built from the wcrl config (its chair is the sim)."""
    from wcrl.config import compose
    from wcrl.envs.factory import make_base_env

    cfg = compose("config", [f"world={world}", *overrides])
    env = make_base_env(OmegaConf.to_container(cfg, resolve=True))
    return env, env.sim


class SimChairNode:
    def __init__(self, dcfg: DictConfig):
        import rospy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Joy, Range
        from std_msgs.msg import Bool

        self.rospy, self.Range, self.Odometry, self.Bool, self.Joy = rospy, Range, Odometry, Bool, Joy
        self.dcfg, s = dcfg, dcfg.sim
        self.env, self.sim = make_sim(str(s.world), list(s.overrides or []))
        world = self.env.world
        sc = world.scenario(s.scenario) if s.scenario is not None else world.scenarios[0]
        self.reading = self.sim.reset(sc.start)
        self.layout = self.sim.layouts["sonar"]
        rospy.init_node(str(s.node_name), argv=[], anonymous=False)
        t = dcfg.topics
        self.sonar_pubs = [rospy.Publisher(str(n), Range, queue_size=2) for n in t.sonar]
        self.odom_pub = rospy.Publisher(str(t.odom), Odometry, queue_size=2)
        self.bumper_pub = rospy.Publisher(str(t.bumper), Bool, queue_size=2) if t.get("bumper") else None
        self.joy = None
        if s.joystick:
            j = dcfg.joy
            self.joy = ScriptedJoystick(OmegaConf.to_container(s.joystick, resolve=True), int(j.axis_linear), int(j.axis_angular))
            self.joy_pub = rospy.Publisher(str(t.user), Joy, queue_size=2)
        self.lock = threading.Lock()
        self.cmd, self.cmd_t = (0.0, 0.0), None
        rospy.Subscriber(str(t.cmd_vel), Twist, self._on_cmd, queue_size=2)
        self.log = {"t": [], "cmd": [], "true_pose": [], "odom_pose": [], "contact": [], "sonar_published": [], "min_sonar": [],
                    "cmd_received": []}
        self.t_start = None  # wall time of the first non-zero cmd_vel: the run clock's zero
        self.sonar_stopped_at = None
        self.sonar_last_published = None

    def _on_cmd(self, msg):
        with self.lock:
            self.cmd, self.cmd_t = (float(msg.linear.x), float(msg.angular.z)), time.monotonic()
            now = time.time()
            self.log["cmd_received"].append([now, self.cmd[0], self.cmd[1]])
            if self.t_start is None and (self.cmd[0] != 0.0 or self.cmd[1] != 0.0):
                self.t_start = now

    def _publish(self, reading, now_wall: float, sonars: bool) -> None:
        rospy = self.rospy
        stamp = rospy.Time.from_sec(now_wall)
        cfg = self.layout.config
        if sonars:
            fov = math.radians(float(getattr(cfg, "fov_deg", 50.0)))
            for i, (pub, r) in enumerate(zip(self.sonar_pubs, reading["sonar"])):
                m = self.Range()
                m.header.stamp, m.header.frame_id = stamp, f"sonar_{i}"
                m.radiation_type, m.field_of_view = self.Range.ULTRASOUND, fov
                m.min_range, m.max_range, m.range = float(cfg.min_range), float(cfg.max_range), float(r)
                pub.publish(m)
        o = self.Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "odom", "base_link"
        x, y, yaw = (float(v) for v in reading["odom_pose"])
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        o.twist.twist.linear.x, o.twist.twist.angular.z = (float(v) for v in reading["velocity"])
        self.odom_pub.publish(o)
        if self.bumper_pub is not None:
            self.bumper_pub.publish(self.Bool(data=bool(reading["contact"][0])))
        if self.joy is not None:
            j = self.Joy()
            j.header.stamp = stamp
            j.axes, j.buttons = self.joy.axes(self.run_time(now_wall)), [0] * 4
            self.joy_pub.publish(j)

    def run_time(self, now_wall: float) -> float:
        """Seconds on the run clock (since the first non-zero cmd_vel; 0 before it)."""
        with self.lock:
            t0 = self.t_start
        return 0.0 if t0 is None else max(0.0, now_wall - t0)

    def spin(self) -> None:
        rospy, s = self.rospy, self.dcfg.sim
        r = self.sim.robot
        rate = rospy.Rate(float(self.dcfg.rate_hz))
        try:
            while not rospy.is_shutdown():
                now_wall = time.time()
                t_run = self.run_time(now_wall)
                if s.duration_s is not None and t_run >= float(s.duration_s):
                    break
                with self.lock:
                    fresh = self.cmd_t is not None and time.monotonic() - self.cmd_t <= float(s.cmd_timeout_s)
                    v, w = self.cmd if fresh else (0.0, 0.0)
                action = np.clip([v / r.max_linear_speed, w / r.max_angular_speed], -1.0, 1.0)
                reading = self.sim.step(action)
                sonars = s.sonar_stop_after_s is None or t_run < float(s.sonar_stop_after_s)
                if not sonars and self.sonar_stopped_at is None:
                    self.sonar_stopped_at = now_wall
                    rospy.logwarn("wcrl sim chair: sonar publishers stopped")
                self._publish(reading, now_wall, sonars)
                if sonars:
                    self.sonar_last_published = time.time()
                lg = self.log
                lg["t"].append(now_wall)
                lg["cmd"].append([float(v), float(w)])
                lg["true_pose"].append([float(x) for x in reading["true_pose"]])
                lg["odom_pose"].append([float(x) for x in reading["odom_pose"]])
                lg["contact"].append(bool(reading["contact"][0]))
                lg["sonar_published"].append(bool(sonars))
                lg["min_sonar"].append(float(np.min(reading["sonar"])))
                try:
                    rate.sleep()
                except rospy.ROSInterruptException:
                    break
        finally:
            self.finish()

    def finish(self) -> None:
        s = self.dcfg.sim
        if s.log:
            with self.lock:
                out = dict(self.log, t_start=self.t_start, sonar_stopped_at=self.sonar_stopped_at,
                           sonar_last_published=self.sonar_last_published, world=str(s.world))
            p = Path(str(s.log))
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_suffix(".tmp")
            tmp.write_text(json.dumps(out))
            tmp.replace(p)
        self.env.close()


@hydra.main(config_path=CONFIG_PATH, config_name="deploy", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from wcrl.cli import one_line_errors
    from wcrl.validation import validate

    with one_line_errors():
        validate("deploy", cfg)
        node = SimChairNode(cfg.deploy)
    node.spin()


if __name__ == "__main__":
    from wcrl.cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
