"""Scripted demonstrations for off-policy training (``train.demos``): the privileged path follower's
transitions in a second replay buffer, from which every gradient update draws a fixed share of its batch.

Not part of the thesis's method (Sec. 3.4.2 trains SAC from its own experience only): an opt-in aid
for the tight manoeuvres that exploration rarely finds, such as Sc.2's 180-degree turn in the 2 x 1.5 m
lift (Table 3.2 task 10; ``scripts/turn_window.py``: the turn fits on a 0.30 x 0.16 m spot). The
mixing is the symmetric sampling of RLPD (Ball et al., 2023, "Efficient online reinforcement learning
with offline data"), with the demonstrations' share configurable instead of one half.

The demonstrations are episodes of the training env's own resets (``task.reset_mode=train``, with the
task overrides of ``train.demos.task``, e.g. only Sc.2's last two subgoals) driven by
:class:`~wcrl.policies.PathFollower` (ground-truth pose) along the reference path ahead of the start;
episodes that end in a crash or an overturn are dropped. They are regenerated from the run's seed at
every start and resume (same seed, same config: the same transitions), so checkpoints stay small.
"""
from __future__ import annotations

import copy
import math

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from tensordict import TensorDict

from .policies import PathFollower, front_slice

DEMO_SEED_OFFSET = 20_000  # the demo env's seed: run seed + this (the eval env uses + 10_000)


def path_ahead(path, subgoals, k: int, start_xy) -> list[tuple[float, float]]:
    """The reference path from a start pose on subgoal k's stretch: the start, then the path's vertices
    after the segment (between subgoal k-1's nearest vertex and subgoal k's) closest to the start.

    Training starts (``NavigationTask._sample_train_start``) lie on that stretch with jitter; following
    the path from subgoal k-1 would first drive back to it."""
    path = [tuple(map(float, p)) for p in path]
    if len(path) < 2:
        return [tuple(map(float, start_xy))] + path

    def nearest(p) -> int:
        return min(range(len(path)), key=lambda j: math.dist(path[j], p))

    i0 = nearest(subgoals[k - 1]) if k > 0 else 0
    i1 = max(i0 + 1, nearest(subgoals[k]))
    sx, sy = float(start_xy[0]), float(start_xy[1])

    def seg_distance(j: int) -> float:
        (ax, ay), (bx, by) = path[j], path[j + 1]
        ux, uy = bx - ax, by - ay
        s2 = ux * ux + uy * uy
        t = 0.0 if s2 == 0 else max(0.0, min(1.0, ((sx - ax) * ux + (sy - ay) * uy) / s2))
        return math.hypot(sx - ax - t * ux, sy - ay - t * uy)

    j = min(range(i0, min(i1, len(path) - 1)), key=seg_distance)
    return [(sx, sy)] + path[j + 1:]


class FollowerPolicy:
    """The path follower as a rollout policy of a single (unbatched) wheelchair env: at the first step
    of an episode (after :meth:`reset`) a new follower along ``path_from(scenario, k, start_xy)`` (default
    :func:`path_ahead`) for the task's scenario and current subgoal k from the chair's pose. With
    ``use_ranges`` it slows on the front readings (:func:`~wcrl.policies.front_slice`), as the drive does."""

    def __init__(self, env, path_from=None, use_ranges: bool = True, **follower_kwargs):
        self.base = env.base_env
        self.path_from = path_from or (lambda sc, k, xy: path_ahead(sc.path, sc.subgoals, k, xy))
        self.kwargs = follower_kwargs
        key = self.base.range_keys[0]
        self.range_key, self.front = (key, front_slice(key)) if use_ranges else (None, None)
        self.follower: PathFollower | None = None

    def reset(self) -> None:
        self.follower = None

    def __call__(self, td):
        pose = td["true_pose"].numpy()
        if self.follower is None:
            task = self.base.task
            self.follower = PathFollower(self.path_from(task.scenario, task.index, pose[:2]), **self.kwargs)
        ranges = td[self.range_key][self.front].numpy() if self.range_key is not None else None
        td.set("action", torch.as_tensor(self.follower.act(pose, ranges), dtype=torch.float32))
        return td


def demo_env_config(cfg: DictConfig) -> DictConfig:
    """The demo env's config: ``cfg`` with training resets and the task overrides of ``train.demos.task``."""
    out = copy.deepcopy(cfg)
    overrides = OmegaConf.select(cfg, "train.demos.task", default=None) or {}
    if isinstance(overrides, DictConfig):
        overrides = OmegaConf.to_container(overrides, resolve=True)
    with open_dict(out):
        # the demo env fills no hand-over pool of its own unless asked to
        out.task.task.handover_start_p = 0.0
        for k, v in dict(overrides).items():
            if k not in out.task.task:
                raise ValueError(f"train.demos.task: unknown task option {k!r}")
            out.task.task[k] = v
        out.task.task.reset_mode = "train"
    return out


def collect_demos(cfg: DictConfig, keys, seed: int) -> tuple[TensorDict, dict]:
    """``train.demos.episodes`` follower episodes in the training env of ``cfg`` (see the module
    docstring); returns the transitions of those that did not crash or overturn, restricted to
    ``keys`` (the loss's in_keys), as one flat TensorDict, and counts (episodes, kept, succeeded: every
    subgoal reached, transitions, goals reached)."""
    from .train import make_train_env

    d = cfg.train.demos
    episodes = int(d.episodes)
    if episodes < 1:
        raise ValueError(f"train.demos.episodes must be >= 1 to collect demonstrations, got {episodes}")
    env = make_train_env(demo_env_config(cfg), None, seed)
    try:
        base = env.base_env
        if base.world.procedural is not None:
            raise ValueError(f"train.demos: world {base.world.name!r} is a procedural arena without reference paths")
        spec = env.action_spec
        if not spec.dtype.is_floating_point or tuple(spec.shape) != (2,):
            raise ValueError(f"train.demos needs the continuous (v, w) action of the env, got {spec} "
                             f"(algo={cfg.algo.name}: the follower's actions have no discrete counterpart)")
        follower = d.get("follower")
        follower = OmegaConf.to_container(follower, resolve=True) if isinstance(follower, DictConfig) else dict(follower or {})
        unknown = sorted(set(follower) - (set(PathFollower.__dataclass_fields__) - {"path"}))  # the path is the demo's
        if unknown:
            raise ValueError(f"train.demos.follower: unknown PathFollower option(s) {unknown}")
        policy = FollowerPolicy(env, **follower)
        max_steps = int(base.task.max_steps)
        kept, goals, succeeded = [], 0, 0
        for _ in range(episodes):
            policy.reset()
            td = env.rollout(max_steps, policy, break_when_any_done=True)
            last = td["next"][-1]
            if bool(last["crash"].any()) or (bool(last["terminated"].any()) and int(last["subgoal_index"]) < len(base.task.subgoals)):
                continue  # a crash or an overturn: no demonstration
            goals += int(td["next", "goal_reached"].sum())
            succeeded += int(bool(last["terminated"].any()))  # every subgoal reached (not stuck, not out of time)
            kept.append(td.select(*keys, strict=False))
    finally:
        env.close()
    if not kept:
        raise RuntimeError(f"train.demos: none of {episodes} follower episodes ended without a crash")
    data = torch.cat(kept)
    return data, {"episodes": episodes, "kept": len(kept), "succeeded": succeeded, "transitions": data.numel(),
                  "goals_reached": goals}
