"""One rollout loop for every driver, and one metric set for every episode.

A *driver* is anything that writes ``action`` into the env's TensorDict: a TorchRL policy (a trained
actor, the safety filter around one, DLAFF, the shared-control passthrough) or, wrapped in
:class:`DriverPolicy`, a non-learned driver with the drivers' interface ``act(pose, front_ranges,
*, velocity=None, subgoal_index=None) -> (v, w)`` (:class:`wcrl.drivers.PathFollower`,
:class:`wcrl.drivers.RandomDriver`, the DWA planner of :mod:`wcrl.baselines.dwa`).

:func:`run_episodes` steps an env with a driver and returns one :class:`Episode` per finished
episode (the per-step rewards, clearances, crashes, subgoal indices, poses, actions):

* an unbatched env runs episode after episode, each from its own ``env.reset()``
  (``before_episode(i)`` may pick the scenario first), until ``done`` or ``max_steps``;
* a natively batched env (``num_envs`` chairs) runs all chairs at once with partial resets
  (``env.step_and_maybe_reset``); episode ``i`` is the ``i``-th to finish, so the set of episodes is
  fixed by the seed.

Each episode keeps the world it ran in (:attr:`Episode.world`, :attr:`Episode.arena`,
:attr:`Episode.scenario`: the chair's ``task.world``, ``sim.arena`` and ``task.scenario`` right after its
reset): with ``world=procedural`` every chair has its own generated building, redrawn every
``regenerate_every`` episodes, and the arena re-samples its obstacles every ``respawn_every`` episodes,
so a trajectory is drawn over its own episode's world only; both draw each episode's start and goals
(:attr:`Episode.route`), which their world's placeholder scenario does not show.

:func:`episode_metrics` is the metric set (:data:`METRICS`) of one episode; every evaluator (the
tables of ``wcrl.evaluate``, ``wcrl.evaluate_shared``, ``wcrl.drive``, the planner job and the
trainer's evaluation) reads its columns from it. ``precision`` is how step values are added up:
``"float32"`` reduces the float32 tensors with torch (the reductions of ``env.rollout`` TensorDicts:
``wcrl.evaluate`` and the trainer), ``"float64"`` adds them step by step in double precision (the
shared-control tables, the drive and the planner job); both keep each tool's published numbers.
"""
from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

if TYPE_CHECKING:
    from ..sim.procedural import ArenaLayout
    from ..sim.world import Scenario, World

__all__ = ["DriverPolicy", "Episode", "run_episodes", "episode_metrics", "end_reason", "METRICS", "latency"]

#: the metric set of :func:`episode_metrics`
METRICS = ("steps", "time_s", "step_ratio", "goals_reached", "n_goals", "goal_success", "full_success", "crash",
           "collisions", "reward", "mean_clearance_m", "min_clearance_m", "end", "agreeability", "safety_stops")

#: the per-step keys an :class:`Episode` keeps (those the env provides): from ``next`` ...
NEXT_KEYS = ("reward", "clearance", "crash", "subgoal_index", "true_pose", "imu")
#: ... and from the step's input (what the driver decided on)
ROOT_KEYS = ("action", "user_action", "safety_stop")


class DriverPolicy(TensorDictModuleBase):
    """A non-learned driver as a TorchRL policy: ``action = driver.act(pose, front_ranges, ...)``.

    ``pose``: ``true_pose`` (ground truth, as the drivers and planners are specified);
    ``front_ranges``: ``range_key``'s readings at ``front`` (:func:`wcrl.drivers.front_slice`);
    ``velocity`` and ``subgoal_index`` are passed when ``act`` takes them (the DWA planner).
    ``reset()`` resets the driver (called by :func:`run_episodes` after each env reset); with
    ``time_decisions`` every ``act`` call's wall time is appended to :attr:`times` (seconds)."""

    def __init__(self, driver, range_key: str = "sonar", front: slice | None = None, time_decisions: bool = False):
        super().__init__()
        self.driver = driver
        self.range_key = range_key
        self.front = slice(None) if front is None else front
        params = inspect.signature(driver.act).parameters
        self._velocity = "velocity" in params
        self._subgoal = "subgoal_index" in params
        self.in_keys = ["true_pose", range_key] + (["velocity"] if self._velocity else []) + (["subgoal_index"] if self._subgoal else [])
        self.out_keys = ["action"]
        self.time_decisions = time_decisions
        self.times: list[float] = []

    def reset(self) -> None:
        self.driver.reset()

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        kw = {}
        if self._velocity:
            kw["velocity"] = td["velocity"].numpy()
        if self._subgoal:
            kw["subgoal_index"] = int(td["subgoal_index"])
        pose, front = td["true_pose"].numpy(), td[self.range_key][self.front].numpy()
        t0 = time.perf_counter()
        action = self.driver.act(pose, front, **kw)
        if self.time_decisions:
            self.times.append(time.perf_counter() - t0)
        td.set("action", torch.as_tensor(action, dtype=torch.float32))
        return td


