"""Human teleoperation of the simulated chair: keyboard or joystick -> normalised (v, w) (the HUM rows).

    python -m wcrl.interfaces.teleop                                  # wst_train sc1, keyboard
    python -m wcrl.interfaces.teleop --scenario sc2 --input joystick world=wst_unseen
    python -m wcrl.interfaces.teleop --assist dlaff_sonar             # feel the DLAFF assistance
    SDL_VIDEODRIVER=dummy python -m wcrl.interfaces.teleop --script keys.json   # scripted, headless

A person drives the chair at 20 Hz (one env step per frame, the control period) with a live
top-down view; the episode is recorded in the evaluation's format (``eval_summary.*`` and
``eval_episodes.csv`` as :mod:`wcrl.evaluate` writes them, so a human run drops into the tables),
plus ``teleop_steps.csv`` (time, keys, the user's command, the command sent, pose, velocity,
clearance, crash, subgoal) and ``trajectories.png``.

Input sources (all give the set of held keys, or the stick's axes, once per frame):

- :class:`KeyEventSource`: key down / up events injected by code (tests; a GUI-less host);
  :class:`ScriptedKeySource`: a schedule of ``(step, "down" | "up", key)`` events;
- :class:`PygameKeySource`: the keyboard through pygame / SDL; :class:`PygameJoystickSource`: a
  joystick or gamepad (axis 1 forward/back, inverted; axis 0 left/right, inverted; configurable).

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
from code, e.g. a shared-control policy), so a person feels the assistance in simulation.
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
    "KEYMAP", "TeleopConfig", "KeyEventSource", "ScriptedKeySource", "PygameKeySource", "PygameJoystickSource",
    "TeleopDriver", "TopDownView", "run_teleop", "write_teleop", "main",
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
        self.quit = False
        self.step = 0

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
        self.quit = bool(reading.get("quit", False))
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


# ---------------------------------------------------------------------------------------------
# live top-down view (pygame)


class TopDownView:
    """A pygame window (or surface) showing the world from above, the chair, its trace, the
    scenario's path and subgoals and a status line. ``draw(...)`` once per frame."""

    def __init__(self, world, scenario=None, robot=None, max_size: int = 820, surface=None, title: str = "wcrl teleop"):
        from ..baselines.occupancy import occupancy_grid
        from ..sim.robot import RobotParams

        self.pg = pg = import_pygame()
        self.world, self.scenario = world, scenario
        self.robot = robot or RobotParams()
        x0, y0, x1, y1 = world.bounds
        self.scale = max_size / max(x1 - x0, y1 - y0)
        self.size = (int((x1 - x0) * self.scale), int((y1 - y0) * self.scale) + 24)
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
        self.bg = pg.transform.smoothscale(bg, (self.size[0], self.size[1] - 24))
        self.trace: list[tuple[int, int]] = []

    def to_px(self, x: float, y: float) -> tuple[int, int]:
        x0, y0, x1, y1 = self.world.bounds
        return int((x - x0) * self.scale), int((y1 - y) * self.scale) + 24

    def draw(self, pose, command=(0.0, 0.0), subgoal: int = 0, info: str = "", flip: bool = True) -> None:
        pg, scr = self.pg, self.screen
        scr.fill((255, 255, 255))
        scr.blit(self.bg, (0, 24))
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
        pg.draw.polygon(scr, (40, 90, 180), poly)
        pg.draw.line(scr, (255, 255, 255), self.to_px(x, y), self.to_px(x + 0.6 * c, y + 0.6 * s), 2)
        text = f"v {command[0]:+.2f}  w {command[1]:+.2f}  goal {subgoal}" + (f"  {info}" if info else "")
        scr.blit(self.font.render(text, True, (0, 0, 0)), (6, 4))
        if flip and self.screen is pg.display.get_surface():
            pg.display.flip()

    def save(self, path: str | Path) -> None:
        self.pg.image.save(self.screen, str(path))

    def close(self) -> None:
        if self.screen is self.pg.display.get_surface():
            self.pg.display.quit()


# ---------------------------------------------------------------------------------------------
# the episode


