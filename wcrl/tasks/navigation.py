"""The navigation task on the simulator (Sec. 3.4.1, 3.5.1; Sec. 4.5.1 for the arena).

Owns what the simulator does not know: the current scenario and subgoal, how episodes start
(training resets with a random scenario, subgoal and start pose; evaluation resets from a
scenario's start), the goal terms of the observation (distance and Algorithm 3 heading
difference), the reward (:mod:`wcrl.tasks.rewards`) and the terminal states:

- crash: chassis bumper contact, or any range reading below ``crash_range`` -> terminated;
- overturn: |roll| or |pitch| above ``overturn_deg`` -> terminated;
- last subgoal of the scenario reached -> terminated (success);
- stuck: moved less than ``stuck_distance`` and turned less than ``stuck_yaw`` over
  ``stuck_steps`` steps -> truncated (the state is not absorbing, so values bootstrap through it);
- ``max_steps`` (from the world file unless overridden) -> truncated.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..options import dataclass_from_mapping
from ..geometry import heading_difference, point_along
from ..sim.procedural import sample_free_point
from ..sim.simulator import WheelchairSim
from ..sim.world import Pose2D, Scenario
from .rewards import RewardConfig, autonomous_reward, shared_control_reward


@dataclass
class TaskConfig:
    reset_mode: str = "train"  # train (random scenario/subgoal/start) | eval (scenario start, in order)
    scenario: str | None = None  # eval: the scenario to run (default: the first)
    crash_range: float = 0.05  # m from the chassis; a range below it is a crash (THESIS_NOTES 3)
    overturn_deg: float = 30.0
    stuck_steps: int = 100
    stuck_distance: float = 0.05
    stuck_yaw: float = 0.1
    max_steps: int | None = None  # None: the world's max_steps
    pose_source: str = "odometry"  # odometry | ground_truth: pose used for the goal observation
    start_lateral_jitter: float = 0.15  # m, training start poses
    start_yaw_jitter_deg: float = 30.0
    start_goal_clearance: float = 1.0  # m: a training start lies at least this far before its subgoal
    # m: a training start for subgoal k > 0 may also lie up to this far *before* subgoal k-1 along the
    # path, i.e. inside k-1's goal circle, where k becomes current in a whole-scenario episode (0: from
    # k-1 on, as before). The goal radius (0.5 m) covers those hand-over states.
    start_before_previous: float = 0.0
    # probability that a training episode drawn to start before subgoal k > 0 starts instead from
    # a *hand-over pose*: one where this env's chair itself reached subgoal k-1 in an earlier
    # training episode (a pool of the last ``handover_pool_size`` per scenario and subgoal, kept in
    # memory, not in checkpoints: it refills within a few episodes). Those poses are where a
    # whole-scenario episode hands over to subgoal k, often off the reference path and mid-turn,
    # which the path-based starts never show. 0: off (as before); no pose pooled yet: a path start.
    handover_start_p: float = 0.0
    handover_pool_size: int = 256
    # probability that a training start for subgoal k is placed at a *turn in place* of the reference
    # path (a vertex where the path turns by at least ``turn_start_min_deg`` within 0.25 m: on the WST
    # track Sc.1's bay, Sc.2's lift and the turn before the desk) with its heading drawn uniformly
    # along that turn, i.e. mid-turn:
    # the path starts place the chair on the path's straight stretches with their tangent, so a
    # 180-degree turn in the lift is never started part-done (a reverse curriculum over the turn).
    # Position moved by up to ``turn_start_jitter`` (x and y). Only subgoals whose start range holds
    # such a turn; others keep their path starts. 0: off (as before).
    turn_start_p: float = 0.0
    turn_start_min_deg: float = 100.0
    turn_start_jitter: float = 0.05
    arena_clearance: float = 0.9  # m: start and goals this far from arena obstacles
    eval_start_jitter: float = 0.0  # m: eval resets move the scenario start by up to this (x and y)
    eval_yaw_jitter_deg: float = 0.0  # eval resets turn the start by up to this
    # training resets draw a scenario with these relative weights ({name: weight}; None: uniform).
    # Scenarios left out get weight 0. More Sc.2 episodes = more practice at its doors and lift.
    train_scenario_weights: dict | None = None
    # and, within a scenario, the subgoal an episode starts before ({name: [one weight per
    # subgoal]}; scenarios left out: uniform). E.g. {sc2: [4, 1, 1, 3, 1]}: more door and lift starts.
    train_subgoal_weights: dict | None = None
    # probability that a training episode starts as an evaluation episode does instead: at the
    # scenario's start pose (moved by eval_start_jitter / eval_yaw_jitter_deg), first subgoal
    train_scenario_start_p: float = 0.0

    @classmethod
    def from_mapping(cls, cfg):
        out = dataclass_from_mapping(cls, cfg, "task")
        if out.reset_mode not in ("train", "eval"):
            raise ValueError(f"unknown reset_mode {out.reset_mode!r}; expected 'train' or 'eval'")
        if out.pose_source not in ("odometry", "ground_truth"):
            raise ValueError(f"unknown pose_source {out.pose_source!r}; expected 'odometry' or 'ground_truth'")
        if out.stuck_steps < 1:
            raise ValueError("stuck_steps must be >= 1")
        if not (isinstance(out.start_before_previous, (int, float)) and 0.0 <= out.start_before_previous < math.inf):
            raise ValueError(f"task.start_before_previous must be a distance >= 0 m, got {out.start_before_previous!r}")
        if not (isinstance(out.handover_start_p, (int, float)) and 0.0 <= out.handover_start_p <= 1.0):
            raise ValueError(f"task.handover_start_p must be a probability in [0, 1], got {out.handover_start_p!r}")
        if not (isinstance(out.handover_pool_size, int) and out.handover_pool_size >= 1):
            raise ValueError(f"task.handover_pool_size must be an integer >= 1, got {out.handover_pool_size!r}")
        if out.train_scenario_weights is not None:
            w = {str(k): v for k, v in dict(out.train_scenario_weights).items()}
            bad = {k: v for k, v in w.items() if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0}
            if bad:
                raise ValueError(f"task.train_scenario_weights must be finite numbers >= 0, got {bad}")
            if not any(v > 0 for v in w.values()):
                raise ValueError(f"task.train_scenario_weights gives no scenario a positive weight: {w}")
            out.train_scenario_weights = w
        if not (isinstance(out.turn_start_p, (int, float)) and 0.0 <= out.turn_start_p <= 1.0):
            raise ValueError(f"task.turn_start_p must be a probability in [0, 1], got {out.turn_start_p!r}")
        if not (0.0 < out.turn_start_min_deg <= 360.0):
            raise ValueError(f"task.turn_start_min_deg must be in (0, 360], got {out.turn_start_min_deg!r}")
        if out.turn_start_jitter < 0:
            raise ValueError(f"task.turn_start_jitter must be >= 0, got {out.turn_start_jitter!r}")
        if not (isinstance(out.train_scenario_start_p, (int, float)) and 0.0 <= out.train_scenario_start_p <= 1.0):
            raise ValueError(f"task.train_scenario_start_p must be a probability in [0, 1], got {out.train_scenario_start_p!r}")
        if out.train_subgoal_weights is not None:
            sw = {}
            for name, ws in dict(out.train_subgoal_weights).items():
                try:
                    ws = [float(v) for v in ws]
                except (TypeError, ValueError):
                    raise ValueError(f"task.train_subgoal_weights[{name!r}] must be a list of numbers (one per subgoal), got {ws!r}") from None
                if not ws or any(not math.isfinite(v) or v < 0 for v in ws) or not any(v > 0 for v in ws):
                    raise ValueError(f"task.train_subgoal_weights[{name!r}] must be finite numbers >= 0, one > 0, got {ws}")
                sw[str(name)] = ws
            out.train_subgoal_weights = sw
        return out


@dataclass
class StepResult:
    reward: float
    terminated: bool
    truncated: bool
    goal_reached: bool
    crash: bool
    goal: np.ndarray  # [distance, heading difference]
    clearance: float
    subgoal_index: int  # current subgoal = subgoals reached so far in an eval episode


class NavigationTask:
    """Subgoal progression, resets, reward and termination over a :class:`WheelchairSim`."""

    def __init__(self, sim: WheelchairSim, task: TaskConfig | None = None, reward: RewardConfig | None = None):
        self.sim = sim
        self.world = sim.world
        self.cfg = task or TaskConfig()
        self.reward_cfg = reward or RewardConfig()
        self.rng = sim.rng
        self.max_steps = self.cfg.max_steps or self.world.max_steps
        self.range_keys = list(sim.layouts)
        if self.cfg.scenario is not None:
            self.world.scenario(self.cfg.scenario)  # raises with the list of names
        self._train_scenarios = [s for s in self.world.scenarios if s.train] or list(self.world.scenarios)
        self._train_p = self._scenario_probabilities(self.cfg.train_scenario_weights)
        self._subgoal_p = self._subgoal_probabilities(self.cfg.train_subgoal_weights)
        self.scenario: Scenario = self.world.scenarios[0]
        self.subgoals: list[tuple[float, float]] = list(self.scenario.subgoals)
        self.index = 0
        self._episodes = 0
        # (scenario name, subgoal k) -> poses (x, y, yaw) where subgoal k-1 was reached in training
        self._handover: dict[tuple[str, int], deque] = {}
        self.handover_starts = 0  # training resets that started from a pooled hand-over pose
        self.turn_starts = 0  # training resets that started mid-turn (turn_start_p)
        self._ranges: dict[tuple[str, int], tuple[float, float, float]] = {}
        self._turns: dict[tuple[str, int], list] = {}

    def _scenario_probabilities(self, weights: dict | None) -> np.ndarray | None:
        """Probabilities of the training scenarios from ``train_scenario_weights`` (None: uniform)."""
        if weights is None or self.world.procedural is not None:
            return None
        names = [s.name for s in self._train_scenarios]
        unknown = sorted(set(weights) - set(names))
        if unknown:
            raise ValueError(f"task.train_scenario_weights names {unknown}, not training scenarios of world "
                             f"{self.world.name!r}; known: {names}")
        w = np.array([float(weights.get(n, 0.0)) for n in names])  # > 0 somewhere: TaskConfig checked it
        return w / w.sum()

    def _subgoal_probabilities(self, weights: dict | None) -> dict[str, np.ndarray]:
        """Per-scenario probabilities of the subgoal a training episode starts before
        (``train_subgoal_weights``; scenarios not named: uniform)."""
        if not weights or self.world.procedural is not None:
            return {}
        by_name = {s.name: s for s in self._train_scenarios}
        out = {}
        for name, w in weights.items():
            if name not in by_name:
                raise ValueError(f"task.train_subgoal_weights names {name!r}, not a training scenario of world "
                                 f"{self.world.name!r}; known: {sorted(by_name)}")
            n = len(by_name[name].subgoals)
            if len(w) != n:
                raise ValueError(f"task.train_subgoal_weights[{name!r}] has {len(w)} weights; scenario {name!r} "
                                 f"of world {self.world.name!r} has {n} subgoals")
            out[name] = np.asarray(w) / float(np.sum(w))
        return out

    # ------------------------------------------------------------------ resets
    def _draw(self, n: int, p: np.ndarray | None) -> int:
        """An index in [0, n) from the task's generator: uniform, or with probabilities ``p``."""
        return int(self.rng.integers(n)) if p is None else int(self.rng.choice(n, p=p))

    def set_scenario(self, name: str | int | None) -> None:
        """Evaluation scenario for the following resets (``reset_mode='eval'``)."""
        self.cfg.scenario = None if name is None else self.world.scenario(name).name

    def _start_range(self, scenario: Scenario, k: int) -> tuple[float, float, float]:
        """Arc-length range [lo, hi] of the reference path where training starts for subgoal k lie, and
        the arc length of subgoal k-1 (0 for k = 0)."""
        key = (scenario.name, k)
        if key in self._ranges:
            return self._ranges[key]
        path = list(scenario.path)
        goal = scenario.subgoals[k]
        # arc-length positions of the subgoals along the reference path
        def arc_of(p):
            s, best, best_s = 0.0, math.inf, 0.0
            for a, b in zip(path[:-1], path[1:]):
                if math.dist(a, p) < best:
                    best, best_s = math.dist(a, p), s
                s += math.dist(a, b)
            if math.dist(path[-1], p) < best:
                best_s = s
            return best_s
        s_goal = arc_of(goal)
        s_prev = arc_of(scenario.subgoals[k - 1]) if k > 0 else 0.0
        if k > 0 and s_prev >= s_goal:  # a path that revisits a point: search after the previous goal
            s_prev = 0.0
        lo, hi = s_prev, max(s_prev, s_goal - self.cfg.start_goal_clearance)
        if k > 0:  # the hand-over states inside subgoal k-1's circle (start_before_previous)
            lo = max(0.0, s_prev - float(self.cfg.start_before_previous))
        self._ranges[key] = (lo, hi, s_prev)
        return self._ranges[key]

    def _sample_train_start(self, scenario: Scenario, k: int) -> Pose2D:
        path = list(scenario.path)
        lo, hi, s_prev = self._start_range(scenario, k)
        for _ in range(20):
            s = float(self.rng.uniform(lo, hi)) if hi > lo else lo
            x, y, tangent = point_along(path, s)
            lateral = float(self.rng.uniform(-1, 1)) * self.cfg.start_lateral_jitter
            yaw = tangent + math.radians(float(self.rng.uniform(-1, 1)) * self.cfg.start_yaw_jitter_deg)
            pose = Pose2D(x - math.sin(tangent) * lateral, y + math.cos(tangent) * lateral, yaw)
            if self.sim.pose_is_free(pose):
                return pose
        if k == 0:
            return scenario.start
        x, y, tangent = point_along(path, s_prev)
        return Pose2D(x, y, tangent)

    def path_turns(self, scenario: Scenario, k: int) -> list[tuple[float, float, float, float]]:
        """The turns in place of ``scenario``'s reference path inside subgoal k's start range:
        (x, y, heading in, signed turn) per vertex where the path turns by at least
        ``turn_start_min_deg`` within 0.25 m (a 180-degree turn drawn as two vertices counts once, at
        the first)."""
        key = (scenario.name, k)
        if key in self._turns:
            return self._turns[key]
        path = list(scenario.path)
        arcs, headings = [0.0], []
        for a, b in zip(path[:-1], path[1:]):
            arcs.append(arcs[-1] + math.dist(a, b))
            headings.append(math.atan2(b[1] - a[1], b[0] - a[0]))
        bend = [0.0] + [math.atan2(math.sin(h1 - h0), math.cos(h1 - h0)) for h0, h1 in zip(headings[:-1], headings[1:])]
        lo, hi, _ = self._start_range(scenario, k)
        out, i, min_turn = [], 1, math.radians(self.cfg.turn_start_min_deg)
        while i < len(path) - 1:
            j, total = i, 0.0
            while j < len(path) - 1 and arcs[j] - arcs[i] <= 0.25:
                total += bend[j]
                j += 1
            if abs(total) >= min_turn and lo <= arcs[i] <= hi + 1e-9:
                out.append((path[i][0], path[i][1], headings[i - 1], total))
                i = j
            else:
                i += 1
        self._turns[key] = out
        return out

    def _turn_start(self, scenario: Scenario, k: int) -> Pose2D | None:
        """With probability ``turn_start_p``, a pose at one of the turns in place of subgoal k's start
        range (:meth:`path_turns`), heading uniformly along the turn (``None``: no such turn, or no free
        pose found)."""
        p = self.cfg.turn_start_p
        if p <= 0 or self.rng.random() >= p:
            return None
        turns = self.path_turns(scenario, k)
        if not turns:
            return None
        x, y, heading_in, total = turns[int(self.rng.integers(len(turns)))]
        j = self.cfg.turn_start_jitter
        for _ in range(20):
            dx, dy = self.rng.uniform(-1, 1, size=2) * j
            pose = Pose2D(x + float(dx), y + float(dy), heading_in + float(self.rng.uniform(0, 1)) * total)
            if self.sim.pose_is_free(pose, margin=0.0):  # the path's turn spots fit with cm to spare
                self.turn_starts += 1
                return pose
        return None

    def _handover_start(self, scenario: Scenario, k: int) -> Pose2D | None:
        """With probability ``handover_start_p``, a pooled pose where this env reached subgoal k-1
        (``None``: draw a path start instead; also when the pool is empty or the chair placed there
        would touch an obstacle)."""
        p = self.cfg.handover_start_p
        if p <= 0 or k == 0 or self.rng.random() >= p:
            return None
        pool = self.handover_pool(scenario.name, k)
        if not pool:
            return None
        x, y, yaw = pool[int(self.rng.integers(len(pool)))]
        pose = Pose2D(x, y, yaw)
        # margin 0: the chair stood there without contact, often closer than the path starts' 5 cm
        # margin to a wall (in a corridor entrance: what these starts are for)
        if not self.sim.pose_is_free(pose, margin=0.0):
            return None
        self.handover_starts += 1
        return pose

    def handover_pool(self, scenario: str, k: int) -> deque:
        """The pooled (x, y, yaw) where this env's chair reached subgoal k-1 of ``scenario`` in training
        (``handover_start_p`` draws from it; a diagnostic may fill it with poses of its own)."""
        key = (scenario, k)
        if key not in self._handover:
            self._handover[key] = deque(maxlen=self.cfg.handover_pool_size)
        return self._handover[key]

    def _jittered(self, start: Pose2D) -> Pose2D:
        """The scenario start moved by the eval jitter (evaluation over many episodes, Sec. 3.5.2),
        or unchanged when the jitter is zero or the moved pose is not free."""
        j, yj = self.cfg.eval_start_jitter, math.radians(self.cfg.eval_yaw_jitter_deg)
        if j <= 0 and yj <= 0:
            return start
        for _ in range(10):
            dx, dy, dyaw = self.rng.uniform(-1, 1, size=3) * (j, j, yj)
            pose = Pose2D(start.x + float(dx), start.y + float(dy), start.yaw + float(dyaw))
            if self.sim.pose_is_free(pose):
                return pose
        return start

    def _arena_episode(self) -> tuple[Scenario, Pose2D]:
        spec = self.world.procedural
        if self.sim.arena is None or self._episodes % spec.respawn_every == 0:
            self.sim.respawn_arena()
        arena = self.sim.arena
        c = self.cfg.arena_clearance
        sx, sy = sample_free_point(spec, arena, c, self.rng)
        goals = []
        for _ in range(spec.n_goals):
            goals.append(sample_free_point(spec, arena, c, self.rng, avoid=[(sx, sy)] + goals, min_distance=spec.goal_min_distance))
        yaw = float(self.rng.uniform(-math.pi, math.pi))
        start = Pose2D(sx, sy, yaw)
        return Scenario("arena", start, tuple(goals), ((sx, sy),) + tuple(goals), ()), start

    def reset(self) -> dict[str, np.ndarray]:
        """Start an episode; returns the simulator's reading (the task state is updated)."""
        if self.world.procedural is not None:
            scenario, pose = self._arena_episode()
            k = 0
        elif self.cfg.reset_mode == "train":
            scenario = self._train_scenarios[self._draw(len(self._train_scenarios), self._train_p)]
            if self.cfg.train_scenario_start_p > 0 and self.rng.random() < self.cfg.train_scenario_start_p:
                k, pose = 0, self._jittered(scenario.start)
            else:
                k = self._draw(len(scenario.subgoals), self._subgoal_p.get(scenario.name))
                pose = (self._handover_start(scenario, k) or self._turn_start(scenario, k)
                        or self._sample_train_start(scenario, k))
        else:
            scenario = self.world.scenario(self.cfg.scenario) if self.cfg.scenario else self.world.scenarios[0]
            k, pose = 0, self._jittered(scenario.start)
        self._episodes += 1
        self.scenario, self.subgoals, self.index = scenario, list(scenario.subgoals), k
        reading = self.sim.reset(pose)
        self.steps = 0
        self._history = deque(maxlen=self.cfg.stuck_steps + 1)
        self._history.append(reading["true_pose"].copy())
        d = self._true_distance(reading)
        self._prev_d = d
        self._window = deque([d], maxlen=self.reward_cfg.d_min_window + 1)
        self.goal_obs = self._goal_obs(reading)
        return reading

    # ------------------------------------------------------------------ per step
    @property
    def current_goal(self) -> tuple[float, float]:
        return self.subgoals[min(self.index, len(self.subgoals) - 1)]

    def _true_distance(self, reading) -> float:
        g = self.current_goal
        p = reading["true_pose"]
        return math.hypot(g[0] - p[0], g[1] - p[1])

    def _goal_obs(self, reading) -> np.ndarray:
        p = reading["odom_pose"] if self.cfg.pose_source == "odometry" else reading["true_pose"]
        g = self.current_goal
        bearing = math.atan2(g[1] - p[1], g[0] - p[0])
        return np.array([math.hypot(g[0] - p[0], g[1] - p[1]), heading_difference(bearing, float(p[2]))])

    @staticmethod
    def min_range(reading) -> float:
        return float(reading["clearance"][0])

    def step(self, reading: dict[str, np.ndarray]) -> StepResult:
        cfg, rcfg = self.cfg, self.reward_cfg
        self.steps += 1
        d = self._true_distance(reading)
        delta_d = d - self._prev_d
        self._window.append(d)
        window = d - self._window[0] if len(self._window) == self._window.maxlen else None
        clearance = float(reading["clearance"][0])
        roll, pitch = float(reading["imu"][0]), float(reading["imu"][1])
        overturn = max(abs(roll), abs(pitch)) > math.radians(cfg.overturn_deg)
        crash = bool(reading["contact"][0]) or clearance < cfg.crash_range
        goal_reached = (not crash) and d < self.world.goal_radius
        if rcfg.mode == "autonomous":
            reward = autonomous_reward(delta_d, window, clearance, goal_reached, crash or overturn, rcfg)
        else:
            v_norm = float(reading["velocity"][0]) / self.sim.robot.max_linear_speed
            reward = shared_control_reward(clearance, v_norm, crash or overturn, rcfg)
        finished = False
        if goal_reached:
            self.index += 1
            finished = self.index >= len(self.subgoals)
            if not finished:  # new goal: restart the progress terms
                if cfg.handover_start_p > 0 and cfg.reset_mode == "train" and self.world.procedural is None and not overturn:
                    self.handover_pool(self.scenario.name, self.index).append(
                        tuple(float(v) for v in reading["true_pose"][:3]))
                d = self._true_distance(reading)
                self._window = deque([d], maxlen=rcfg.d_min_window + 1)
        self._prev_d = d
        self._history.append(reading["true_pose"].copy())
        stuck = False
        if len(self._history) == self._history.maxlen:
            old, new = self._history[0], self._history[-1]
            moved = math.hypot(new[0] - old[0], new[1] - old[1])
            turned = abs(math.atan2(math.sin(new[2] - old[2]), math.cos(new[2] - old[2])))
            stuck = moved < cfg.stuck_distance and turned < cfg.stuck_yaw
        terminated = crash or overturn or finished
        truncated = (not terminated) and (stuck or self.steps >= self.max_steps)
        self.goal_obs = self._goal_obs(reading)
        return StepResult(reward, terminated, truncated, goal_reached, crash, self.goal_obs, clearance, self.index)
