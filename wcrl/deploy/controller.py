"""The deployment controller: sensor processing, watchdog, e-stop, policy, safety, limits (no ROS).

:class:`DeploymentController` is everything the ROS node (:mod:`wcrl.deploy.node`) does between its
subscriptions and its ``cmd_vel`` publisher, in plain Python, so it is tested without ROS::

    update_sonar(i, range_m, stamp)   one SRF08 reading -> median filter over the last N (3-5)
    update_odom(v, w, stamp, pose)    odometry twist (the observation's v, w) and pose (recorded)
    update_user(v, w, stamp)          the user's command, normalised to [-1, 1] (update_joy / update_twist map it)
    set_estop(flag, stamp), reset_estop()
    step(now) -> (v [m/s], w [rad/s], reason)

``step`` returns the zero command, with the reason, whenever any of these holds (checked in this
order): ``now`` is not a finite number; the e-stop is latched; a sensor or message is faulty (NaN,
negative or out-of-range range, NaN or malformed odometry / user input, a user command or Joy axis
outside [-1, 1] in every mode, a non-finite stamp: the fault clears with the next valid message of
that input); an input was never received, is older than ``stale_after_s`` (the watchdog, default two
control periods) or stamped more than ``future_tolerance_s`` after ``now`` (a far-future stamp, or a
clock behind the stamps, can never make an input count as fresh); the policy's action is not finite;
the Sec. 3.5.2 safety filter (optional) stops the command. Every setting is checked when the config is
made (:class:`ControllerConfig`: finite, positive, windows and ranges sane) and the limits against the
robot's when the controller is made (``max_linear_speed`` / ``max_reverse_speed`` <= v_max,
``max_angular_speed`` <= w_max). Otherwise the command is the assistive policy's action (``assist=True``) or the user's own
command (``assist=False``, the no-assistance condition of a trial), scaled by the robot's maximum
speeds as in training, and always clipped to the configured limits. ``reason`` is ``"ok"`` for a
normal command.

The observation is assembled exactly as in training: the checkpoint's ``task.observation`` entries
through the same :class:`wcrl.envs.transforms.ObservationAssembler` (same normalisation), from the
median-filtered sonars, the odometry (v, w), the user's command and its risk computed by the same
:class:`wcrl.envs.risk.Risk` (the checkpoint's ``task.risk``, the chair's sonar layout).
``sensors.history > 1`` stacks the last observations as TorchRL's ``CatFrames`` does (the first
observation repeated at start).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import torch

__all__ = ["ControllerConfig", "DeploymentController", "MedianFilter", "load_deployment", "OK"]

OK = "ok"
_KNOWN_KEYS = ("sonar", "velocity", "user_action", "risk")


class MedianFilter:
    """Median of the last ``window`` readings of each of ``n`` sensors (robot-side sonar filtering)."""

    def __init__(self, n: int, window: int = 3):
        if window < 1:
            raise ValueError(f"median window must be >= 1, got {window}")
        self.n, self.window = int(n), int(window)
        self._buf = [deque(maxlen=self.window) for _ in range(self.n)]

    def add(self, i: int, value: float) -> None:
        self._buf[i].append(float(value))

    def ready(self, i: int) -> bool:
        return len(self._buf[i]) > 0

    def value(self, i: int) -> float:
        return float(np.median(self._buf[i]))

    def values(self) -> np.ndarray:
        return np.array([self.value(i) for i in range(self.n)], dtype=np.float32)

    def clear(self) -> None:
        for b in self._buf:
            b.clear()


@dataclass
class ControllerConfig:
    """The controller's settings (``conf/deploy/*.yaml``: ``limits``, ``watchdog``, ``sonar``, ``joy``, ``safety``).

    Validated when made (:meth:`validate`): a NaN / inf / negative / zero value that would switch the
    watchdog or a limit off raises ``ValueError`` naming the setting."""

    control_period_s: float = 0.05
    stale_after_s: float | None = None  # None: 2 control periods
    future_tolerance_s: float = 0.05  # a stamp this far after `now` is still accepted (clock jitter); beyond: fault
    median_window: int = 3
    n_sonars: int = 11
    sonar_min_range: float = 0.0  # readings below it (finite, >= 0) are clamped to it: a very close echo
    sonar_max_range: float = 3.0
    sonar_range_tolerance: float = 0.05  # readings in (max, max + tol] are clamped to max; beyond: fault
    inf_is_max_range: bool = True  # REP 117: +inf = no echo in range -> max_range
    max_linear_speed: float = 0.67  # m/s forward
    max_reverse_speed: float = 0.3  # m/s backward (a number >= 0)
    max_angular_speed: float = 1.3  # rad/s
    max_user_command_norm: float = 1.0  # |user command| components above this (plus 1e-3) are malformed
    safety: bool = False
    safety_range: float = 0.25
    assist: bool = True
    # the chair has no rear-facing sonar: an assistive action that reverses while the user drives forward
    # (or stands) is executed only when the user's own command is unsafe (the Sec. 3.5.2 test on the
    # sonars); otherwise the user's command is (see DeploymentController.guard_reverse)
    reverse_guard: bool = True

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """``ValueError("controller.<name>: <what is allowed>, got <value>")`` for the first bad setting."""
        def bad(name: str, allowed: str):
            raise ValueError(f"controller.{name}: must be {allowed}, got {getattr(self, name)!r}")

        def num(name: str, lo: float, hi: float, lo_open: bool = True, optional: bool = False) -> None:
            v = getattr(self, name)
            if v is None and optional:
                return
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo) and v <= hi
            if not ok:
                bad(name, f"a finite number in {'(' if lo_open else '['}{lo:g}, {hi:g}]" + (" or null" if optional else ""))

        num("control_period_s", 0.0, 10.0)
        num("stale_after_s", 0.0, 60.0, optional=True)
        num("future_tolerance_s", 0.0, 1.0, lo_open=False)
        for name, lo, hi in (("median_window", 1, 15), ("n_sonars", 1, 64)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                bad(name, f"an integer in [{lo}, {hi}]")
        num("sonar_min_range", 0.0, 100.0, lo_open=False)
        num("sonar_max_range", 0.0, 100.0)
        if self.sonar_max_range <= self.sonar_min_range:
            bad("sonar_max_range", f"greater than sonar_min_range={self.sonar_min_range}")
        num("sonar_range_tolerance", 0.0, 10.0, lo_open=False)
        num("max_linear_speed", 0.0, 10.0)
        num("max_reverse_speed", 0.0, 10.0, lo_open=False)
        num("max_angular_speed", 0.0, 20.0)
        num("max_user_command_norm", 0.0, 1.0)
        num("safety_range", 0.0, 10.0)
        for name in ("inf_is_max_range", "safety", "assist", "reverse_guard"):
            if not isinstance(getattr(self, name), bool):
                bad(name, "true or false")

    @property
    def stale_s(self) -> float:
        return 2.0 * self.control_period_s if self.stale_after_s is None else float(self.stale_after_s)

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> "ControllerConfig":
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown controller setting(s) {unknown}; known: {sorted(names)}")
        return cls(**dict(d))


def _bad_stamp(stamp, name: str) -> str | None:
    """The fault of a message stamp that is not a finite number (a NaN / inf stamp is never fresh)."""
    try:
        t = float(stamp)
    except (TypeError, ValueError):
        return f"malformed {name} stamp {stamp!r}"
    return None if math.isfinite(t) else f"non-finite {name} stamp {t!r}"


class _Input:
    __slots__ = ("stamp", "fault")

    def __init__(self):
        self.stamp: float | None = None
        self.fault: str | None = None


class DeploymentController:
    """See the module docstring.

    Args:
        policy: observation (numpy [n], in [0, 1]) -> action (numpy [2], normalised), or None
            (user passthrough only).
        entries: the observation entries (the checkpoint's ``task.observation``, resolved).
        layout: the sonar layout (an object with ``mounts`` [n, 3]: x, y, yaw in radians; a
            ``RayLayout``), for the risk and the safety filter.
        v_max, w_max: the action scaling of training (``robot.max_linear_speed`` / ``max_angular_speed``).
        cfg: :class:`ControllerConfig`.
        risk: ``task.risk`` of the checkpoint (``min_safety_range``, ``reverse``, ``enabled``).
        history: ``sensors.history`` of the checkpoint.
    """

    def __init__(self, policy: Callable[[np.ndarray], np.ndarray] | None, entries: Sequence[Mapping], layout,
                 v_max: float, w_max: float, cfg: ControllerConfig | None = None, risk: Mapping | None = None,
                 history: int = 1):
        from wcrl.envs.risk import Risk
        from wcrl.envs.transforms import ObservationAssembler

        self.cfg = cfg or ControllerConfig()
        self.cfg.validate()  # also after a caller changed a field
        self.policy = policy
        self.v_max, self.w_max = float(v_max), float(w_max)
        if not (math.isfinite(self.v_max) and self.v_max > 0 and math.isfinite(self.w_max) and self.w_max > 0):
            raise ValueError(f"the robot's v_max / w_max must be finite and > 0, got {v_max!r}, {w_max!r}")
        c = self.cfg
        for name, limit, robot in (("max_linear_speed", c.max_linear_speed, self.v_max), ("max_reverse_speed", c.max_reverse_speed, self.v_max),
                                   ("max_angular_speed", c.max_angular_speed, self.w_max)):
            if limit > robot + 1e-9:
                raise ValueError(f"controller.{name}: must be at most the robot's {robot:g} (the policy's action scaling), got {limit!r}")
        mounts = np.asarray(layout.mounts, dtype=np.float64).reshape(-1, 3)
        if len(mounts) != self.cfg.n_sonars:
            raise ValueError(f"the sonar layout has {len(mounts)} sensors, the deployment config n_sonars={self.cfg.n_sonars}")
        self.layout = layout
        self.filter = MedianFilter(self.cfg.n_sonars, self.cfg.median_window)
        self.sonars = [_Input() for _ in range(self.cfg.n_sonars)]
        self.odom, self.user = _Input(), _Input()
        self.velocity = np.zeros(2, dtype=np.float32)
        self.pose = np.zeros(3, dtype=np.float32)
        self.user_action = np.zeros(2, dtype=np.float32)
        self.estop_latched = False
        self.history = int(history)
        self._frames: deque = deque(maxlen=max(1, self.history))
        # observation: the training code's assembler, built on the keys the robot provides
        from torchrl.data import Composite, Unbounded

        entries = [dict(e) for e in entries]
        missing = sorted({e["key"] for e in entries} - set(_KNOWN_KEYS))
        if missing:
            raise ValueError(f"observation key(s) {missing} are not available on the robot (deployment provides {list(_KNOWN_KEYS)}): "
                             "deploy a shared-control model (task=shared_control)")
        self.assembler = ObservationAssembler(entries)
        sizes = {"sonar": self.cfg.n_sonars, "velocity": 2, "user_action": 2, "risk": 2}
        self.assembler._build(Composite({k: Unbounded(shape=(n,)) for k, n in sizes.items()}))
        from wcrl.envs.shared_control import risk_options

        kw = risk_options({"risk": dict(risk or {})})  # the training env's reading of task.risk
        self.risk = None if kw is None else Risk(layout, v_max=self.v_max, w_max=self.w_max, **kw)
        from wcrl.safety import SafetyFilter

        self.safety = None
        if self.cfg.safety:
            self.safety = SafetyFilter(layout, self.v_max, self.w_max, float(self.cfg.safety_range))
        # the reverse guard's test of the user's command (the same Sec. 3.5.2 rule, always built)
        self._user_check = SafetyFilter(layout, self.v_max, self.w_max, float(self.cfg.safety_range))
        self.last_observation: np.ndarray | None = None
        self.last_action: np.ndarray | None = None  # normalised, before the reverse guard, safety and limits
        self.last_guard: str | None = None  # what the reverse guard did at the last step (None: nothing)
        self.guard_count = 0
        self.last_risk = np.zeros(2, dtype=np.float32)

    # ------------------------------------------------------------------ inputs
    def update_sonar(self, i: int, range_m, stamp: float) -> str | None:
        """One reading of sonar ``i``; returns the fault reason when rejected (None when accepted)."""
        c = self.cfg
        if not (isinstance(i, (int, np.integer)) and 0 <= int(i) < c.n_sonars):
            return f"sonar index {i!r} out of range 0..{c.n_sonars - 1}"
        s = self.sonars[int(i)]
        try:
            r = float(range_m)
        except (TypeError, ValueError):
            s.fault = f"malformed sonar[{i}] reading {range_m!r}"
            return s.fault
        if math.isnan(r):
            s.fault = f"NaN sonar[{i}] reading"
        elif r < 0:
            s.fault = f"negative sonar[{i}] reading {r:.3f} m"
        elif math.isinf(r):
            s.fault = None if c.inf_is_max_range else f"infinite sonar[{i}] reading"
            r = c.sonar_max_range
        elif r > c.sonar_max_range + c.sonar_range_tolerance:
            s.fault = f"out-of-range sonar[{i}] reading {r:.3f} m > {c.sonar_max_range:.2f} m"
        else:
            s.fault = None
        if s.fault is None:
            s.fault = _bad_stamp(stamp, f"sonar[{i}]")
        if s.fault is not None:
            return s.fault
        self.filter.add(int(i), min(max(r, c.sonar_min_range), c.sonar_max_range))
        s.stamp = float(stamp)
        return None

    def update_odom(self, v, w, stamp: float, pose: Sequence[float] | None = None) -> str | None:
        """Odometry twist (m/s, rad/s) and optionally the pose (x, y, yaw)."""
        o = self.odom
        try:
            vals = [float(v), float(w)] + ([float(p) for p in pose] if pose is not None else [])
        except (TypeError, ValueError):
            o.fault = "malformed odometry message"
            return o.fault
        if pose is not None and len(vals) != 5:
            o.fault = f"malformed odometry pose {pose!r}"
            return o.fault
        if not all(math.isfinite(x) for x in vals):
            o.fault = "NaN/inf in odometry"
            return o.fault
        o.fault = _bad_stamp(stamp, "odometry")
        if o.fault is not None:
            return o.fault
        self.velocity = np.array(vals[:2], dtype=np.float32)
        if pose is not None:
            self.pose = np.array(vals[2:], dtype=np.float32)
        o.stamp = float(stamp)
        return None

    def update_user(self, v, w, stamp: float) -> str | None:
        """The user's command, normalised (v / v_max, w / w_max) in [-1, 1]."""
        u = self.user
        try:
            a = [float(v), float(w)]
        except (TypeError, ValueError):
            u.fault = "malformed user command"
            return u.fault
        if not all(math.isfinite(x) for x in a):
            u.fault = "NaN/inf in the user command"
            return u.fault
        if max(abs(a[0]), abs(a[1])) > self.cfg.max_user_command_norm + 1e-3:
            u.fault = f"user command {a} outside [-{self.cfg.max_user_command_norm}, {self.cfg.max_user_command_norm}]"
            return u.fault
        u.fault = _bad_stamp(stamp, "user input")
        if u.fault is not None:
            return u.fault
        self.user_action = np.clip(np.array(a, dtype=np.float32), -1.0, 1.0)
        u.stamp = float(stamp)
        return None

    def update_twist(self, v, w, stamp: float) -> str | None:
        """A user command as a Twist (m/s, rad/s): normalised by the training scaling."""
        try:
            return self.update_user(float(v) / self.v_max, float(w) / self.w_max, stamp)
        except (TypeError, ValueError):
            self.user.fault = "malformed user Twist"
            return self.user.fault

    def update_joy(self, axes: Sequence[float], buttons: Sequence[int], stamp: float, axis_linear: int = 1,
                   axis_angular: int = 0, scale_linear: float = 1.0, scale_angular: float = 1.0, deadzone: float = 0.05,
                   deadman_button: int | None = None) -> str | None:
        """A ``sensor_msgs/Joy``: the two axes (scaled, dead zone), zero unless the deadman is held (if any)."""
        try:
            ax_v, ax_w = float(axes[int(axis_linear)]), float(axes[int(axis_angular)])
            held = True if deadman_button is None else bool(buttons[int(deadman_button)])
        except (IndexError, TypeError, ValueError):
            self.user.fault = f"malformed Joy message ({len(axes) if hasattr(axes, '__len__') else '?'} axes, " \
                              f"{len(buttons) if hasattr(buttons, '__len__') else '?'} buttons)"
            return self.user.fault
        if not (math.isfinite(ax_v) and math.isfinite(ax_w)):
            self.user.fault = "NaN/inf in the Joy axes"
            return self.user.fault
        if max(abs(ax_v), abs(ax_w)) > 1.0 + 1e-3:  # sensor_msgs/Joy axes are in [-1, 1]: never clipped to full speed
            self.user.fault = f"Joy axes {[ax_v, ax_w]} outside [-1, 1]"
            return self.user.fault
        v, w = ax_v * scale_linear, ax_w * scale_angular
        v = 0.0 if abs(v) < deadzone else v
        w = 0.0 if abs(w) < deadzone else w
        if not held:
            v = w = 0.0
        return self.update_user(float(np.clip(v, -1, 1)), float(np.clip(w, -1, 1)), stamp)

    def set_estop(self, flag: bool, stamp: float | None = None) -> None:
        """E-stop message: True latches the zero command until :meth:`reset_estop` (False does not release it)."""
        if bool(flag):
            self.estop_latched = True

    def reset_estop(self) -> None:
        self.estop_latched = False

    # ------------------------------------------------------------------ control
    def filtered_sonar(self) -> np.ndarray:
        return self.filter.values()

    def observation(self) -> np.ndarray:
        """The policy's observation from the current (filtered) inputs, as ObservationAssembler makes it."""
        from tensordict import TensorDict

        sonar = torch.from_numpy(self.filtered_sonar())
        user = torch.from_numpy(self.user_action.copy())
        risk = self.risk.compute(sonar, user) if self.risk is not None else torch.zeros(2)
        self.last_risk = risk.numpy().astype(np.float32)
        td = TensorDict({"sonar": sonar, "velocity": torch.from_numpy(self.velocity.copy()), "user_action": user,
                         "risk": risk.to(torch.float32)}, batch_size=[])
        obs = self.assembler._assemble(td).numpy()
        if self.history > 1:
            if not self._frames:
                self._frames.extend([obs] * self.history)
            else:
                self._frames.append(obs)
            obs = np.concatenate(list(self._frames))
        return obs

    def _check_inputs(self, now: float) -> str | None:
        stale, ahead = self.cfg.stale_s, self.cfg.future_tolerance_s
        named = [(f"sonar[{i}]", s) for i, s in enumerate(self.sonars)] + [("odometry", self.odom), ("user input", self.user)]
        for name, inp in named:
            if inp.fault is not None:
                return inp.fault
        for name, inp in named:
            if inp.stamp is None:
                return f"no {name} received yet"
        for name, inp in named:  # a future stamp, or a clock behind the stamps: never fresh
            age = now - inp.stamp
            if not math.isfinite(age) or age < -ahead:
                return f"{name} stamp {-age:.3f} s after the controller clock (> {ahead:.3f} s): clock fault"
        for name, inp in named:
            age = now - inp.stamp
            if age > stale:
                return f"stale {name}: {age:.3f} s > {stale:.3f} s"
        return None

    def limit(self, v: float, w: float) -> tuple[float, float]:
        c = self.cfg  # validated: finite, max_reverse_speed >= 0, the others > 0
        v = min(max(float(v), -c.max_reverse_speed), c.max_linear_speed)
        w = min(max(float(w), -c.max_angular_speed), c.max_angular_speed)
        return v, w

    def step(self, now: float) -> tuple[float, float, str]:
        """The command (v [m/s], w [rad/s], reason) at time ``now`` (same clock as the stamps)."""
        self.last_action = None
        try:
            now = float(now)
        except (TypeError, ValueError):
            return 0.0, 0.0, f"invalid controller clock {now!r}"
        if not math.isfinite(now):
            return 0.0, 0.0, f"non-finite controller clock {now!r}"
        if self.estop_latched:
            return 0.0, 0.0, "e-stop latched (reset required)"
        bad = self._check_inputs(now)
        if bad is not None:
            return 0.0, 0.0, bad
        try:
            obs = self.observation()
        except ValueError as exc:  # NaN that slipped through: never a motion
            return 0.0, 0.0, f"invalid observation: {exc}"
        self.last_observation = obs
        if self.cfg.assist and self.policy is not None:
            with torch.no_grad():
                a = np.asarray(self.policy(obs), dtype=np.float64).reshape(-1)
        else:
            a = self.user_action.astype(np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            return 0.0, 0.0, f"invalid policy action {a.tolist()}"
        a = np.clip(a, -1.0, 1.0)
        self.last_action = a.astype(np.float32)
        self.last_guard = None
        if self.cfg.assist and self.policy is not None and self.cfg.reverse_guard:
            a = self.guard_reverse(a)
        reason = OK
        if self.safety is not None:
            from tensordict import TensorDict

            td = TensorDict({"sonar": torch.from_numpy(self.filtered_sonar()), "action": torch.tensor(a, dtype=torch.float32)}, batch_size=[])
            td = self.safety(td)
            if bool(td["safety_stop"].item()):
                return 0.0, 0.0, "safety stop (Sec. 3.5.2): moving toward an obstacle below the safety range"
        v, w = self.limit(a[0] * self.v_max, a[1] * self.w_max)
        return v, w, reason


    def guard_reverse(self, a: np.ndarray) -> np.ndarray:
        """The assistive action ``a`` (normalised), or the user's command instead when ``a`` reverses
        while the user drives forward or stands and the user's command is safe.

        Why: no sonar faces backward (the rear-most pair looks sideways), so a reversing chair is blind
        behind. The shipped real-chair model (policies/uc_sac_laggy_dr, trained in the open arena only)
        reverses in a 1.5 m corridor: the +-30 / +-60 deg front sonars see the corridor walls at 0.77 /
        0.49 m, which in the arena meant an obstacle ahead, so with the joystick held forward it backed
        into the wall behind the start of corridor A. Reversing against the user stays allowed when the
        user's command is itself unsafe (it closes in on a reading below the safety range)."""
        u = self.user_action.astype(np.float64)
        if not (a[0] < -1e-3 and u[0] > -1e-3):
            return a
        sonar = torch.from_numpy(self.filtered_sonar())
        if bool(self._user_check.unsafe(torch.tensor(u, dtype=torch.float32), sonar).item()):
            self.last_guard = "assistive reverse allowed: the user's command is unsafe"
            return a
        self.last_guard = "assistive reverse refused (no rear sensing): the user's command"
        self.guard_count += 1
        return u


# ---------------------------------------------------------------------- loading
def _policy_callable(module) -> Callable[[np.ndarray], np.ndarray]:
    def run(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return module(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
    return run


def load_deployment(checkpoint: str | Path, cfg: ControllerConfig | None = None, exported: str | Path | None = None
                    ) -> tuple[DeploymentController, dict]:
    """A controller for a trained shared-control checkpoint (``wcrl.train`` format).

    The observation entries (``task.observation``), risk settings, sonar layout, history and
    action scaling come from the checkpoint's config; the policy is its deterministic actor
    (:func:`wcrl.export.load_for_export`) or, with ``exported``, a TorchScript (``.ts``/``.pt``) or
    ONNX (``.onnx``) export of it. Returns (controller, info)."""
    from omegaconf import OmegaConf

    from wcrl.export import OnnxPolicy, load_for_export

    mod, env, _, pcfg = load_for_export(checkpoint)
    try:
        base = env.base_env
        layout = base.sim.layouts.get("sonar")
        if layout is None:
            raise ValueError(f"checkpoint {checkpoint} has no sonar sensors: deployment needs the 11 sonars")
        layout = SimpleNamespace(mounts=np.array(layout.mounts, dtype=np.float64))
        period = float(base.sim.physics.control_period)
    finally:
        env.close()
    entries = OmegaConf.select(pcfg, "task.observation")
    if entries is None:
        raise ValueError(f"checkpoint {checkpoint} is not a shared-control model (no task.observation)")
    entries = OmegaConf.to_container(entries, resolve=True)
    risk = OmegaConf.to_container(OmegaConf.select(pcfg, "task.risk") or OmegaConf.create({}), resolve=True)
    history = int(OmegaConf.select(pcfg, "sensors.history", default=1) or 1)
    robot = pcfg.robot
    if exported is not None:
        exported = Path(exported)
        if exported.suffix == ".onnx":
            policy = OnnxPolicy(exported)
        else:
            policy = _policy_callable(torch.jit.load(str(exported)))
    else:
        policy = _policy_callable(mod)
    ctl = DeploymentController(policy, entries, layout, float(robot.max_linear_speed), float(robot.max_angular_speed),
                               cfg, risk, history)
    info = {"algo": str(pcfg.algo.name), "entries": entries, "risk": risk, "history": history, "training_control_period_s": period,
            "max_linear_speed": float(robot.max_linear_speed), "max_angular_speed": float(robot.max_angular_speed),
            "obs_dim": int(ctl.assembler.size) * history}
    return ctl, info
