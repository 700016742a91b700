"""Human teleoperation of the simulated chair: keyboard, joystick or head camera -> normalised (v, w).

    python -m wcrl.interfaces.teleop                                  # wst_train sc1, keyboard
    python -m wcrl.interfaces.teleop --scenario sc2 --input joystick world=wst_unseen
    python -m wcrl.interfaces.teleop --assist dlaff_sonar             # feel the DLAFF assistance
    python -m wcrl.interfaces.teleop --assist uc_sac_laggy_footprint            # the learned assistance (or a checkpoint path)
    python -m wcrl.interfaces.teleop --input head --camera 0 --assist uc_sac_laggy_dr world=real_circuit
    python -m wcrl.interfaces.teleop --study joystick --participant 3 --run 0   # blind trial run (Sec. 4.6.3)
    SDL_VIDEODRIVER=dummy python -m wcrl.interfaces.teleop --script keys.json   # scripted, headless
    SDL_VIDEODRIVER=dummy python -m wcrl.interfaces.teleop --input head --video head.avi --assist uc_sac_laggy_footprint

Every option is also a Hydra override of ``conf/teleop.yaml`` (``assist=...``, ``input=head``,
``study=head``, ``trial.participant=3``, ``world=real_circuit``, ``teleop.forward=0.5``, ...).

A person drives the chair at 20 Hz (one env step per frame, the control period) with a live
top-down view; the episode is recorded in the evaluation's format (``eval_summary.*`` and
``eval_episodes.csv`` as :mod:`wcrl.evaluate` writes them, so a human run drops into the tables),
plus ``teleop_steps.csv`` (time, keys, the user's command, the command sent, pose, velocity,
clearance, crash, subgoal) and ``trajectories.png``.

Input sources (all give the set of held keys, or the stick's axes, once per frame):

- :class:`KeyEventSource`: key down / up events injected by code (tests; a GUI-less host);
  :class:`ScriptedKeySource`: a schedule of ``(step, "down" | "up", key)`` events;
- :class:`PygameKeySource`: the keyboard through pygame / SDL; :class:`PygameJoystickSource`: a
  joystick or gamepad (axis 1 forward/back, inverted; axis 0 left/right, inverted; configurable);
  :class:`ScriptedStickSource`: recorded stick axes ``(step, v, w)``; :func:`load_script` reads a
  recorded key or stick schedule (``--script``; every run writes its own as ``inputs.json``, so a
  run replays);
- :class:`HeadCameraDriver`: the head camera (a webcam or a recorded video) through
  :mod:`wcrl.interfaces.camera` (MTCNN nose tip) and :mod:`wcrl.interfaces.head_control` (Sec. 5.3.2),
  with its Fig. 5.3 overlay drawn beside the top-down view.

Keys: up / w forward, down / s reverse, left / a turn left, right / d turn right (combinable),
space stop (held: stop whatever else is held), escape / q quit.

:class:`TeleopDriver` turns the input into the env's action with the same interface as the other
drivers (``reset()``, ``act(pose, front_ranges=None) -> (v, w)`` in [-1, 1]):

- keyboard: held keys give a target (``forward``, ``reverse``, ``turn``); the command ramps
  toward it at ``ramp_up`` per second (normalised units) and toward a smaller target at
  ``ramp_down`` per second;
- *deadman*: no key held (or the window losing focus, or the joystick inside its dead zone, or
  its deadman button released, or the device unplugged) -> command (0, 0) at once (``deadman_stop``);
  the chair's controller then brakes within its acceleration limits. Space stops likewise.

``assist``: the command can pass through a shared-control module before the env (``--assist
dlaff_sonar`` / ``dlaff_lidar``, the DLAFF baseline; any ``callable(user_action, td) -> action``
from code), so a person feels the assistance in simulation. ``--assist <checkpoint>`` (or a
``policies/manifest.yaml`` name: ``uc_sac_laggy_footprint``, ``uc_sac_laggy_dr``, ...) puts a learned
assistive model there: the chair is then the shared-control env of the model's training config with
the person's command in the simulated user's place (:mod:`wcrl.interfaces.assisted`), so the model
sees its training observation (sonars, odometry v and w, the person's command as ``user_action``, its
risk; the prior as in training). The view shows the person's command (orange) and the command sent
(blue).

Trial mode (``--participant N --run K``; the protocol from ``--study joystick|head``,
``conf/study/*.yaml``): the run's condition is ``wcrl.deploy.trial.assistance_order(N, runs)[K]``
(odd participants start assisted), the model is loaded in both conditions and the unassisted one
executes the person's command (the same env, so nothing differs but the assistance); the view and
the console never show the condition or the command sent. The world is the study's (real_circuit)
unless ``world=`` is given. A collision does not end a run (as on the real chair): it ends at the
finish, on escape / q or after ``max_time_s``. Each run is recorded by
:func:`wcrl.deploy.trial.record_sim_run` into ``<out_dir>/runs/pNNN_runK.{json,csv}`` with the trial
tables (the input that ``python -m wcrl.study --runs <out_dir>`` turns into the study's tables), and
the run's key / stick input as ``<out_dir>/inputs/pNNN_runK.json`` (replay: ``--script``).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..options import dataclass_from_mapping

__all__ = [
    "KEYMAP", "TeleopConfig", "KeyEventSource", "ScriptedKeySource", "ScriptedStickSource", "load_script",
    "PygameKeySource", "PygameJoystickSource", "TeleopDriver", "HeadCameraDriver", "TopDownView", "run_teleop",
    "write_teleop", "write_inputs", "grab_window", "main",
]

#: key name -> role
KEYMAP = {
    "up": "forward", "w": "forward", "down": "reverse", "s": "reverse",
    "left": "left", "a": "left", "right": "right", "d": "right",
    "space": "stop", "escape": "quit", "q": "quit",
}


@dataclass
class TeleopConfig:
    """Teleoperation settings (normalised units: 1 = the chair's max speed)."""

    rate_hz: float = 20.0  #: frames (env steps) per second of the live loop; the control period is 0.05 s
    forward: float = 0.7  #: v while forward is held
    reverse: float = 0.3  #: |v| while reverse is held
    turn: float = 0.6  #: |w| while a turn key is held
    ramp_up: float = 2.0  #: per second, toward a larger target (0 -> forward in 0.35 s)
    ramp_down: float = 4.0  #: per second, toward a smaller nonzero target
    deadman_stop: bool = True  #: no input -> (0, 0) at once (else ramp down)
    joystick_deadzone: float = 0.12  #: stick deflection below this is zero
    joystick_axis_v: int = 1  #: pygame axis for v (pushed forward = negative on most pads)
    joystick_axis_w: int = 0  #: pygame axis for w (left = negative)
    joystick_invert_v: bool = True
    joystick_invert_w: bool = True
    deadman_button: int | None = None  #: joystick button that must be held to move (None: none)

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any] | None) -> "TeleopConfig":
        out = dataclass_from_mapping(cls, dict(cfg or {}), "teleop")
        out.validate()
        return out

    def validate(self) -> None:
        for name in ("rate_hz", "ramp_up", "ramp_down"):
            if not getattr(self, name) > 0:
                raise ValueError(f"teleop.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("forward", "reverse", "turn"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"teleop.{name} is normalised: must lie in [0, 1], got {getattr(self, name)!r}")
        if not 0 <= self.joystick_deadzone < 1:
            raise ValueError(f"teleop.joystick_deadzone must lie in [0, 1), got {self.joystick_deadzone}")


# ---------------------------------------------------------------------------------------------
# input sources: poll() -> {"keys": set of held key names} or {"axes": (v, w)}, and a quit flag


class KeyEventSource:
    """Held-key state from injected events (headless): ``press("up")``, ``release("up")``,
    ``release_all()``, ``request_quit()``."""

    kind = "keyboard"

    def __init__(self):
        self.held: set[str] = set()
        self.quit = False

    def press(self, key: str) -> None:
        key = key.lower()
        if key not in KEYMAP:
            raise ValueError(f"unknown key {key!r}; known: {sorted(KEYMAP)}")
        if KEYMAP[key] == "quit":
            self.quit = True
        self.held.add(key)

    def release(self, key: str) -> None:
        self.held.discard(key.lower())

    def release_all(self) -> None:
        self.held.clear()

    def request_quit(self) -> None:
        self.quit = True

    def poll(self, step: int | None = None) -> dict:
        return {"keys": set(self.held), "quit": self.quit}

    def close(self) -> None:
        pass


class ScriptedKeySource(KeyEventSource):
    """Key events on a schedule: ``events`` = ``[(step, "down" | "up", key), ...]``; at poll(step)
    every event scheduled at or before ``step`` is applied (in order). After ``end_step`` (default:
    the last event's step + 1) the source asks to quit."""

    def __init__(self, events: Iterable[Sequence], end_step: int | None = None):
        super().__init__()
        evs = []
        for e in events:
            if len(e) != 3 or e[1] not in ("down", "up"):
                raise ValueError(f"scripted key event must be (step, 'down' | 'up', key), got {e!r}")
            key = str(e[2]).lower()
            if key not in KEYMAP:
                raise ValueError(f"unknown key {key!r} in scripted event {e!r}; known: {sorted(KEYMAP)}")
            evs.append((int(e[0]), e[1], key))
        self.events = sorted(evs, key=lambda e: e[0])
        self.end_step = end_step if end_step is not None else (self.events[-1][0] + 1 if self.events else 0)
        self._next = 0

    @classmethod
    def from_file(cls, path: str | Path) -> "ScriptedKeySource":
        """JSON ``{"events": [[step, "down", "up"], ...], "end_step": N}`` or a bare event list."""
        import json

        data = json.loads(Path(path).read_text())
        if isinstance(data, dict):
            return cls(data.get("events", []), data.get("end_step"))
        return cls(data)

    def poll(self, step: int | None = None) -> dict:
        step = int(step or 0)
        while self._next < len(self.events) and self.events[self._next][0] <= step:
            s, kind, key = self.events[self._next]
            self.press(key) if kind == "down" else self.release(key)
            self._next += 1
        if step >= self.end_step:
            self.quit = True
        return super().poll(step)


class ScriptedStickSource:
    """Recorded stick axes: ``axes`` = ``[(step, v, w), ...]`` (each held until the next); after
    ``end_step`` (default: the last entry's step + 1) the source asks to quit. ``v``, ``w`` are the
    stick's deflections after inversion (forward and left positive, in [-1, 1]), as
    :class:`PygameJoystickSource` returns them."""

    kind = "joystick"

    def __init__(self, axes: Iterable[Sequence], end_step: int | None = None):
        ev = []
        for e in axes:
            if len(e) != 3:
                raise ValueError(f"scripted stick entry must be (step, v, w), got {e!r}")
            v, w = float(e[1]), float(e[2])
            if not (math.isfinite(v) and math.isfinite(w) and abs(v) <= 1 and abs(w) <= 1):
                raise ValueError(f"scripted stick axes must be finite and in [-1, 1], got {e!r}")
            ev.append((int(e[0]), v, w))
        self.axes = sorted(ev, key=lambda e: e[0])
        self.end_step = end_step if end_step is not None else (self.axes[-1][0] + 1 if self.axes else 0)
        self.quit = False
        self._next, self._cur = 0, (0.0, 0.0)

    def poll(self, step: int | None = None) -> dict:
        step = int(step or 0)
        while self._next < len(self.axes) and self.axes[self._next][0] <= step:
            self._cur = self.axes[self._next][1:]
            self._next += 1
        if step >= self.end_step:
            self.quit = True
        return {"axes": self._cur, "quit": self.quit, "keys": set()}

    def close(self) -> None:
        pass


def load_script(path: str | Path):
    """A recorded input: JSON ``{"events": [[step, "down" | "up", key], ...], "end_step": N}`` (keys,
    or a bare event list) -> :class:`ScriptedKeySource`; ``{"axes": [[step, v, w], ...], "end_step": N}``
    (a stick) -> :class:`ScriptedStickSource`."""
    import json

    data = json.loads(Path(path).read_text())
    if isinstance(data, dict) and "axes" in data:
        return ScriptedStickSource(data["axes"], data.get("end_step"))
    return ScriptedKeySource.from_file(path)


def write_inputs(history: Sequence[tuple], path: str | Path, kind: str) -> Path:
    """The input of a run as a replayable schedule (:func:`load_script`): the held keys' changes
    (keyboard) or the stick's axes where they changed (joystick), from ``history`` = the driver's
    ``(step, keys, axes, quit)`` per poll (:attr:`TeleopDriver.history`); the schedule ends where
    the input asked to quit (or after the last poll)."""
    import json

    out, prev_keys, prev_axes, end = [], set(), None, 0
    for k, keys, axes, quit in history:
        end = int(k) if quit else int(k) + 1
        if quit:
            break
        if kind == "joystick":
            ax = [0.0, 0.0] if axes is None else [float(axes[0]), float(axes[1])]
            if ax != prev_axes:
                out.append([int(k), *ax])
                prev_axes = ax
        else:
            held = set(keys)
            out += [[int(k), "up", key] for key in sorted(prev_keys - held)] + [[int(k), "down", key] for key in sorted(held - prev_keys)]
            prev_keys = held
    data = {"axes": out, "end_step": end} if kind == "joystick" else {"events": out, "end_step": end}
    Path(path).write_text(json.dumps(data))
    return Path(path)


def import_pygame():
    """pygame, imported quietly, or an ImportError that says how to install it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("teleoperation needs pygame: pip install pygame (or pip install -e '.[teleop]')") from exc
    return pygame


_PYGAME_KEYS = {"up": "K_UP", "down": "K_DOWN", "left": "K_LEFT", "right": "K_RIGHT", "w": "K_w", "a": "K_a",
                "s": "K_s", "d": "K_d", "space": "K_SPACE", "escape": "K_ESCAPE", "q": "K_q"}


class PygameKeySource(KeyEventSource):
    """The keyboard through pygame's event queue (needs an initialised display). Losing the window's
    focus releases every key (deadman)."""

    def __init__(self):
        super().__init__()
        self.pg = import_pygame()
        self._codes = {getattr(self.pg, attr): name for name, attr in _PYGAME_KEYS.items()}

    def handle(self, event) -> None:
        pg = self.pg
        if event.type == pg.QUIT:
            self.quit = True
        elif event.type == pg.KEYDOWN and event.key in self._codes:
            self.press(self._codes[event.key])
        elif event.type == pg.KEYUP and event.key in self._codes:
            self.release(self._codes[event.key])
        elif event.type == getattr(pg, "WINDOWFOCUSLOST", None):
            self.release_all()  # deadman: keys released while the window has no focus never arrive

    def poll(self, step: int | None = None) -> dict:
        for event in self.pg.event.get():
            self.handle(event)
        return super().poll(step)


class PygameJoystickSource:
    """A joystick / gamepad through pygame: returns the two axes (dead zone applied) and the
    buttons; an unplugged device or a released deadman button reads as (0, 0)."""

    kind = "joystick"

    def __init__(self, config: TeleopConfig, index: int = 0):
        self.pg = pg = import_pygame()
        self.cfg = config
        pg.joystick.init()
        if pg.joystick.get_count() <= index:
            raise RuntimeError(f"no joystick {index} found ({pg.joystick.get_count()} connected); use --input keyboard")
        self.js = pg.joystick.Joystick(index)
        self.js.init()
        self.quit = False
        self.connected = True
        self.keys = PygameKeySource()  # escape / q / window close still work

    def poll(self, step: int | None = None) -> dict:
        pg, c = self.pg, self.cfg
        for event in pg.event.get():
            if event.type == getattr(pg, "JOYDEVICEREMOVED", -1):
                self.connected = False
            self.keys.handle(event)
        self.quit = self.keys.quit
        if not self.connected:
            return {"axes": (0.0, 0.0), "quit": self.quit, "keys": set(self.keys.held)}
        v = self.js.get_axis(c.joystick_axis_v) * (-1 if c.joystick_invert_v else 1)
        w = self.js.get_axis(c.joystick_axis_w) * (-1 if c.joystick_invert_w else 1)
        if c.deadman_button is not None and not self.js.get_button(c.deadman_button):
            v = w = 0.0
        return {"axes": (v, w), "quit": self.quit, "keys": set(self.keys.held)}

    def close(self) -> None:
        self.js.quit()


# ---------------------------------------------------------------------------------------------
# the driver


def _deadzone(x: float, dz: float) -> float:
    if abs(x) <= dz:
        return 0.0
    return math.copysign((abs(x) - dz) / (1.0 - dz), x)


class TeleopDriver:
    """Input source -> normalised command (v, w) in [-1, 1], one call per frame (``dt`` apart).

    ``act(pose=None, front_ranges=None)`` polls the source and returns the command; ``command`` is
    the last one, ``target`` what the input asks for, ``keys`` the keys held, ``quit`` whether the
    user asked to stop the episode.
    """

    def __init__(self, source, config: TeleopConfig | Mapping | None = None, dt: float = 0.05):
        self.source = source
        self.cfg = config if isinstance(config, TeleopConfig) else TeleopConfig.from_mapping(config)
        self.cfg.validate()
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:
        self.command = np.zeros(2)
        self.target = np.zeros(2)
        self.keys: set[str] = set()
        self.axes: tuple[float, float] | None = None  # the stick's raw deflection (joystick input)
        self.quit = False
        self.step = 0
        self.history: list[tuple] = []  # (step, keys, axes, quit) per poll: write_inputs

    def target_from(self, reading: dict) -> np.ndarray:
        c = self.cfg
        keys = {KEYMAP.get(k) for k in reading.get("keys", set())}
        if "axes" in reading:
            v, w = (_deadzone(float(a), c.joystick_deadzone) for a in reading["axes"])
            t = np.array([v, w], dtype=float).clip(-1.0, 1.0)
        else:
            v = (c.forward if "forward" in keys else 0.0) - (c.reverse if "reverse" in keys else 0.0)
            w = (c.turn if "left" in keys else 0.0) - (c.turn if "right" in keys else 0.0)
            t = np.array([v, w], dtype=float)
        if "stop" in keys:
            t[:] = 0.0
        return t

    def act(self, pose=None, front_ranges=None) -> np.ndarray:
        reading = self.source.poll(self.step)
        self.step += 1
        self.keys = set(reading.get("keys", set()))
        self.axes = tuple(float(a) for a in reading["axes"]) if "axes" in reading else None
        self.quit = bool(reading.get("quit", False))
        self.history.append((self.step - 1, frozenset(self.keys), self.axes, self.quit))
        t = self.target_from(reading)
        self.target = t
        c, cmd = self.cfg, self.command
        if not t.any() and c.deadman_stop:
            cmd[:] = 0.0  # deadman: nothing held -> stop now
        else:
            for i in range(2):
                if t[i] == 0.0 and c.deadman_stop:
                    cmd[i] = 0.0  # that axis released: stop it at once
                    continue
                if cmd[i] * t[i] < 0:  # reversing direction: through zero first, at once
                    cmd[i] = 0.0
                rate = c.ramp_up if abs(t[i]) > abs(cmd[i]) else c.ramp_down
                step = rate * self.dt
                cmd[i] += float(np.clip(t[i] - cmd[i], -step, step))
        return cmd.copy()


class HeadCameraDriver:
    """The head camera as the person's input: frames from a webcam (``source`` an int / digit string)
    or a recorded video, through :class:`wcrl.interfaces.camera.HeadCameraPipeline` (MTCNN nose tip ->
    :class:`wcrl.interfaces.head_control.HeadController`, Sec. 5.3.2) -> the command (v, w) as it is
    (the head controller has its own smoothing and neutral zone: no ramp, no stick dead zone).

    Same interface as :class:`TeleopDriver` (``reset()``, ``act(pose) -> (v, w)``, ``command``,
    ``keys``, ``quit``, ``cfg.rate_hz``). A video is replayed on its own clock: at frame ``k`` of
    the drive (``k * dt`` s after the first command frame) every video frame up to that time goes
    through the pipeline (the moving average sees each frame), the last command holds in between;
    the end of the video ends the drive (``quit``). A live camera gives its newest frame each call.
    ``calibrate_frames`` (then ``extreme_frames`` in continuous mode) calibrate on the first frames
    (Sec. 5.3.2), else ``calibration`` or the default one. ``keys``: an optional key source whose
    escape / q still quits (a window's keyboard). ``record``: write the frames read to this video
    (a live session replays with ``--video``). :meth:`overlay` is the Fig. 5.3 overlay of the last
    frame (RGB), for the view.
    """

    kind = "head"

    def __init__(self, source: int | str, config=None, calibration=None, calibrate_frames: int = 0,
                 extreme_frames: int = 0, detector=None, dt: float = 0.05, keys=None, record: str | Path | None = None,
                 max_frames: int | None = None):
        from .camera import HeadCameraPipeline, _take, read_frames

        self.source = source
        self.live = isinstance(source, int) or (isinstance(source, str) and source.isdigit())
        self.pipe = HeadCameraPipeline(config, calibration, detector)
        self.dt = float(dt)
        self.cfg = TeleopConfig(rate_hz=1.0 / self.dt)
        self.key_source = keys
        self._frames = read_frames(source, max_frames)
        self._writer, self._record = None, record
        if calibrate_frames > 0:
            neutral = [self._write(f) for _, f in _take(self._frames, calibrate_frames)]
            extreme = [self._write(f) for _, f in _take(self._frames, extreme_frames)] if extreme_frames > 0 else None
            self.pipe.calibrate_from(neutral, extreme)
        self._t0: float | None = None
        self._pending: tuple[float, np.ndarray] | None = None
        self._ended = False
        self.frame: np.ndarray | None = None
        self.head = None  # the last HeadStep
        self.frames_used = 0
        self.reset()

    def _write(self, frame):
        if self._record is not None:
            if self._writer is None:
                from .camera import _cv2

                cv2 = _cv2()
                h, w = frame.shape[:2]
                self._writer = cv2.VideoWriter(str(self._record), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (w, h))
            self._writer.write(frame)
        return frame

    def reset(self) -> None:
        self.command = np.zeros(2)
        self.target = self.command
        self.keys: set[str] = set()
        self.axes = None
        self.quit = False
        self.step = 0

    def _next_frame(self):
        if self._pending is not None:
            f, self._pending = self._pending, None
            return f
        try:
            return next(self._frames)
        except StopIteration:
            self._ended = True
            return None

    def act(self, pose=None, front_ranges=None) -> np.ndarray:
        if self.key_source is not None:
            r = self.key_source.poll(self.step)
            self.keys = set(r.get("keys", set()))
            self.quit = bool(r.get("quit", False))
        now = self.step * self.dt
        self.step += 1
        while not self._ended:
            item = self._next_frame()
            if item is None:
                break
            t, frame = item
            if self._t0 is None:
                self._t0 = t
            if not self.live and t - self._t0 > now + 1e-9:
                self._pending = item  # a later frame: keep it for its time
                break
            self._write(frame)
            self.head = self.pipe.step(t, frame)
            self.frame = frame
            self.frames_used += 1
            if self.live:
                break
        if self._ended and self._pending is None:
            self.quit = True
        if self.head is not None:
            self.command = np.array([self.head.command.v, self.head.command.w], dtype=float)
        return self.command.copy()

    def overlay_text(self) -> list[str]:
        """The head command as large text under the overlay: state and regions, v and w."""
        if self.head is None:
            return ["waiting for the camera"]
        c, d = self.head.command, self.head.detection
        if not d.found:
            return ["NO FACE - HALT"]
        return [c.label, f"v {c.v:+.2f}   w {c.w:+.2f}   ({c.mode})"]

    def overlay(self) -> np.ndarray | None:
        """The Fig. 5.3 overlay (:func:`wcrl.interfaces.camera.draw_overlay`) of the last frame, RGB."""
        if self.frame is None:
            return None
        from .camera import draw_overlay

        return np.ascontiguousarray(draw_overlay(self.frame, self.pipe.calibration, self.head)[..., ::-1])

    def close(self) -> None:
        close = getattr(self._frames, "close", None)
        if close is not None:
            close()  # releases the capture (read_frames' finally)
        if self._writer is not None:
            self._writer.release()


# ---------------------------------------------------------------------------------------------
# live top-down view (pygame)


class TopDownView:
    """A pygame window (or surface) showing the world from above, the chair, its trace, the
    scenario's path and subgoals and a status line. ``draw(...)`` once per frame.

    The person's command is drawn as an orange arrow on the chair and the command sent as a blue one
    (the same when nothing assists), both also as numbers in the status line; ``show_sent=False``
    (trial mode: the driver must not see whether the assistance acts) shows the person's command only.
    ``panel_width > 0`` reserves a panel right of the map for ``draw(panel=<RGB image>)``: the head
    camera's Fig. 5.3 overlay.
    """

    USER_COLOUR = (240, 140, 0)
    SENT_COLOUR = (20, 70, 235)
    CHAIR_COLOUR = (95, 105, 125)
    BAR = 24

    def __init__(self, world, scenario=None, robot=None, max_size: int = 820, surface=None, title: str = "wcrl teleop",
                 panel_width: int = 0):
        from ..baselines.occupancy import occupancy_grid
        from ..sim.robot import RobotParams

        self.pg = pg = import_pygame()
        self.world, self.scenario = world, scenario
        self.robot = robot or RobotParams()
        x0, y0, x1, y1 = world.bounds
        self.scale = max_size / max(x1 - x0, y1 - y0)
        self.map_size = (int((x1 - x0) * self.scale), int((y1 - y0) * self.scale))
        self.panel_width = int(panel_width)
        self.size = (self.map_size[0] + self.panel_width, max(self.map_size[1], int(0.75 * self.panel_width) + 20) + self.BAR)
        if surface is None:
            pg.display.init()
            pg.font.init()
            self.screen = pg.display.set_mode(self.size)
            pg.display.set_caption(title)
        else:
            self.screen = surface
        pg.font.init()
        self.font = pg.font.Font(None, 20)
        grid = occupancy_grid(world, 0.05, robot=self.robot)
        # background: obstacles dark, drivable heights (ramps, platforms) green-tinted, floor light
        h = grid.height if grid.height is not None else np.zeros(grid.shape)
        rgb = np.empty(grid.shape + (3,), dtype=np.uint8)
        shade = np.clip(h / 0.3, 0, 1)
        rgb[..., 0] = (245 - 90 * shade).astype(np.uint8)
        rgb[..., 1] = (245 - 30 * shade).astype(np.uint8)
        rgb[..., 2] = (240 - 110 * shade).astype(np.uint8)
        rgb[grid.occupied] = (50, 50, 50)
        img = np.ascontiguousarray(np.transpose(rgb[::-1], (1, 0, 2)))  # (x, y) with y down
        bg = pg.surfarray.make_surface(img)
        self.bg = pg.transform.smoothscale(bg, self.map_size)
        self.trace: list[tuple[int, int]] = []

    def to_px(self, x: float, y: float) -> tuple[int, int]:
        x0, y0, x1, y1 = self.world.bounds
        return int((x - x0) * self.scale), int((y1 - y) * self.scale) + self.BAR

    def _arrow(self, x, y, th, cmd, colour, width) -> None:
        """The command (v, w) as an arrow from the axle: length ~ v, bent toward w."""
        v, w = float(cmd[0]), float(cmd[1])
        if abs(v) < 1e-3 and abs(w) < 1e-3:
            return
        a = th + 0.6 * w
        length = 0.45 + 1.2 * abs(v)
        sgn = -1.0 if v < 0 else 1.0
        tip = (x + sgn * length * math.cos(a), y + sgn * length * math.sin(a))
        self.pg.draw.line(self.screen, colour, self.to_px(x, y), self.to_px(*tip), width)
        self.pg.draw.circle(self.screen, colour, self.to_px(*tip), width + 2)

    def draw(self, pose, command=(0.0, 0.0), subgoal: int = 0, info: str = "", flip: bool = True, user=None,
             show_sent: bool = True, panel: np.ndarray | None = None, panel_title: str = "head camera (Fig. 5.3)",
             panel_lines: Sequence[str] = ()) -> None:
        pg, scr = self.pg, self.screen
        scr.fill((255, 255, 255))
        scr.blit(self.bg, (0, self.BAR))
        sc = self.scenario
        if sc is not None:
            if len(sc.path) > 1:
                pg.draw.lines(scr, (160, 160, 220), False, [self.to_px(*p) for p in sc.path], 1)
            for k, g in enumerate(sc.subgoals):
                col = (30, 160, 60) if k < subgoal else ((220, 40, 40) if k == subgoal else (200, 160, 160))
                pg.draw.circle(scr, col, self.to_px(*g), max(3, int(self.world.goal_radius * self.scale)), 2)
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        self.trace.append(self.to_px(x, y))
        if len(self.trace) > 1:
            pg.draw.lines(scr, (120, 60, 200), False, self.trace[-4000:], 2)
        r = self.robot
        c, s = math.cos(th), math.sin(th)
        corners = [(-r.rear_overhang, -r.width / 2), (r.length - r.rear_overhang, -r.width / 2),
                   (r.length - r.rear_overhang, r.width / 2), (-r.rear_overhang, r.width / 2)]
        poly = [self.to_px(x + c * px - s * py, y + s * px + c * py) for px, py in corners]
        pg.draw.polygon(scr, self.CHAIR_COLOUR, poly)
        pg.draw.line(scr, (255, 255, 255), self.to_px(x, y), self.to_px(x + 0.6 * c, y + 0.6 * s), 2)
        user = command if user is None else user
        if show_sent:
            self._arrow(x, y, th, command, self.SENT_COLOUR, 4)
        self._arrow(x, y, th, user, self.USER_COLOUR, 3)
        parts = [(f"you v {user[0]:+.2f} w {user[1]:+.2f}", self.USER_COLOUR)]
        if show_sent:
            parts.append((f"sent v {command[0]:+.2f} w {command[1]:+.2f}", self.SENT_COLOUR))
        parts.append((f"goal {subgoal}" + (f"   {info}" if info else ""), (0, 0, 0)))
        x_txt = 6
        for text, colour in parts:
            img = self.font.render(text, True, colour)
            scr.blit(img, (x_txt, 4))
            x_txt += img.get_width() + 16
        if self.panel_width:
            self._draw_panel(panel, panel_title, panel_lines, show_sent)
        if flip and self.screen is pg.display.get_surface():
            pg.display.flip()

    def _draw_panel(self, image, title, lines=(), show_sent: bool = True) -> None:
        pg, scr = self.pg, self.screen
        x0 = self.map_size[0]
        pg.draw.rect(scr, (235, 235, 235), (x0, self.BAR, self.panel_width, self.size[1] - self.BAR))
        scr.blit(self.font.render(title, True, (0, 0, 0)), (x0 + 6, self.BAR + 2))
        y = self.BAR + 20
        if image is not None:
            img = np.asarray(image, dtype=np.uint8)
            h, w = img.shape[:2]
            k = (self.panel_width - 8) / w
            surf = pg.surfarray.make_surface(np.ascontiguousarray(np.transpose(img, (1, 0, 2))))
            surf = pg.transform.smoothscale(surf, (max(1, int(w * k)), max(1, int(h * k))))
            scr.blit(surf, (x0 + 4, y))
            y += surf.get_height() + 8
        big = pg.font.Font(None, 26)
        for line in lines:
            scr.blit(big.render(str(line), True, (0, 0, 0)), (x0 + 8, y))
            y += 24
        y += 6
        legend = [("orange arrow: your command", self.USER_COLOUR)]
        if show_sent:
            legend.append(("blue arrow: the command sent", self.SENT_COLOUR))
        for text, colour in legend:
            scr.blit(self.font.render(text, True, colour), (x0 + 8, y))
            y += 18

    def save(self, path: str | Path) -> None:
        self.pg.image.save(self.screen, str(path))

    def close(self) -> None:
        if self.screen is self.pg.display.get_surface():
            self.pg.display.quit()


def grab_window(path: str | Path, size: tuple[int, int] | None = None) -> Path:
    """A screenshot of the real window from the X server (``$DISPLAY``, e.g. Xvfb), not of pygame's
    surface: the whole screen through Pillow's ``ImageGrab`` (XCB), cropped to the window when its
    position is known (SDL's window, else the screen's top-left ``size``)."""
    from PIL import ImageGrab

    img = ImageGrab.grab(xdisplay=os.environ.get("DISPLAY") or None)
    if size is not None:
        x, y = 0, 0
        try:
            from pygame._sdl2.video import Window

            x, y = Window.from_display_module().position
        except Exception:  # noqa: BLE001 - older pygame: assume the top-left corner (no window manager)
            pass
        img = img.crop((x, y, x + size[0], y + size[1]))
    img.save(str(path))
    return Path(path)


# ---------------------------------------------------------------------------------------------
# the episode


def run_teleop(env, scenario: str, driver: TeleopDriver | None, *, view: TopDownView | None = None,
               assist: Callable | None = None, realtime: bool = False, max_steps: int | None = None,
               continue_after_collision: bool = False, show_sent: bool = True,
               on_frame: Callable[[int, dict], None] | None = None) -> tuple[dict, list[dict]]:
    """One teleoperated episode on ``env`` (a :func:`wcrl.envs.make_env` env, ``reset_mode=eval``).

    Every frame: the user's command, optionally ``assist(user_action, td) -> action``, one env step,
    the view. The user's command is ``driver.act(pose)``, or, when the env writes ``user_action``
    itself (a shared-control env: the person's command through :class:`wcrl.envs.person.PersonCommand`,
    which polls the driver inside the step, or a simulated user with ``driver=None``), that
    ``user_action``: the command in the observation the assistance acts on.
    ``realtime`` paces the loop at ``driver.cfg.rate_hz``. Ends when the env says done, the user
    quits (``end = "quit"``) or after ``max_steps``; with ``continue_after_collision`` (trial runs, as
    on the real chair) only the finish (every subgoal), quitting or ``max_steps`` end it, and the
    run drives on through collisions and standstills. Collisions are counted as their onsets
    (consecutive crash steps are one). ``on_frame(step, record)`` is called after each frame.
    Returns the episode row (the keys of :func:`wcrl.evaluate.run_episodes`' rows, plus ``end``)
    and the per-step records.
    """
    import torch

    base = env.base_env
    base.set_scenario(scenario)
    if driver is not None:
        driver.reset()  # before the env's reset: a PersonCommand env polls the driver in it
    td = env.reset()
    inside = "user_action" in td.keys()
    dt = base.sim.physics.control_period
    limit = int(max_steps or base.task.max_steps)
    n_goals = len(base.task.subgoals)
    period = 1.0 / (driver.cfg.rate_hz if driver is not None else 1.0 / dt)
    panel = getattr(driver, "overlay", None)
    panel_text = getattr(driver, "overlay_text", None)
    rows, xy, crash_xy = [], [td["true_pose"].numpy()[:2].copy()], []
    ret, steps, collisions, end, was_crash = 0.0, 0, 0, None, False
    next_t = time.perf_counter()
    while True:
        pose = td["true_pose"].numpy()
        user = td["user_action"].numpy().astype(float) if inside else driver.act(pose)
        if driver is not None and driver.quit:
            end = "quit"
            break
        action = np.asarray(assist(user, td) if assist is not None else user, dtype=float).reshape(2).clip(-1.0, 1.0)
        td.set("action", torch.as_tensor(action, dtype=torch.float32))
        td = env.step(td)["next"]
        steps += 1
        ret += float(td["reward"])
        p = td["true_pose"].numpy()
        crash = bool(td["crash"])
        collisions += int(crash and not was_crash)
        was_crash = crash
        if crash:
            crash_xy.append(p[:2].copy())
        xy.append(p[:2].copy())
        ax = getattr(driver, "axes", None) or (math.nan, math.nan)
        rec = {"step": steps, "t_s": round(steps * dt, 3), "keys": "+".join(sorted(getattr(driver, "keys", ()) or ())),
               "in_v": float(ax[0]), "in_w": float(ax[1]),
               "user_v": float(user[0]), "user_w": float(user[1]), "cmd_v": float(action[0]), "cmd_w": float(action[1]),
               "x": float(p[0]), "y": float(p[1]), "yaw": float(p[2]), "v": float(td["velocity"][0]), "w": float(td["velocity"][1]),
               "clearance": float(td["clearance"]), "crash": crash, "subgoal": int(td["subgoal_index"])}
        rows.append(rec)
        if view is not None:
            shown = td["user_action"].numpy() if inside else user  # what the person is commanding now
            view.draw(p, action, int(td["subgoal_index"]), f"t {steps * dt:5.1f} s  collisions {collisions}", user=shown,
                      show_sent=show_sent, panel=panel() if panel is not None else None,
                      panel_lines=panel_text() if panel_text is not None else ())
        if on_frame is not None:
            on_frame(steps, rec)
        if realtime:
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()
        if int(td["subgoal_index"]) >= n_goals:
            break
        if bool(td["done"]) and not continue_after_collision:
            break
        if steps >= limit:
            end = "max_steps"
            break
    reached = int(td["subgoal_index"])
    crashed = bool(td["crash"]) if steps else False
    if end is None:
        from ..baselines.run_planner import episode_end

        end = episode_end(td, steps, base.task.max_steps, n_goals)
    clear = [r["clearance"] for r in rows] or [float(td["clearance"])]
    row = {
        "scenario": scenario, "episode": 0, "success": reached >= n_goals and not crashed, "goals_reached": reached,
        "n_goals": n_goals, "collisions": collisions, "steps": steps, "time_s": round(steps * dt, 2), "reward": round(ret, 2),
        "mean_clearance_m": round(float(np.mean(clear)), 4), "min_clearance_m": round(float(np.min(clear)), 4),
        "end": end, "safety_stops": 0, "xy": np.asarray(xy), "crash_xy": np.asarray(crash_xy, dtype=float).reshape(-1, 2),
    }
    return row, rows


def write_teleop(row: dict, steps: list[dict], out_dir: str | Path, world, policy: str = "HUM") -> Path:
    """Write the episode as the evaluation does (``eval_summary.*``, ``eval_episodes.csv``), plus
    ``teleop_steps.csv`` and ``trajectories.png``. Returns the folder."""
    from ..evaluate import summarise, write_tables
    from ..render import save_world_png

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_tables([summarise([row], world.name, policy)], [row], out, {"p50_ms": math.nan, "p99_ms": math.nan, "rate_hz": math.nan})
    md = out / "eval_summary.md"  # a person has no decision latency: replace that line
    lines = [ln for ln in md.read_text().splitlines() if not ln.startswith("Decision latency")]
    lines.append(f"Human teleoperation ({policy}), one episode, ended by: {row['end']}.")
    md.write_text("\n".join(lines) + "\n")
    cols = ["step", "t_s", "keys", "in_v", "in_w", "user_v", "user_w", "cmd_v", "cmd_w", "x", "y", "yaw", "v", "w",
            "clearance", "crash", "subgoal"]
    with open(out / "teleop_steps.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(steps)
    save_world_png(world, out / "trajectories.png", trajectories=[{"xy": row["xy"], "crashes": row["crash_xy"],
                   "label": f"{row['scenario']} {policy} ({row['end']}, {row['goals_reached']}/{row['n_goals']})"}],
                   title=f"{policy} teleoperation on {world.name}")
    return out


# ---------------------------------------------------------------------------------------------
# entry point


def has_display() -> bool:
    """Whether a window can be opened: an X11 / Wayland display on Linux (always on macOS and
    Windows), or SDL's dummy video driver requested explicitly (headless, scripted input)."""
    if os.environ.get("SDL_VIDEODRIVER", "") in ("dummy", "offscreen"):
        return True
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _make_assist(name: str, cfg):
    if name in (None, "", "none"):
        return None
    from ..baselines.dlaff import build_dlaff

    dl = build_dlaff(cfg.baseline, cfg.robot, cfg.sensors.range_sensors)

    def assist(user, td):
        return dl.damp(np.asarray(user, dtype=np.float32), td[dl.sensor_key], td["velocity"]).numpy()

    return assist


def _override(overrides: list[str], key: str, value) -> list[str]:
    """``overrides`` with ``key=value`` replacing any given ``key=...`` (a command-line flag wins)."""
    if value is None:
        return overrides
    return [o for o in overrides if not o.lstrip("+").startswith(f"{key}=")] + [f"{key}={value}"]


def _task_fields(cfg):
    """The node of the config holding the task's fields (``reset_mode``, ``scenario``, ...):
    ``task.task`` in the nested layout, ``task`` in the flat one."""
    t = cfg.task
    return t.task if "task" in t and hasattr(t.task, "keys") else t


def _has_override(overrides: Sequence[str], key: str) -> bool:
    return any(o.lstrip("+~").split("=", 1)[0] == key for o in overrides)


def _head_driver(args, cfg, dt: float, keys=None, fallback_mode: str = "discrete") -> HeadCameraDriver:
    from omegaconf import OmegaConf

    from .camera import MTCNNDetector, _load_config

    h = cfg.head
    mode = args.head_mode or h.mode or fallback_mode
    hc = _load_config(argparse.Namespace(config=None, mode=mode, window=None))
    source = args.video if args.video is not None else (args.camera if args.camera is not None else 0)
    cal = None
    if args.calibration:
        import json

        from .head_control import HeadCalibration

        cal = HeadCalibration.from_dict(json.loads(Path(args.calibration).read_text()))
    calib = int(args.calibrate_frames if args.calibrate_frames is not None else h.calibrate_frames)
    extreme = int(OmegaConf.select(cfg, "head.extreme_frames", default=0) or 0)
    return HeadCameraDriver(source, hc, cal, calib, extreme, MTCNNDetector(min_face_size=int(h.min_face)), dt=dt, keys=keys,
                            record=args.record_video)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wcrl.interfaces.teleop", description=__doc__.split("\n")[0],
                                 epilog="Further arguments are Hydra overrides of conf/teleop.yaml (conf/config.yaml "
                                        "plus assist, input, head, trial, study: world=wst_unseen assist=uc_sac_laggy_footprint ...).")
    ap.add_argument("--scenario", default=None, help="scenario name (default: the world's first)")
    ap.add_argument("--input", choices=("keyboard", "joystick", "head"), default=None,
                    help="the person's input (default keyboard; in trial mode the study's interface)")
    ap.add_argument("--assist", default=None,
                    help="none | dlaff_sonar | dlaff_lidar | a shared-control checkpoint | a policies/manifest.yaml name "
                         "(uc_sac_laggy_footprint, uc_sac_laggy_dr, ...)")
    ap.add_argument("--script", default=None, help="recorded key or stick schedule (JSON, e.g. a run's inputs.json) "
                                                   "instead of a live keyboard / joystick")
    ap.add_argument("--video", default=None, help="head camera: a recorded video instead of the webcam (implies --input head)")
    ap.add_argument("--camera", type=int, default=None, help="head camera: the webcam index (default 0; implies --input head)")
    ap.add_argument("--head-mode", choices=("discrete", "continuous"), default=None)
    ap.add_argument("--calibrate-frames", type=int, default=None, help="head camera: calibrate on the first N frames")
    ap.add_argument("--calibration", default=None, help="head camera: a calibration JSON (HeadCalibration.to_dict)")
    ap.add_argument("--record-video", default=None, help="head camera: write the frames to this video (replay with --video)")
    ap.add_argument("--study", default=None, help="the study protocol of trial mode: conf/study/<name>.yaml (joystick, head)")
    ap.add_argument("--participant", type=int, default=None, help="trial mode: participant number N >= 1 (blind, counterbalanced)")
    ap.add_argument("--run", type=int, default=None, help="trial mode: the participant's run index K (0-based)")
    ap.add_argument("--out", default=None, help="output folder (default outputs/teleop/<date>; trial mode: the study's out_dir)")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--screenshot", default=None, help="save a screenshot of the real window (X server) to this PNG")
    ap.add_argument("--screenshot-step", type=int, default=40, help="... after this many frames (default 40)")
    args, overrides = ap.parse_known_args(argv)
    overrides = _override(list(overrides), "assist", args.assist)
    overrides = _override(overrides, "study", args.study)
    overrides = _override(overrides, "trial.participant", args.participant)
    overrides = _override(overrides, "trial.run", args.run)
    if args.input is None and (args.video is not None or args.camera is not None):
        args.input = "head"
    overrides = _override(overrides, "input", args.input)
    if not has_display():
        print("wcrl teleop: no display (DISPLAY / WAYLAND_DISPLAY unset). Teleoperation opens a window for the "
              "live view and the keyboard: run it on a desktop session, or for a scripted headless run use "
              "SDL_VIDEODRIVER=dummy python -m wcrl.interfaces.teleop --script keys.json", file=sys.stderr)
        return 2
    try:
        pg = import_pygame()
    except ImportError as exc:
        print(f"wcrl teleop: {exc}", file=sys.stderr)
        return 2
    from ..config import compose
    from .assisted import resolve_assist

    from hydra.errors import HydraException

    from ..checkpoint import CheckpointError

    try:
        probe = compose("teleop", [o for o in overrides if o.lstrip("+~").split("=", 1)[0] in
                                   ("study", "trial.participant", "trial.run", "assist")])
        trial = probe.trial.participant is not None
        ov = list(overrides)
        if trial and not _has_override(ov, "world"):
            ov.append(f"world={probe.study.world}")  # the study's world unless one is given
        name = resolve_assist(probe.assist)
        if name in ("dlaff_sonar", "dlaff_lidar") and not trial:
            ov.append(f"+baseline={name}")
            if name == "dlaff_lidar" and not _has_override(ov, "sensors"):
                ov.append("sensors=lidar")
        cfg = compose("teleop", ov)
        _task_fields(cfg).reset_mode = "eval"  # the scenario's start, not the training resets
        return _run(args, cfg, trial, pg, resolve_assist)
    except (ValueError, KeyError, IndexError, FileNotFoundError, CheckpointError, HydraException) as exc:
        print(f"wcrl teleop: {exc}", file=sys.stderr)
        return 2


def _run(args, cfg, trial: bool, pg, resolve_assist) -> int:
    from omegaconf import OmegaConf

    from ..envs import make_env

    study = cfg.study
    participant = run = None
    assisted = None
    if trial:
        from ..deploy.trial import assistance_order

        participant, run = int(cfg.trial.participant), int(cfg.trial.run)
        order = assistance_order(participant, int(study.runs))
        if not 0 <= run < len(order):
            raise IndexError(f"trial.run={run}: participant {participant} has runs 0..{len(order) - 1} (study.runs={study.runs})")
        assisted = order[run]
        assist_name = resolve_assist(cfg.assist if str(cfg.assist) not in ("none", "None") else study.assist)
        if assist_name in ("none", "dlaff_sonar", "dlaff_lidar"):
            raise ValueError(f"trial mode needs a learned assistive model (study.assist or --assist), got {assist_name!r}")
    else:
        assist_name = resolve_assist(cfg.assist)
    learned = assist_name not in ("none", "dlaff_sonar", "dlaff_lidar")
    kind = cfg.input or (study.interface if trial else "keyboard")
    if args.script:
        source = load_script(args.script)
        kind = source.kind
    teleop_cfg = TeleopConfig.from_mapping(OmegaConf.to_container(cfg.teleop, resolve=True) or {})
    scenario_name = args.scenario or (study.scenario if trial else None)

    # the chair: the model's shared-control env with the person's command, or the plain env
    model = None
    if learned:
        from .assisted import load_assistive_model

        model = load_assistive_model(assist_name, cfg.world, scenario_name, cfg.randomization)
        robot_cfg = model.cfg["robot"]
    else:
        robot_cfg = OmegaConf.to_container(cfg.robot, resolve=True)
    dt = float(OmegaConf.select(cfg, "physics.control_period", default=0.05) or 0.05)

    # the input
    pg.display.init()
    if kind == "head":
        keys = None if os.environ.get("SDL_VIDEODRIVER", "") in ("dummy", "offscreen") else PygameKeySource()
        driver = _head_driver(args, cfg, dt, keys=keys, fallback_mode=str(study.head_mode) if trial else "discrete")
    else:
        if not args.script:
            source = PygameJoystickSource(teleop_cfg) if kind == "joystick" else PygameKeySource()
        driver = TeleopDriver(source, teleop_cfg, dt=dt)
    if learned:
        from .assisted import person_env, policy_assist

        env = person_env(model.cfg, lambda td: driver.act(td["true_pose"].numpy()), int(cfg.seed))
        assist = policy_assist(model.policy) if (assisted is None or assisted) else None
    else:
        env = make_env(cfg)
        assist = _make_assist(assist_name, cfg)
    base = env.base_env
    dt = base.sim.physics.control_period
    world = base.world
    scenario = world.scenario(scenario_name) if scenario_name else world.scenarios[0]
    from ..sim.robot import RobotParams

    robot = RobotParams.from_mapping(robot_cfg)
    title = (f"wcrl trial: participant {participant}, run {run} ({world.name})" if trial else
             f"wcrl teleop: {world.name} {scenario.name}") + "  (arrows/WASD, space stop, esc quit)"
    view = TopDownView(world, scenario, robot=robot, title=title, panel_width=320 if kind == "head" else 0)
    if trial:
        print(f"trial run: participant {participant}, run {run}, {world.name}/{scenario.name}, {kind} input "
              "(drive to each red circle; escape ends the run)", flush=True)
    else:
        print(f"driving {world.name}/{scenario.name} with the {kind}"
              + (f", assisted by {model.name if model else assist_name} ({assist_name})" if assist_name != "none" else "")
              + ": arrows or WASD, space stops, escape quits", flush=True)
    max_steps = args.max_steps
    if trial and max_steps is None:
        max_steps = int(round(float(study.max_time_s) / dt))
    shot = {}

    headless = os.environ.get("SDL_VIDEODRIVER", "") in ("dummy", "offscreen")

    def snap():  # the real window from the X server; headless there is none: the view's surface
        if headless:
            view.save(args.screenshot)
        else:
            grab_window(args.screenshot, view.size)
        shot["path"] = args.screenshot

    def on_frame(step, rec):
        if args.screenshot and step == args.screenshot_step and not shot:
            snap()

    realtime = args.script is None and not (kind == "head" and args.video is not None)
    try:
        row, steps = run_teleop(env, scenario.name, driver, view=view, assist=assist, realtime=realtime, max_steps=max_steps,
                                continue_after_collision=trial, show_sent=not trial, on_frame=on_frame)
    finally:
        close = getattr(driver, "close", None)
        if close is not None:
            close()
    if args.screenshot and not shot:
        snap()  # a run shorter than --screenshot-step: its last frame
    if trial:
        from ..deploy.trial import record_sim_run

        out = Path(args.out) if args.out else Path(str(study.out_dir))
        path = record_sim_run(out, participant, run, bool(assisted), row, steps, v_max=float(robot_cfg["max_linear_speed"]),
                              w_max=float(robot_cfg["max_angular_speed"]), course=scenario.name, site=f"sim:{world.name}",
                              extra={"study": str(study.name), "interface": kind, "world": world.name, "scenario": scenario.name,
                                     "model": str(assist_name), "algo": model.name, "participant_kind": "person"})
        if hasattr(driver, "history"):  # beside runs/ (whose *.json are the run records)
            (out / "inputs").mkdir(parents=True, exist_ok=True)
            write_inputs(driver.history, out / "inputs" / f"{path.stem}.json", kind)
        view.close()
        env.close()
        print(f"participant {participant} run {run}: {row['goals_reached']}/{row['n_goals']} goals, {row['collisions']} collisions, "
              f"{row['time_s']:.1f} s; recorded {path}", flush=True)
        return 0
    out = Path(args.out) if args.out else Path("outputs/teleop") / time.strftime("%Y-%m-%d_%H-%M-%S")
    out.mkdir(parents=True, exist_ok=True)
    view.save(out / "last_frame.png")
    label = "HUM" + (f"+{model.name if model else assist_name}" if assist_name != "none" else "")
    write_teleop(row, steps, out, world, label)
    if hasattr(driver, "history"):
        write_inputs(driver.history, out / "inputs.json", kind)
    view.close()
    env.close()
    print(" ".join(f"{k}={v}" for k, v in row.items() if k not in ("xy", "crash_xy")))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