@dataclass
class Episode:
    """One finished episode: per-step values (dim 0 = step, the env's own shapes and dtypes; the
    values after each step), the pose it started from, its number of subgoals and the world it ran in
    (the objects themselves, shared by the episodes of one world: compare them with ``is``) with the
    scenario it ran."""

    index: int  # the i-th episode to finish
    env_index: int  # the chair it ran on (0 for an unbatched env)
    n_goals: int
    start_pose: torch.Tensor  # [3] true pose after the reset
    next: dict[str, torch.Tensor]  # NEXT_KEYS -> [T, ...]
    root: dict[str, torch.Tensor] = field(default_factory=dict)  # ROOT_KEYS the driver wrote / saw -> [T, ...]
    terminated: bool = False
    truncated: bool = False
    world: World | None = None  # the chair's World (a generated building: its own object per generation)
    arena: ArenaLayout | None = None  # the arena's obstacles of the episode (world.procedural), else None
    scenario: Scenario | None = None  # the task's scenario: one of world.scenarios, or the episode's own
    #   (a generated building and the arena draw a start and goals per episode)

    @property
    def steps(self) -> int:
        return int(self.next["reward"].shape[0])

    @property
    def xy(self) -> np.ndarray:
        """(x, y) after each step [T, 2]."""
        return self.next["true_pose"].reshape(self.steps, -1)[:, :2].numpy()

    @property
    def path_xy(self) -> np.ndarray:
        """(x, y) from the start pose on [T + 1, 2]."""
        return np.concatenate([self.start_pose.reshape(1, -1)[:, :2].numpy(), self.xy])

    @property
    def route(self) -> dict | None:
        """``{"start": (x, y, yaw), "goals": ((x, y), ...)}``: the start pose and goals of an episode that
        drew its own (a generated building, the arena: its scenario is none of its world's), what a
        picture shows instead of the world's placeholder scenario; None for a world file's scenario
        (drawn with the world) or when not known."""
        sc, world = self.scenario, self.world
        if sc is None or world is None or any(sc is s for s in world.scenarios):
            return None
        x, y, yaw = (float(v) for v in self.start_pose.reshape(-1)[:3])
        return {"start": (x, y, yaw), "goals": tuple((float(g[0]), float(g[1])) for g in sc.subgoals)}

    @property
    def crash_mask(self) -> torch.Tensor:
        return self.next["crash"].reshape(-1).bool()

    @property
    def crash_xy(self) -> np.ndarray:
        """(x, y) of the steps that crashed [k, 2]."""
        return self.next["true_pose"].reshape(self.steps, -1)[self.crash_mask][:, :2].numpy()


def _exploration(exploration):
    from contextlib import nullcontext

    if exploration is None:
        return nullcontext()
    from torchrl.envs.utils import set_exploration_type

    return set_exploration_type(exploration)


def _apply(policy, td: TensorDictBase) -> TensorDictBase:
    out = policy(td)
    if out is not td and out is not None:
        td.update(out)  # as env.rollout: a policy that does not write in place
    return td