def run_teleop(env, scenario: str, driver: TeleopDriver, *, view: TopDownView | None = None,
               assist: Callable | None = None, realtime: bool = False, max_steps: int | None = None) -> tuple[dict, list[dict]]:
    """One teleoperated episode on ``env`` (a :func:`wcrl.envs.make_env` env, ``reset_mode=eval``).

    Every frame: poll the input, the user's command (``driver.act``), optionally ``assist(user_action,
    td) -> action``, one env step, the view. ``realtime`` paces the loop at ``driver.cfg.rate_hz``.
    Ends when the env says done, the user quits (``end = "quit"``) or after ``max_steps``.
    Returns the episode row (the keys of :func:`wcrl.evaluate.run_episodes`' rows, plus ``end``)
    and the per-step records.
    """
    import torch

    base = env.base_env
    base.set_scenario(scenario)
    td = env.reset()
    driver.reset()
    dt = base.sim.physics.control_period
    limit = int(max_steps or base.task.max_steps)
    period = 1.0 / driver.cfg.rate_hz
    rows, xy, crash_xy = [], [td["true_pose"].numpy()[:2].copy()], []
    ret, steps, collisions, end = 0.0, 0, 0, None
    next_t = time.perf_counter()
    while True:
        pose = td["true_pose"].numpy()
        user = driver.act(pose)
        if driver.quit:
            end = "quit"
            break
        action = np.asarray(assist(user, td) if assist is not None else user, dtype=float).reshape(2).clip(-1.0, 1.0)
        td.set("action", torch.as_tensor(action, dtype=torch.float32))
        td = env.step(td)["next"]
        steps += 1
        ret += float(td["reward"])
        p = td["true_pose"].numpy()
        crash = bool(td["crash"])
        collisions += int(crash)
        if crash:
            crash_xy.append(p[:2].copy())
        xy.append(p[:2].copy())
        rows.append({"step": steps, "t_s": round(steps * dt, 3), "keys": "+".join(sorted(driver.keys)),
                     "user_v": float(user[0]), "user_w": float(user[1]), "cmd_v": float(action[0]), "cmd_w": float(action[1]),
                     "x": float(p[0]), "y": float(p[1]), "yaw": float(p[2]), "v": float(td["velocity"][0]), "w": float(td["velocity"][1]),
                     "clearance": float(td["clearance"]), "crash": crash, "subgoal": int(td["subgoal_index"])})
        if view is not None:
            view.draw(p, action, int(td["subgoal_index"]), f"t {steps * dt:5.1f} s  collisions {collisions}")
        if realtime:
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()
        if bool(td["done"]):
            break
        if steps >= limit:
            end = "max_steps"
            break
    n_goals = len(base.task.subgoals)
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
    cols = ["step", "t_s", "keys", "user_v", "user_w", "cmd_v", "cmd_w", "x", "y", "yaw", "v", "w", "clearance", "crash", "subgoal"]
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


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wcrl.interfaces.teleop", description=__doc__.split("\n")[0],
                                 epilog="Further arguments are Hydra overrides of conf/config.yaml (world=wst_unseen ...).")
    ap.add_argument("--scenario", default=None, help="scenario name (default: the world's first)")
    ap.add_argument("--input", choices=("keyboard", "joystick"), default="keyboard")
    ap.add_argument("--assist", choices=("none", "dlaff_sonar", "dlaff_lidar"), default="none",
                    help="pass the command through the DLAFF shared controller")
    ap.add_argument("--script", default=None, help="JSON key-event schedule instead of a live keyboard")
    ap.add_argument("--out", default=None, help="output folder (default outputs/teleop/<date>)")
    ap.add_argument("--max-steps", type=int, default=None)
    args, overrides = ap.parse_known_args(argv)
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
    from ..envs import make_env

    ov = list(overrides) + ["task.task.reset_mode=eval"]
    if args.assist != "none":
        ov.append(f"+baseline={args.assist}")
        if args.assist == "dlaff_lidar" and not any(o.startswith("sensors=") for o in ov):
            ov.append("sensors=lidar")
    cfg = compose("config", ov)
    env = make_env(cfg)
    world = env.base_env.world
    scenario = world.scenario(args.scenario) if args.scenario else world.scenarios[0]
    pg.display.init()
    view = TopDownView(world, scenario, title=f"wcrl teleop: {world.name} {scenario.name} (arrows/WASD, space stop, esc quit)")
    if args.script:
        source = ScriptedKeySource.from_file(args.script)
    elif args.input == "joystick":
        source = PygameJoystickSource(TeleopConfig())
    else:
        source = PygameKeySource()
    driver = TeleopDriver(source, TeleopConfig(), dt=env.base_env.sim.physics.control_period)
    assist = _make_assist(args.assist, cfg)
    print(f"driving {world.name}/{scenario.name} with the {source.kind}"
          + (f", assisted by {args.assist}" if assist else "") + ": arrows or WASD, space stops, escape quits")
    row, steps = run_teleop(env, scenario.name, driver, view=view, assist=assist, realtime=args.script is None,
                            max_steps=args.max_steps)
    out = Path(args.out) if args.out else Path("outputs/teleop") / time.strftime("%Y-%m-%d_%H-%M-%S")
    out.mkdir(parents=True, exist_ok=True)
    view.save(out / "last_frame.png")
    write_teleop(row, steps, out, world, "HUM" + (f"+{args.assist}" if assist else ""))
    view.close()
    env.close()
    print(" ".join(f"{k}={v}" for k, v in row.items() if k not in ("xy", "crash_xy")))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
