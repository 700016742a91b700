"""``WheelchairEnv``: the TorchRL environment over the PyBullet wheelchair (Sec. 3.4.1, 4.4).

The env emits raw sensor keys, in physical units, every step; the policy's observation is
assembled from them by a transform (:class:`wcrl.envs.transforms.ObservationAssembler`), so that
the autonomous agent (16 values), its ablations and the shared-control agent (17 values) all read
the same env.

Keys (unbatched shapes)::

    <range sensor>  [n]  metres        one key per range-sensor group: "sonar" [11], "lidar" [n_beams]
    velocity        [2]  m/s, rad/s    v, w from the wheel encoders (Eq. 4.17-4.19)
    goal            [2]  m, rad        distance to the current subgoal, heading difference (Algorithm 3)
    imu             [3]  rad           roll, pitch (nose-up positive), yaw
    pose            [3]  m, m, rad     odometry pose x, y, yaw (integrated encoders)
    true_pose       [3]  m, m, rad     ground-truth pose (metrics and pictures only)
    contact         [1]  bool          chassis bumper
    clearance       [1]  metres        smallest range reading of any range sensor
    goal_reached    [1]  bool          a subgoal was reached this step
    subgoal_index   [1]  int64         current subgoal (= subgoals reached in an eval episode)
    crash           [1]  bool          this step is a crash (bumper or range < crash_range)
    reward, done, terminated, truncated [1]

Action: ``action`` [2] in [-1, 1] (v, w), scaled to 0.67 m/s and 1.3 rad/s. Out-of-range values are
clipped to [-1, 1] (documented behaviour); a NaN or infinite action raises ``ValueError``.

``num_envs=N`` makes the env natively batched (batch size [N]): N chairs, one PyBullet client
each, stepped in turn in this process and returned as one TensorDict. TorchRL's per-step cost is
then paid once per N chairs (scripts/bench/bench_env.py); partial resets follow TorchRL's ``"_reset"``
convention. ``SerialEnv`` / ``ParallelEnv`` over unbatched envs work as well.
"""
from __future__ import annotations

import dataclasses

from typing import Mapping

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from wcrl.sim.robot import RobotParams
from wcrl.sim.sensors import RangeSensorConfig
from wcrl.sim.simulator import PhysicsConfig, RandomizationConfig, WheelchairSim
from wcrl.sim.world import World, load_world
from wcrl.tasks.navigation import NavigationTask, TaskConfig
from wcrl.tasks.rewards import RewardConfig

_F32 = torch.float32