def run_episodes(env, policy, episodes: int, *, max_steps: int | None = None,
                 before_episode: Callable[[int], None] | None = None, exploration=None) -> list[Episode]:
    """``episodes`` episodes of ``policy`` in ``env`` (module docstring); ``max_steps``: at most this
    many steps per episode (default: the task's ``max_steps``; the env truncates there anyway);
    ``exploration``: a TorchRL ``ExplorationType`` set around the loop (None: the caller's)."""
    base = env.base_env
    with _exploration(exploration), torch.no_grad():
        if len(env.batch_size) == 0:
            return _unbatched(env, base, policy, episodes, max_steps or base.task.max_steps, before_episode)
        if before_episode is not None:
            raise ValueError("before_episode needs an unbatched env (a batched env resets its chairs as they finish)")
        return _batched(env, base, policy, episodes)


def _scene(base, i: int = 0) -> tuple:
    """(world, arena, scenario) chair ``i`` is in now: after a reset, those of the episode it starts."""
    return base.tasks[i].world, base.sims[i].arena, base.tasks[i].scenario


def _reset_driver(policy) -> None:
    if isinstance(policy, DriverPolicy):
        policy.reset()


def _unbatched(env, base, policy, episodes, max_steps, before_episode) -> list[Episode]:
    out = []
    for ep in range(episodes):
        if before_episode is not None:
            before_episode(ep)
        td = env.reset()
        _reset_driver(policy)
        start, scene = td["true_pose"].clone(), _scene(base)
        nxt_steps: dict[str, list] = {k: [] for k in NEXT_KEYS}
        root_steps: dict[str, list] = {}
        for i in range(max_steps):
            td = env.step(_apply(policy, td))
            nxt = td["next"]
            for k in NEXT_KEYS:
                nxt_steps[k].append(nxt[k])
            for k in ROOT_KEYS:
                if k in td.keys():
                    root_steps.setdefault(k, []).append(td[k])
            if i == max_steps - 1:
                break
            done = bool(nxt["done"].any())
            td = env.step_mdp(td)
            if done:
                break
        out.append(Episode(ep, 0, len(base.task.subgoals), start, {k: torch.stack(v) for k, v in nxt_steps.items()},
                           {k: torch.stack(v) for k, v in root_steps.items()},
                           bool(nxt["terminated"].any()), bool(nxt["truncated"].any()), *scene))
    return out


def _batched(env, base, policy, episodes) -> list[Episode]:
    n = base.num_envs
    out: list[Episode] = []
    buf: list[tuple[dict, dict]] = []  # per step: (next values [n, ...], root values [n, ...])
    offset = 0  # global step index of buf[0]
    td = env.reset()
    starts = [0] * n  # global step index of each chair's current episode
    start_pose = td["true_pose"].reshape(n, -1).clone()
    scenes = [_scene(base, i) for i in range(n)]  # (world, arena, scenario) of each chair's current episode
    t = 0
    while len(out) < episodes:
        td = _apply(policy, td)
        n_goals = [len(task.subgoals) for task in base.tasks]  # the episodes being stepped
        td, root = env.step_and_maybe_reset(td)
        nxt = td["next"]
        buf.append(({k: nxt[k].reshape(n, *nxt[k].shape[len(env.batch_size):]) for k in NEXT_KEYS},
                    {k: td[k].reshape(n, *td[k].shape[len(env.batch_size):]) for k in ROOT_KEYS if k in td.keys()}))
        done = nxt["done"].reshape(n).tolist()
        term = nxt["terminated"].reshape(n).tolist()
        trunc = nxt["truncated"].reshape(n).tolist()
        reset_pose = root["true_pose"].reshape(n, -1)
        for i in range(n):
            if not done[i]:
                continue
            if len(out) < episodes:
                steps = buf[starts[i] - offset:t + 1 - offset]
                out.append(Episode(len(out), i, n_goals[i], start_pose[i].clone(),
                                   {k: torch.stack([s[0][k][i] for s in steps]) for k in NEXT_KEYS},
                                   {k: torch.stack([s[1][k][i] for s in steps]) for k in steps[0][1]},
                                   bool(term[i]), bool(trunc[i]), *scenes[i]))
            starts[i] = t + 1
            start_pose[i] = reset_pose[i]
            scenes[i] = _scene(base, i)
        drop = min(starts) - offset
        if drop > 0:
            del buf[:drop]
            offset += drop
        td = root
        t += 1
    return out


