"""The deployment ROS 1 node: a trained shared-control policy on a wheelchair, from configuration.

    python -m wcrl.deploy.node deploy=real_robot deploy.checkpoint=policies/uc_sac_laggy_footprint/policy.pt

Subscribes to the 11 sonar ``sensor_msgs/Range`` topics, ``nav_msgs/Odometry``, the user's input
(``sensor_msgs/Joy`` or ``geometry_msgs/Twist``: ``deploy.topics.user_type``), an e-stop
(``std_msgs/Bool``, latched until ``std_msgs/Empty`` on the reset topic) and the bumper
(``std_msgs/Bool``, recorded); publishes ``geometry_msgs/Twist`` on ``cmd_vel`` at ``rate_hz``
(20 Hz) and the reason of every command on ``status`` (``std_msgs/String``). All the logic is in
:class:`wcrl.deploy.controller.DeploymentController` (watchdog, faults, e-stop, policy, safety,
limits); this module is the ROS glue. Input freshness is measured on the node's monotonic clock at
message receipt (header stamps of other computers may be skewed). Trial mode
(``deploy.trial.enabled``) picks assistance on/off from the counterbalanced order and records the
run (:mod:`wcrl.deploy.trial`). rospy comes from Debian's python3-rospy (scripts/setup.sh).
"""
from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from wcrl.config import CONFIG_PATH, register_resolvers

from .controller import OK, ControllerConfig, load_deployment
from .trial import RunRecorder, assistance_order

register_resolvers()


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _resolve(path: str) -> str:
    p = Path(path)
    if p.is_absolute() or p.exists():
        return str(p)
    try:
        from hydra.utils import get_original_cwd

        q = Path(get_original_cwd()) / p
        if q.exists():
            return str(q)
    except ValueError:
        pass
    root = Path(__file__).resolve().parents[2] / p
    return str(root) if root.exists() else str(p)


