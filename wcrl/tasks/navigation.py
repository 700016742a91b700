"""The navigation task on the simulator (Sec. 3.4.1, 3.5.1; Sec. 4.5.1 for the arena).

Owns what the simulator does not know: the current scenario and subgoal, how episodes start
(training resets with a random scenario, subgoal and start pose; evaluation resets from a
scenario's start), the goal terms of the observation (distance and Algorithm 3 heading
difference), the reward (:mod:`wcrl.tasks.rewards`) and the terminal states:

- crash: chassis bumper contact, or any range reading below ``crash_range`` -> terminated;
- overturn: |roll| or |pitch| above ``overturn_deg`` -> terminated;
- last subgoal of the scenario reached -> terminated (success);
- stuck: moved less than ``stuck_distance`` and turned less than ``stuck_yaw`` over
  ``stuck_steps`` steps -> terminated with ``reward.stuck_reward`` (-50) as the step's reward, so that
  standing still is no cheap way out of a hard spot (docs/decisions.md, "Stuck ends the episode");
  ``stuck_terminates: false`` restores the earlier rule (truncated, values bootstrap through it);
- ``max_steps`` (from the world file unless overridden) -> truncated.

Worlds: one world file, or a :class:`WorldMix` (``train.worlds``): each chair draws its world from
a weighted mix of world files and the procedural generator (:mod:`wcrl.sim.generator`) every
``regenerate_every`` episodes; in a generated world an episode starts at a random free pose and
chains the generator's reachable goals.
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
from ..sim.world import World
from .rewards import RewardConfig, autonomous_reward, shared_control_reward


@dataclass
class WorldMix:
    """Worlds a chair draws from (``train.worlds``, e.g. ``{procedural: 0.7, wst_train: 0.3}``):
    ``entries`` are (name, weight, :class:`World` or :class:`~wcrl.sim.generator.GeneratorConfig`);
    a chair redraws every ``regenerate_every`` episodes (a generator entry builds a new world)."""

    entries: list
    regenerate_every: int = 20

    def __post_init__(self):
        if not self.entries:
            raise ValueError("train.worlds is empty: give at least one world and its weight")
        w = [float(e[1]) for e in self.entries]
        if any(not math.isfinite(v) or v < 0 for v in w) or not any(v > 0 for v in w):
            raise ValueError(f"train.worlds weights must be finite numbers >= 0, one > 0, got "
                             f"{ {e[0]: e[1] for e in self.entries} }")
        if not (isinstance(self.regenerate_every, int) and self.regenerate_every >= 1):
            raise ValueError(f"regenerate_every must be an integer >= 1, got {self.regenerate_every!r}")
        self.p = np.asarray(w) / sum(w)

    def draw(self, rng: np.random.Generator):
        """(name, World or GeneratedWorld) for the next ``regenerate_every`` episodes."""
        from ..sim.generator import GeneratorConfig, generate_world

        name, _, src = self.entries[int(rng.choice(len(self.entries), p=self.p))]
        if isinstance(src, GeneratorConfig):
            return name, generate_world(src, rng)
        return name, src


#: start-distribution experiments removed on 2026-12-17 (hand-over and mid-turn starts, starts before the
#: previous subgoal, scenario / subgoal weights, scenario-start probability: the procedural worlds and the
#: sized lift replaced them, docs/decisions.md) and on 2026-12-24 (``start_sampling=failure``, segments drawn
#: by their failure rate: no gain at the lift in two runs, docs/decisions.md "Where the lift is handed over";
#: ``start_at_handover``, starts from the previous goal circle's entry: no gain in 650k steps, the same section).
#: Stored configs of older checkpoints still carry them: they are dropped on load (they only shaped training
#: starts, never what a policy sees or does).
REMOVED_TASK_KEYS = frozenset({
    "start_before_previous", "handover_start_p", "handover_pool_size", "turn_start_p", "turn_start_min_deg",
    "turn_start_jitter", "train_scenario_weights", "train_subgoal_weights", "train_scenario_start_p",
    "start_sampling", "start_priority_mix", "start_priority_window", "start_at_handover",
})


def check_removed_action_repeat(task_cfg, source: str | None = None) -> None:
    """The decision-period experiment (``task.action_repeat``: one decision held for k control periods) was
    removed on 2026-12-17 (docs/decisions.md "Two experiments on why Sc.2 is not learnt"). A stored config's
    ``action_repeat: 1`` (every checkpoint written while it existed) is the 20 Hz every policy runs at and
    passes; k > 1 was a policy trained to decide every k periods, which nothing here runs as trained: a
    ``ValueError`` naming the removed option."""
    value = task_cfg.get("action_repeat", 1) if task_cfg is not None else 1
    if value is not None and value != 1:
        where = f"{source}: " if source else ""
        raise ValueError(f"{where}task.action_repeat={value!r}: the option was removed (the 5 Hz decision-period "
                         "experiment, docs/decisions.md); only configs with action_repeat 1 (20 Hz) still load")


_DROPPED_ON_LOAD = REMOVED_TASK_KEYS | {"action_repeat"}  # action_repeat: 1 only (check_removed_action_repeat)


@dataclass
class TaskConfig:
    reset_mode: str = "train"  # train (random scenario/subgoal/start) | eval (scenario start, in order)
    scenario: str | None = None  # eval: the scenario to run (default: the first)
    crash_range: float = 0.05  # m from the chassis; a range below it is a crash (docs/thesis_notes.md §3)
    overturn_deg: float = 30.0
    stuck_steps: int = 100
    stuck_distance: float = 0.05
    stuck_yaw: float = 0.1
    stuck_terminates: bool = True  # stuck ends the episode with reward.stuck_reward (False: truncated)
    max_steps: int | None = None  # None: the world's max_steps
    pose_source: str = "odometry"  # odometry | ground_truth: pose used for the goal observation
    start_lateral_jitter: float = 0.15  # m, training start poses
    start_yaw_jitter_deg: float = 30.0
    start_goal_clearance: float = 1.0  # m: a training start lies at least this far before its subgoal
    arena_clearance: float = 0.9  # m: start and goals this far from arena obstacles
    eval_start_jitter: float = 0.0  # m: eval resets move the scenario start by up to this (x and y)
    eval_yaw_jitter_deg: float = 0.0  # eval resets turn the start by up to this
    scenario_weights: dict[str, float] | None = None  # training resets draw the scenario by these weights
    #   (names of the world's scenarios, ``train: false`` ones included); None: its ``train: true`` ones uniformly

    @classmethod
    def from_mapping(cls, cfg):
        if cfg is not None and any(k in cfg for k in _DROPPED_ON_LOAD):  # checkpoints written before the removals
            check_removed_action_repeat(cfg)
            cfg = {k: v for k, v in dict(cfg).items() if k not in _DROPPED_ON_LOAD}
        out = dataclass_from_mapping(cls, cfg, "task")
        if out.reset_mode not in ("train", "eval"):
            raise ValueError(f"unknown reset_mode {out.reset_mode!r}; expected 'train' or 'eval'")
        if out.pose_source not in ("odometry", "ground_truth"):
            raise ValueError(f"unknown pose_source {out.pose_source!r}; expected 'odometry' or 'ground_truth'")
        if out.stuck_steps < 1:
            raise ValueError("stuck_steps must be >= 1")
        if out.scenario_weights is not None:
            out.scenario_weights = _check_scenario_weights(out.scenario_weights)
        return out


def _check_scenario_weights(weights) -> dict[str, float]:
    """``task.scenario_weights`` as a plain ``{name: weight}``: finite weights >= 0, at least one > 0."""
    if not hasattr(weights, "items"):
        raise ValueError(f"task.scenario_weights must map scenario names to weights, got {weights!r}")
    out = {}
    for name, w in weights.items():
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0:
            raise ValueError(f"task.scenario_weights[{name!r}] must be a finite number >= 0, got {w!r}")
        out[str(name)] = float(w)
    if sum(out.values()) <= 0:  # also the empty mapping
        raise ValueError(f"task.scenario_weights needs at least one weight > 0, got {dict(out)}")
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

    def __init__(self, sim: WheelchairSim, task: TaskConfig | None = None, reward: RewardConfig | None = None,
                 worlds: WorldMix | None = None):
        self.sim = sim
        self.cfg = task or TaskConfig()
        self.reward_cfg = reward or RewardConfig()
        self.rng = sim.rng
        self.worlds = worlds
        self.world_name = sim.world.name
        self.range_keys = list(sim.layouts)
        self._episodes = 0
        self._generated = None  # the GeneratedWorld the chair is in, if any
        self.start_pose: Pose2D | None = None  # set_start: evaluation resets start here (no jitter)
        self._bind_world(sim.world)
        if self.cfg.scenario is not None and worlds is None:
            self.world.scenario(self.cfg.scenario)  # raises with the list of names

    def _bind_world(self, world: World, generated=None) -> None:
        """Make ``world`` the chair's world: scenario lists, training probabilities and caches."""
        self.world = world
        self._generated = generated
        self.max_steps = self.cfg.max_steps or world.max_steps
        self._train_scenarios, self._train_p = self._training_draw(world, generated)
        self.scenario: Scenario = world.scenarios[0]
        self.subgoals: list[tuple[float, float]] = list(self.scenario.subgoals)
        self.index = 0
        self._ranges: dict[tuple[str, int], tuple[float, float, float]] = {}

    def _training_draw(self, world: World, generated) -> tuple[list[Scenario], np.ndarray | None]:
        """The scenarios training resets draw from and their probabilities (``None``: uniform). With
        ``task.scenario_weights``, a declarative world that holds every named scenario draws them by weight;
        one that holds none of them (another world of ``train.worlds``, a generated one) keeps its
        ``train: true`` scenarios; one that holds only some raises, naming the missing ones."""
        default = [s for s in world.scenarios if s.train] or list(world.scenarios)
        weights = self.cfg.scenario_weights
        if not weights or generated is not None or world.procedural is not None:
            return default, None
        names = [s.name for s in world.scenarios]
        missing = [n for n in weights if n not in names]
        if len(missing) == len(weights) and self.worlds is not None:
            return default, None
        if missing:
            raise ValueError(f"task.scenario_weights names {missing}, not scenarios of world {world.name!r} "
                             f"(its scenarios: {names})")
        chosen = [world.scenario(n) for n, w in weights.items() if w > 0]
        p = np.array([weights[s.name] for s in chosen], dtype=float)
        return chosen, p / p.sum()

    def _maybe_switch_world(self) -> None:
        """Every ``regenerate_every`` episodes, draw this chair's world from the mix (rebuilding its
        simulator when the world changes)."""
        mix = self.worlds
        if mix is None or (self._episodes % mix.regenerate_every != 0 and self._episodes > 0):
            return
        try:
            name, src = mix.draw(self.rng)
        except RuntimeError as exc:  # a generator that found no valid layout: stay in the current world
            import warnings

            warnings.warn(f"{exc}; chair stays in world {self.world_name!r}", RuntimeWarning, stacklevel=2)
            return
        world = getattr(src, "world", src)
        self.sim.set_world(world)
        self.world_name = name
        self._bind_world(world, src if world is not src else None)

    # ------------------------------------------------------------------ resets
    def set_scenario(self, name: str | int | None) -> None:
        """Evaluation scenario for the following resets (``reset_mode='eval'``)."""
        self.cfg.scenario = None if name is None else self.world.scenario(name).name

    def set_start(self, pose: Pose2D | None) -> None:
        """Evaluation resets (``reset_mode='eval'``) start at ``pose`` instead of the scenario's start, without
        the evaluation jitter, toward the scenario's subgoals in order (``None``: the scenario's start again).
        A probe of a policy or its critic at chosen poses (``python -m wcrl.reproduce value_map``); a pose that
        overlaps an obstacle raises ``ValueError``."""
        if pose is not None:
            x, y, yaw = (pose.x, pose.y, pose.yaw) if isinstance(pose, Pose2D) else pose
            pose = Pose2D(float(x), float(y), float(yaw))
            if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
                raise ValueError(f"start pose ({pose.x}, {pose.y}, {pose.yaw}) is not finite")
            if not self.sim.pose_is_free(pose):
                raise ValueError(f"start pose ({pose.x:.3f}, {pose.y:.3f}, {math.degrees(pose.yaw):.1f} deg) overlaps "
                                 f"an obstacle of world {self.world.name!r}")
        self.start_pose = pose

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
        self._ranges[key] = (lo, hi, s_prev)
        return self._ranges[key]

    def train_start(self, scenario: Scenario, k: int) -> tuple[Pose2D, float]:
        """A training start for subgoal ``k`` (Sec. 3.5.1) and its arc length along the reference path:
        a point of the path between subgoal k-1 and ``start_goal_clearance`` before subgoal k, moved
        sideways by up to ``start_lateral_jitter`` and turned by up to ``start_yaw_jitter_deg``; the
        first free one of 20 draws (else the scenario start, or subgoal k-1 on the path).
        ``python -m wcrl.reproduce training_starts`` checks that the scripted driver recovers from them."""
        path = list(scenario.path)
        lo, hi, s_prev = self._start_range(scenario, k)
        for _ in range(20):
            s = float(self.rng.uniform(lo, hi)) if hi > lo else lo
            x, y, tangent = point_along(path, s)
            lateral = float(self.rng.uniform(-1, 1)) * self.cfg.start_lateral_jitter
            yaw = tangent + math.radians(float(self.rng.uniform(-1, 1)) * self.cfg.start_yaw_jitter_deg)
            pose = Pose2D(x - math.sin(tangent) * lateral, y + math.cos(tangent) * lateral, yaw)
            if self.sim.pose_is_free(pose):
                return pose, s
        if k == 0:
            return scenario.start, 0.0
        x, y, tangent = point_along(path, s_prev)
        return Pose2D(x, y, tangent), s_prev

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
        self._maybe_switch_world()
        if self._generated is not None:
            scenario, pose = self._generated.episode(self.rng, self.sim.pose_is_free)
            k = 0
        elif self.world.procedural is not None:
            scenario, pose = self._arena_episode()
            k = 0
        elif self.cfg.reset_mode == "train":  # Sec. 3.5.1: a random scenario, subgoal and start pose along the track
            if self._train_p is None:
                scenario = self._train_scenarios[int(self.rng.integers(len(self._train_scenarios)))]
            else:
                scenario = self._train_scenarios[int(self.rng.choice(len(self._train_scenarios), p=self._train_p))]
            k = int(self.rng.integers(len(scenario.subgoals)))
            pose, _ = self.train_start(scenario, k)
        else:
            scenario = self.world.scenario(self.cfg.scenario) if self.cfg.scenario else self.world.scenarios[0]
            k, pose = 0, (self.start_pose if self.start_pose is not None else self._jittered(scenario.start))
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
        stuck_end = stuck and cfg.stuck_terminates and not (crash or overturn or finished)
        if stuck_end:
            reward = rcfg.stuck_reward
        terminated = crash or overturn or finished or stuck_end
        truncated = (not terminated) and (stuck or self.steps >= self.max_steps)
        self.goal_obs = self._goal_obs(reading)
        return StepResult(reward, terminated, truncated, goal_reached, crash, self.goal_obs, clearance, self.index)