# ------------------------------------------------------------------------------ metrics
def _total(x: torch.Tensor, precision: str) -> float:
    if precision == "float32":
        return float(x.sum())
    total = 0.0
    for v in x.reshape(-1).tolist():  # step by step, in double precision
        total += v
    return total


def _mean(x: torch.Tensor, precision: str) -> float:
    if precision == "float32":
        return float(x.mean())
    return _total(x, precision) / x.numel()


def end_reason(crashed: bool, terminated: bool, reached: int, n_goals: int, steps: int, max_steps: int,
               tilt_deg: float | None = None, overturn_deg: float = 30.0) -> str:
    """Why an episode ended: ``crash``, ``success`` (every subgoal), ``overturn`` (a terminal state with
    the last roll or pitch past ``overturn_deg``), ``stuck`` (any other terminal state: the stuck rule
    ends an episode; also a truncation before ``max_steps``) or ``max_steps``. Without ``tilt_deg``
    a terminal state other than crash and success counts as ``overturn``."""
    if crashed:
        return "crash"
    if terminated and reached >= n_goals:
        return "success"
    if terminated:
        return "stuck" if tilt_deg is not None and tilt_deg <= overturn_deg else "overturn"
    if steps >= max_steps:
        return "max_steps"
    return "stuck"


def episode_metrics(ep: Episode, dt: float, max_steps: int, precision: str = "float64",
                    agreeability_k: float | None = None) -> dict:
    """The metric set of one episode (:data:`METRICS`):

    ``steps``, ``time_s`` (steps x control period), ``step_ratio`` (steps / max_steps);
    ``goals_reached`` (subgoals reached), ``n_goals``, ``goal_success`` (reached / n_goals, NaN
    without subgoals), ``full_success`` (every subgoal and no crash), ``crash`` (the last step
    crashed), ``collisions`` (crashing steps); ``reward`` (the episode's return); ``mean_clearance_m``
    and ``min_clearance_m`` (the nearest range reading per step: ``clearance``); ``end``
    (:func:`end_reason`); ``agreeability`` (mean over steps of psi = exp(-k ||a_h - a||), Eq. 4.15,
    with ``agreeability_k`` and a ``user_action``; else None); ``safety_stops`` (steps the safety
    filter stopped)."""
    nx = ep.next
    steps = ep.steps
    reached = int(nx["subgoal_index"].reshape(-1)[-1])
    crash = nx["crash"].reshape(-1)
    crashed = bool(crash[-1])
    n_goals = ep.n_goals
    psi = None
    if agreeability_k is not None and "user_action" in ep.root and "action" in ep.root:
        a, ah = ep.root["action"].reshape(steps, -1), ep.root["user_action"].reshape(steps, -1)
        psi = _mean(torch.exp(-float(agreeability_k) * (ah - a).norm(dim=-1)), precision)
    clear = nx["clearance"]
    return {
        "steps": steps, "time_s": steps * dt, "step_ratio": steps / max_steps,
        "goals_reached": reached, "n_goals": n_goals, "goal_success": reached / n_goals if n_goals else math.nan,
        "full_success": reached >= n_goals and not crashed, "crash": crashed, "collisions": int(crash.sum()),
        "reward": _total(nx["reward"], precision),
        "mean_clearance_m": _mean(clear, precision), "min_clearance_m": float(clear.min()),
        "end": end_reason(crashed, ep.terminated, reached, n_goals, steps, max_steps,
                          math.degrees(float(nx["imu"].reshape(steps, -1)[-1, :2].abs().max())) if "imu" in nx else None),
        "agreeability": psi,
        "safety_stops": int(ep.root["safety_stop"].sum()) if "safety_stop" in ep.root else 0,
    }


def latency(times: list[float]) -> dict[str, float]:
    """p50 / p99 / max of decision wall times (s) in ms, the p50 rate and the number of decisions."""
    p50, p99 = np.percentile(times, [50, 99])
    return {"p50_ms": 1e3 * float(p50), "p99_ms": 1e3 * float(p99), "max_ms": 1e3 * float(np.max(times)),
            "rate_hz": 1.0 / float(p50), "decisions": len(times)}