class DeployNode:
    """ROS wiring around a :class:`DeploymentController` (module docstring)."""

    def __init__(self, dcfg: DictConfig):
        import rospy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Joy, Range
        from std_msgs.msg import Bool, Empty, String

        self.rospy, self.Twist, self.String = rospy, Twist, String
        self.dcfg = dcfg
        ccfg = ControllerConfig.from_mapping(OmegaConf.to_container(dcfg.controller, resolve=True))
        tr = dcfg.trial
        self.recorder = None
        if tr.enabled:
            ccfg.assist = assistance_order(int(tr.participant), int(tr.runs))[int(tr.run)]
        t0 = time.perf_counter()
        self.ctl, self.info = load_deployment(_resolve(str(dcfg.checkpoint)), ccfg,
                                              _resolve(str(dcfg.exported)) if dcfg.exported else None)
        load_s = time.perf_counter() - t0
        if tr.enabled:
            self.recorder = RunRecorder(int(tr.participant), int(tr.run), ccfg.assist, str(tr.course), str(dcfg.name),
                                        self.info["max_linear_speed"], self.info["max_angular_speed"])
        self.lock = threading.Lock()
        self.decision_s: list[float] = []
        rospy.init_node(str(dcfg.node_name), argv=[], anonymous=False)
        # the trial condition is never logged to the console the driver might see
        rospy.loginfo("wcrl deploy: %s model (%d-value observation) loaded in %.1f s", self.info["algo"], self.info["obs_dim"], load_s)
        t = dcfg.topics
        if len(t.sonar) != ccfg.n_sonars:
            raise ValueError(f"deploy.topics.sonar lists {len(t.sonar)} topics, controller.n_sonars is {ccfg.n_sonars}")
        self.pub = rospy.Publisher(str(t.cmd_vel), Twist, queue_size=1)
        self.status = rospy.Publisher(str(t.status), String, queue_size=1) if t.get("status") else None
        self.subs = [rospy.Subscriber(str(name), Range, self._on_sonar, callback_args=i, queue_size=5) for i, name in enumerate(t.sonar)]
        self.subs.append(rospy.Subscriber(str(t.odom), Odometry, self._on_odom, queue_size=5))
        if str(t.user_type) == "joy":
            self.subs.append(rospy.Subscriber(str(t.user), Joy, self._on_joy, queue_size=5))
        elif str(t.user_type) == "twist":
            self.subs.append(rospy.Subscriber(str(t.user), Twist, self._on_user_twist, queue_size=5))
        else:
            raise ValueError(f"deploy.topics.user_type must be joy or twist, got {t.user_type!r}")
        if t.get("estop"):
            self.subs.append(rospy.Subscriber(str(t.estop), Bool, self._on_estop, queue_size=5))
        if t.get("estop_reset"):
            self.subs.append(rospy.Subscriber(str(t.estop_reset), Empty, self._on_reset, queue_size=5))
        if t.get("bumper"):
            self.subs.append(rospy.Subscriber(str(t.bumper), Bool, self._on_bumper, queue_size=5))
        self._last_reason, self._last_log = None, 0.0

    # ------------------------------------------------------------------ callbacks
    def _fault(self, reason):
        if reason is not None:
            self.rospy.logwarn_throttle(1.0, f"wcrl deploy: {reason}")

    def _on_sonar(self, msg, i):
        with self.lock:
            self._fault(self.ctl.update_sonar(i, msg.range, time.monotonic()))

    def _on_odom(self, msg):
        try:
            tw, p = msg.twist.twist, msg.pose.pose
            v, w, pose = tw.linear.x, tw.angular.z, (p.position.x, p.position.y, _yaw(p.orientation))
        except (AttributeError, TypeError, ValueError):
            v, w, pose = None, None, None
        with self.lock:
            self._fault(self.ctl.update_odom(v, w, time.monotonic(), pose))

    def _on_joy(self, msg):
        j = self.dcfg.joy
        with self.lock:
            self._fault(self.ctl.update_joy(list(msg.axes), list(msg.buttons), time.monotonic(), int(j.axis_linear), int(j.axis_angular),
                                            float(j.scale_linear), float(j.scale_angular), float(j.deadzone),
                                            None if j.deadman_button is None else int(j.deadman_button)))

    def _on_user_twist(self, msg):
        with self.lock:
            self._fault(self.ctl.update_twist(msg.linear.x, msg.angular.z, time.monotonic()))

    def _on_estop(self, msg):
        with self.lock:
            if msg.data and not self.ctl.estop_latched:
                self.rospy.logwarn("wcrl deploy: e-stop latched")
            self.ctl.set_estop(bool(msg.data))

    def _on_reset(self, _msg):
        with self.lock:
            if self.ctl.estop_latched:
                self.rospy.loginfo("wcrl deploy: e-stop reset")
            self.ctl.reset_estop()

    def _on_bumper(self, msg):
        if self.recorder is not None:
            with self.lock:
                self.recorder.bumper(bool(msg.data), time.time())

    # ------------------------------------------------------------------ loop
    def publish(self, v: float, w: float) -> None:
        msg = self.Twist()
        msg.linear.x, msg.angular.z = float(v), float(w)
        self.pub.publish(msg)

    def tick(self) -> tuple[float, float, str]:
        with self.lock:
            t0 = time.perf_counter()
            v, w, reason = self.ctl.step(time.monotonic())
            if reason == OK:
                self.decision_s.append(time.perf_counter() - t0)
            v, w = self.ctl.limit(v, w)  # belt and braces: never outside the limits
            if not (math.isfinite(v) and math.isfinite(w)):
                v, w, reason = 0.0, 0.0, "non-finite command"
            if self.recorder is not None:
                rng = self.ctl.filtered_sonar() if all(self.ctl.filter.ready(i) for i in range(self.ctl.cfg.n_sonars)) else np.array([np.nan])
                self.recorder.record(time.time(), self.ctl.pose, self.ctl.velocity, self.ctl.user_action, (v, w), reason, float(np.min(rng)))
        self.publish(v, w)
        if self.status is not None:
            self.status.publish(self.String(data=reason))
        now = time.monotonic()
        kind = reason.split(":")[0]  # "stale sonar[0]: 0.15 s > 0.10 s" -> "stale sonar[0]"
        if reason != OK and (kind != self._last_reason or now - self._last_log > float(self.dcfg.log_every_s)):
            self.rospy.logwarn(f"wcrl deploy: zero command: {reason}")
            self._last_log = now
        elif reason == OK and self._last_reason not in (None, OK):
            self.rospy.loginfo("wcrl deploy: commanding again")
        self._last_reason = kind
        return v, w, reason

    def latency(self) -> dict:
        if not self.decision_s:
            return {"p50_ms": float("nan"), "p99_ms": float("nan"), "rate_hz": float("nan")}
        p50, p99 = np.percentile(self.decision_s, [50, 99])
        return {"p50_ms": 1e3 * float(p50), "p99_ms": 1e3 * float(p99), "rate_hz": 1.0 / float(p50)}

    def spin(self) -> None:
        rospy = self.rospy
        rate = rospy.Rate(float(self.dcfg.rate_hz))
        t_end = None if self.dcfg.duration_s is None else time.monotonic() + float(self.dcfg.duration_s)
        try:
            while not rospy.is_shutdown() and (t_end is None or time.monotonic() < t_end):
                self.tick()
                try:
                    rate.sleep()
                except rospy.ROSInterruptException:
                    break
        finally:
            for _ in range(3):  # leave the chair commanded to zero
                try:
                    self.publish(0.0, 0.0)
                except Exception:  # noqa: BLE001 - shutting down
                    break
            self.finish()

    def finish(self) -> None:
        if self.recorder is not None:
            tr = self.dcfg.trial
            path = self.recorder.finish(_resolve_out(str(tr.out_dir)), completed=bool(tr.completed),
                                        extra={"latency": self.latency(), "checkpoint": str(self.dcfg.checkpoint)})
            print(f"wcrl deploy: trial run written to {path}", flush=True)
            self.recorder = None


def _resolve_out(path: str) -> str:
    p = Path(path)
    if p.is_absolute():
        return str(p)
    try:
        from hydra.utils import get_original_cwd

        return str(Path(get_original_cwd()) / p)
    except ValueError:
        return str(p)


@hydra.main(config_path=CONFIG_PATH, config_name="deploy", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from wcrl.cli import one_line_errors
    from wcrl.validation import validate

    with one_line_errors():
        validate("deploy", cfg)
        node = DeployNode(cfg.deploy)
    node.spin()


if __name__ == "__main__":
    from wcrl.cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