class WheelchairEnv(EnvBase):
    """Wheelchair env: one chair (batch size []) or ``num_envs`` chairs (batch size [N]).

    Args:
        world: a :class:`World`, a shipped world name (``"wst_train"``) or a path to a world file.
        robot, range_sensors, physics, randomization, task, reward: the configs (dataclasses or
            mappings, as in ``conf/``); ``range_sensors`` maps a key name to its sensor config.
        seed: seeds the simulators' generators (resets, noise, randomisation); chair ``i`` of a
            batched env draws from ``SeedSequence(seed).spawn(N)[i]``.
        worlds: a :class:`~wcrl.tasks.navigation.WorldMix` (``train.worlds``, ``world=procedural``):
            each chair draws its own world from it every ``regenerate_every`` episodes (``world``
            is then only the world the clients are first built with).
        num_envs: None for an unbatched env, or the number of chairs of a batched one.
    """

    batch_locked = True

    def __init__(
        self,
        world: World | str = "wst_train",
        robot: RobotParams | Mapping | None = None,
        range_sensors: Mapping[str, RangeSensorConfig | Mapping] | None = None,
        physics: PhysicsConfig | Mapping | None = None,
        randomization: RandomizationConfig | Mapping | None = None,
        task: TaskConfig | Mapping | None = None,
        reward: RewardConfig | Mapping | None = None,
        seed: int | None = None,
        num_envs: int | None = None,
        device: str | torch.device = "cpu",
        worlds=None,
    ):
        if num_envs is not None and num_envs < 1:
            raise ValueError(f"num_envs must be >= 1 or None, got {num_envs}")
        super().__init__(device=device, batch_size=torch.Size([]) if num_envs is None else torch.Size([num_envs]))
        self.num_envs = 1 if num_envs is None else num_envs
        world = world if isinstance(world, World) else load_world(world)
        robot = robot if isinstance(robot, RobotParams) else RobotParams.from_mapping(robot)
        sensors = {"sonar": RangeSensorConfig()} if range_sensors is None else {
            k: (v if isinstance(v, RangeSensorConfig) else RangeSensorConfig.from_mapping(v)) for k, v in range_sensors.items()
        }
        bad = [k for k in sensors if k in _RESERVED_KEYS]
        if bad:
            raise ValueError(f"range sensor name(s) {bad} clash with env keys {sorted(_RESERVED_KEYS)}")
        physics = physics if isinstance(physics, PhysicsConfig) else PhysicsConfig.from_mapping(physics)
        randomization = randomization if isinstance(randomization, RandomizationConfig) else RandomizationConfig.from_mapping(randomization)
        task = task if isinstance(task, TaskConfig) else TaskConfig.from_mapping(task)
        reward = reward if isinstance(reward, RewardConfig) else RewardConfig.from_mapping(reward)
        self.sims = [WheelchairSim(world, robot, sensors, physics, randomization, seed=0) for _ in range(self.num_envs)]
        self.tasks = [NavigationTask(sim, dataclasses.replace(task), reward, worlds) for sim in self.sims]
        self.sim, self.task = self.sims[0], self.tasks[0]
        self.range_keys = list(sensors)
        self._last: list[tuple] = [None] * self.num_envs
        self._make_specs()
        self.set_seed(0 if seed is None else seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        sim, b, dev = self.sim, tuple(self.batch_size), self.device
        obs = {}
        for name, layout in sim.layouts.items():
            c = layout.config
            obs[name] = Bounded(c.min_range, c.max_range, shape=(*b, layout.n_readings), dtype=_F32, device=dev)
        obs["velocity"] = Unbounded(shape=(*b, 2), dtype=_F32, device=dev)
        obs["goal"] = Unbounded(shape=(*b, 2), dtype=_F32, device=dev)
        obs["imu"] = Bounded(-np.pi, np.pi, shape=(*b, 3), dtype=_F32, device=dev)
        obs["pose"] = Unbounded(shape=(*b, 3), dtype=_F32, device=dev)
        obs["true_pose"] = Unbounded(shape=(*b, 3), dtype=_F32, device=dev)
        obs["contact"] = Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev)
        max_range = max(l.config.max_range for l in sim.layouts.values())
        obs["clearance"] = Bounded(0.0, max_range, shape=(*b, 1), dtype=_F32, device=dev)
        obs["goal_reached"] = Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev)
        obs["subgoal_index"] = Unbounded(shape=(*b, 1), dtype=torch.int64, device=dev)
        obs["crash"] = Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev)
        self.observation_spec = Composite(obs, shape=b)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*b, 2), dtype=_F32, device=dev)
        self.reward_spec = Unbounded(shape=(*b, 1), dtype=_F32, device=dev)
        self.done_spec = Composite(
            done=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev),
            shape=b,
        )

    # ------------------------------------------------------------------ core
    def _output(self, rows: list[tuple]) -> TensorDictBase:
        """One TensorDict from the chairs' rows ``(reading, goal, goal_reached, index, crash,
        reward, terminated, truncated)``. The float, bool and int entries are views of one buffer
        each: three tensor constructions per step, whatever the number of keys and chairs."""
        f = np.empty((len(rows), 15), dtype=np.float32)
        b = np.empty((len(rows), 6), dtype=bool)
        idx = np.empty((len(rows), 1), dtype=np.int64)
        ranges = {k: np.empty((len(rows), self.sim.layouts[k].n_readings), dtype=np.float32) for k in self.range_keys}
        for i, (rd, goal, reached, index, crash, reward, term, trunc) in enumerate(rows):
            row = f[i]
            row[0:2] = rd["velocity"]
            row[2:4] = goal
            row[4:7] = rd["imu"]
            row[7:10] = rd["odom_pose"]
            row[10:13] = rd["true_pose"]
            row[13] = rd["clearance"][0]
            row[14] = reward
            b[i] = (rd["contact"][0], reached, crash, term, trunc, term or trunc)
            idx[i, 0] = index
            for k, arr in ranges.items():
                arr[i] = rd[k]
        ft, bt, it = torch.from_numpy(f), torch.from_numpy(b), torch.from_numpy(idx)
        out = {k: torch.from_numpy(v) for k, v in ranges.items()}
        out.update(
            velocity=ft[:, 0:2], goal=ft[:, 2:4], imu=ft[:, 4:7], pose=ft[:, 7:10], true_pose=ft[:, 10:13],
            clearance=ft[:, 13:14], reward=ft[:, 14:15], contact=bt[:, 0:1], goal_reached=bt[:, 1:2],
            crash=bt[:, 2:3], terminated=bt[:, 3:4], truncated=bt[:, 4:5], done=bt[:, 5:6], subgoal_index=it,
        )
        if not self.batch_size:  # unbatched: drop the leading dim
            out = {k: v[0] for k, v in out.items()}
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and self.batch_size and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).tolist()
        rows = []
        for i, task in enumerate(self.tasks):
            if mask is None or mask[i] or self._last[i] is None:
                reading = task.reset()
                self._last[i] = (reading, task.goal_obs, False, task.index, False)
            rows.append(self._last[i] + (0.0, False, False))
        td = self._output(rows)
        del td["reward"]
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        a = action.detach().cpu().numpy().reshape(self.num_envs, -1)
        if a.shape[1] != 2:
            raise ValueError(f"action must have 2 values (v, w) per chair, got shape {tuple(action.shape)}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)  # documented: out-of-range actions are clipped
        rows = []
        for i, (sim, task) in enumerate(zip(self.sims, self.tasks)):
            reading = sim.step(a[i])
            res = task.step(reading)
            self._last[i] = (reading, res.goal, res.goal_reached, res.subgoal_index, res.crash)
            rows.append(self._last[i] + (res.reward, res.terminated, res.truncated))
        return self._output(rows)

    def _set_seed(self, seed: int | None) -> None:
        if self.batch_size:
            seqs = np.random.SeedSequence(seed).spawn(self.num_envs)
        else:
            seqs = [seed]
        for sim, task, sq in zip(self.sims, self.tasks, seqs):
            sim.rng = np.random.default_rng(sq)
            task.rng = sim.rng
            task._episodes = 0
            sim._episodes = 0

    def set_scenario(self, name: str | int | None) -> None:
        """Evaluation scenario for the next resets (with ``task.reset_mode='eval'``)."""
        for task in self.tasks:
            task.set_scenario(name)

    def set_start(self, pose) -> None:
        """Evaluation resets start every chair at ``pose`` (x, y, yaw), no jitter; ``None`` undoes it
        (:meth:`wcrl.tasks.navigation.NavigationTask.set_start`)."""
        for task in self.tasks:
            task.set_start(pose)

    @property
    def world(self) -> World:
        return self.sim.world

    def close(self, *, raise_if_closed: bool = True) -> None:
        for sim in self.sims:
            sim.close()
        try:
            super().close(raise_if_closed=raise_if_closed)
        except TypeError:  # older signature
            super().close()


_RESERVED_KEYS = {
    "velocity", "goal", "imu", "pose", "true_pose", "contact", "clearance", "goal_reached",
    "subgoal_index", "crash", "reward", "done", "terminated", "truncated", "action", "observation",
}
