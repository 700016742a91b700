"""Trial mode for the real-robot protocol (Sec. 4.6.3): assistance on / off without the driver knowing.

* :func:`assistance_order`: the counterbalanced order of a participant's runs (AB / BA by
  participant number: odd participants start with assistance, even ones without; more runs
  alternate, ABAB / BABA). The node looks up ``order[run]``; nothing about it is shown to the driver.
* :class:`RunRecorder`: one run, sampled at every control step: time, the user's command, the
  command sent (and its reason), the odometry trajectory, the minimum (filtered) obstacle distance,
  bumper / collision events. :meth:`RunRecorder.finish` writes ``runs/<participant>_<run>.json``
  (the whole record) and ``runs/<participant>_<run>.csv`` (the steps).
* :func:`write_trial_tables`: every run in a trial folder -> ``eval_episodes.csv`` and
  ``eval_summary.{csv,md,json}`` with :func:`wcrl.evaluate.summarise` / :func:`wcrl.evaluate.write_tables`
  (one summary row per condition: policy ``assist`` / ``none``), the simulator evaluation's format,
  so trial tables come from the same scripts.
* :func:`record_sim_run`: a run in the simulator (:func:`wcrl.interfaces.teleop.run_teleop`'s episode row and
  step records: a person at the keyboard / joystick / head camera, or a simulated participant) through the
  same :class:`RunRecorder`, so simulated and real trials share one format (issue 21).

An episode row has the simulator's columns (``success`` = the run was completed without a collision
when the operator did not mark it otherwise, ``goals_reached`` / ``n_goals`` = 1 / 1 for a completed
run, ``collisions`` = bumper events (rising edges), ``time_s``, ``steps``, ``reward`` = NaN (no reward
on the robot), ``mean_clearance_m`` = mean minimum sonar range) plus ``min_clearance_m``,
``participant``, ``run``, ``assistance``, ``agreeability`` (mean exp(-||a_h - a||) over steps with
a command, Eq. 4.15, k = 1, both normalised), ``zero_commands`` and ``safety_stops``.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["assistance_order", "RunRecorder", "write_trial_tables", "load_runs", "record_sim_run"]

STEP_COLUMNS = ["t", "x", "y", "yaw", "v_odom", "w_odom", "user_v", "user_w", "cmd_v", "cmd_w", "reason",
                "min_range_m", "bumper"]


def assistance_order(participant: int, runs: int = 2) -> list[bool]:
    """Counterbalanced assistance order: odd participants ABAB..., even BABA... (A = assistance on)."""
    p = int(participant)
    if p < 1 or runs < 1:
        raise ValueError(f"participant numbers start at 1 and runs >= 1 (got participant={participant}, runs={runs})")
    first = p % 2 == 1
    return [first if k % 2 == 0 else not first for k in range(int(runs))]


class RunRecorder:
    """Record one trial run (see the module docstring)."""

    def __init__(self, participant: int, run: int, assistance: bool, course: str = "course", site: str = "real_robot",
                 v_max: float = 0.67, w_max: float = 1.3):
        self.participant, self.run, self.assistance = int(participant), int(run), bool(assistance)
        self.course, self.site = str(course), str(site)
        self.v_max, self.w_max = float(v_max), float(w_max)
        self.steps: list[dict] = []
        self.bumper_events: list[float] = []
        self._bumper = False
        self.t0: float | None = None

    def bumper(self, pressed: bool, t: float) -> None:
        if pressed and not self._bumper:
            self.bumper_events.append(float(t))
        self._bumper = bool(pressed)

    def record(self, t: float, pose, velocity, user, cmd, reason: str, min_range: float) -> None:
        if self.t0 is None:
            self.t0 = float(t)
        self.steps.append({"t": float(t), "x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[2]),
                           "v_odom": float(velocity[0]), "w_odom": float(velocity[1]),
                           "user_v": float(user[0]), "user_w": float(user[1]), "cmd_v": float(cmd[0]), "cmd_w": float(cmd[1]),
                           "reason": str(reason), "min_range_m": float(min_range), "bumper": bool(self._bumper)})

    def episode_row(self, completed: bool = True) -> dict:
        s = self.steps
        n = len(s)
        dur = (s[-1]["t"] - s[0]["t"]) if n > 1 else 0.0
        ranges = [r["min_range_m"] for r in s if math.isfinite(r["min_range_m"])]
        moving = [r for r in s if r["reason"] == "ok"]
        agree = [math.exp(-math.hypot(r["user_v"] - r["cmd_v"] / self.v_max, r["user_w"] - r["cmd_w"] / self.w_max)) for r in moving]
        collisions = len(self.bumper_events)
        return {
            "scenario": self.course, "episode": self.run, "success": bool(completed and collisions == 0),
            "goals_reached": 1 if completed else 0, "n_goals": 1, "collisions": collisions, "steps": n, "time_s": dur,
            "reward": float("nan"), "mean_clearance_m": float(np.mean(ranges)) if ranges else float("nan"),
            "min_clearance_m": float(np.min(ranges)) if ranges else float("nan"),
            "participant": self.participant, "run": self.run, "assistance": self.assistance,
            "agreeability": float(np.mean(agree)) if agree else float("nan"),
            "zero_commands": sum(1 for r in s if r["reason"] != "ok"),
            "safety_stops": sum(1 for r in s if r["reason"].startswith("safety stop")),
        }

    def finish(self, out_dir: str | Path, completed: bool = True, extra: dict | None = None) -> Path:
        """Write the run (JSON + steps CSV) under ``out_dir/runs`` and refresh the trial tables."""
        out = Path(out_dir)
        runs = out / "runs"
        runs.mkdir(parents=True, exist_ok=True)
        stem = f"p{self.participant:03d}_run{self.run}"
        row = self.episode_row(completed)
        rec = {"site": self.site, "row": row, "bumper_events": self.bumper_events, "extra": extra or {}, "steps": self.steps}
        path = runs / f"{stem}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(rec, allow_nan=True))
        tmp.replace(path)
        with open(runs / f"{stem}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=STEP_COLUMNS)
            w.writeheader()
            w.writerows(self.steps)
        write_trial_tables(out, latency=(extra or {}).get("latency"))
        return path


def load_runs(out_dir: str | Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((Path(out_dir) / "runs").glob("*.json"))]


def write_trial_tables(out_dir: str | Path, latency: dict | None = None) -> list[dict]:
    """All runs of a trial folder -> wcrl.evaluate's tables (one summary row per condition)."""
    from wcrl.evaluate import summarise, write_tables

    recs = load_runs(out_dir)
    if not recs:
        return []
    rows = [r["row"] for r in recs]
    site = recs[0].get("site", "real_robot")
    summary = []
    for assist in (True, False):
        sel = [r for r in rows if bool(r["assistance"]) == assist]
        if sel:
            summary.append(summarise(sel, site, "assist" if assist else "none"))
    lat = latency or {"p50_ms": float("nan"), "p99_ms": float("nan"), "rate_hz": float("nan")}
    lat = {"p50_ms": float(lat.get("p50_ms", float("nan"))), "p99_ms": float(lat.get("p99_ms", float("nan"))),
           "rate_hz": float(lat.get("rate_hz", float("nan")))}
    write_tables(summary, rows, Path(out_dir), lat)
    return summary


def record_sim_run(out_dir: str | Path, participant: int, run: int, assistance: bool, row: dict, steps: Sequence[dict],
                   *, v_max: float, w_max: float, course: str, site: str = "simulator", extra: dict | None = None) -> Path:
    """Record a simulator run as a trial run: every step of ``steps`` (the rows of
    :func:`wcrl.interfaces.teleop.run_teleop`: ``t_s``, pose, odometry ``v`` / ``w``, the user's and the
    sent command normalised, ``clearance``, ``crash``) into a :class:`RunRecorder` (a crash is the bumper:
    collisions are its rising edges; clearance is the min range), then :meth:`RunRecorder.finish`.
    ``completed``: every subgoal reached. ``extra`` gets the simulator's own fields (subgoals reached,
    distance travelled, how the run ended, the exact time) next to the caller's."""
    rec = RunRecorder(participant, run, assistance, course=course, site=site, v_max=v_max, w_max=w_max)
    for s in steps:
        rec.bumper(bool(s["crash"]), float(s["t_s"]))
        rec.record(float(s["t_s"]), (s["x"], s["y"], s["yaw"]), (s["v"], s["w"]), (s["user_v"], s["user_w"]),
                   (float(s["cmd_v"]) * v_max, float(s["cmd_w"]) * w_max), "ok", float(s["clearance"]))
    xy = np.asarray(row.get("xy", [[s["x"], s["y"]] for s in steps]), dtype=float).reshape(-1, 2)
    dist = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0.0
    completed = int(row["goals_reached"]) >= int(row["n_goals"])
    sim = {"goals_reached": int(row["goals_reached"]), "n_goals": int(row["n_goals"]), "end": row.get("end"),
           "distance_m": round(dist, 3), "sim_time_s": float(row["time_s"]), "completed": completed}
    return rec.finish(out_dir, completed=completed, extra={**sim, **(extra or {})})
