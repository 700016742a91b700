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
"""
from __future__ import annotations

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
    """A single (unbatched) wheelchair env with one PyBullet client of its own.

    Args:
        world: a :class:`World`, a shipped world name (``"wst_train"``) or a path to a world file.
        robot, range_sensors, physics, randomization, task, reward: the configs (dataclasses or
            mappings, as in ``conf/``); ``range_sensors`` maps a key name to its sensor config.
        seed: seeds the simulator's generator (resets, noise, randomisation).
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
        device: str | torch.device = "cpu",
    ):
        super().__init__(device=device, batch_size=torch.Size([]))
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
        self.sim = WheelchairSim(world, robot, sensors, physics, randomization, seed=0 if seed is None else seed)
        self.task = NavigationTask(self.sim, task, reward)
        self.range_keys = list(sensors)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        sim = self.sim
        r = sim.robot
        obs = {}
        for name, layout in sim.layouts.items():
            c = layout.config
            obs[name] = Bounded(c.min_range, c.max_range, shape=(layout.n_readings,), dtype=_F32, device=self.device)
        obs["velocity"] = Unbounded(shape=(2,), dtype=_F32, device=self.device)
        obs["goal"] = Unbounded(shape=(2,), dtype=_F32, device=self.device)
        obs["imu"] = Bounded(-np.pi, np.pi, shape=(3,), dtype=_F32, device=self.device)
        obs["pose"] = Unbounded(shape=(3,), dtype=_F32, device=self.device)
        obs["true_pose"] = Unbounded(shape=(3,), dtype=_F32, device=self.device)
        obs["contact"] = Categorical(2, shape=(1,), dtype=torch.bool, device=self.device)
        max_range = max(l.config.max_range for l in sim.layouts.values())
        obs["clearance"] = Bounded(0.0, max_range, shape=(1,), dtype=_F32, device=self.device)
        obs["goal_reached"] = Categorical(2, shape=(1,), dtype=torch.bool, device=self.device)
        obs["subgoal_index"] = Unbounded(shape=(1,), dtype=torch.int64, device=self.device)
        obs["crash"] = Categorical(2, shape=(1,), dtype=torch.bool, device=self.device)
        self.observation_spec = Composite(obs, shape=())
        self.action_spec = Bounded(-1.0, 1.0, shape=(2,), dtype=_F32, device=self.device)
        self.reward_spec = Unbounded(shape=(1,), dtype=_F32, device=self.device)
        self.done_spec = Composite(
            done=Categorical(2, shape=(1,), dtype=torch.bool, device=self.device),
            terminated=Categorical(2, shape=(1,), dtype=torch.bool, device=self.device),
            truncated=Categorical(2, shape=(1,), dtype=torch.bool, device=self.device),
            shape=(),
        )
        self.r_max = (r.max_linear_speed, r.max_angular_speed)

    # ------------------------------------------------------------------ core
    def _observation(self, reading: dict[str, np.ndarray], goal: np.ndarray, clearance: float, goal_reached: bool, index: int, crash: bool) -> dict:
        out = {k: torch.from_numpy(reading[k].astype(np.float32)) for k in self.range_keys}
        # one float32 buffer, split into views: cheaper than one tensor per key
        flat = np.concatenate([reading["velocity"], goal, reading["imu"], reading["odom_pose"], reading["true_pose"], (clearance,)]).astype(np.float32)
        t = torch.from_numpy(flat)
        out["velocity"], out["goal"], out["imu"] = t[0:2], t[2:4], t[4:7]
        out["pose"], out["true_pose"], out["clearance"] = t[7:10], t[10:13], t[13:14]
        out["contact"] = torch.tensor([bool(reading["contact"][0])])
        out["goal_reached"] = torch.tensor([goal_reached])
        out["subgoal_index"] = torch.tensor([index], dtype=torch.int64)
        out["crash"] = torch.tensor([crash])
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reading = self.task.reset()
        out = self._observation(reading, self.task.goal_obs, self.task.min_range(reading), False, self.task.index, False)
        false = torch.zeros(1, dtype=torch.bool)
        out["done"], out["terminated"], out["truncated"] = false, false.clone(), false.clone()
        return TensorDict._new_unsafe(out, batch_size=torch.Size([]))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        a = action.detach().cpu().numpy().astype(np.float64, copy=False).reshape(-1)
        if a.shape != (2,):
            raise ValueError(f"action must have 2 values (v, w), got shape {tuple(action.shape)}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)  # documented: out-of-range actions are clipped
        reading = self.sim.step(a)
        res = self.task.step(reading)
        out = self._observation(reading, res.goal, res.clearance, res.goal_reached, res.subgoal_index, res.crash)
        out["reward"] = torch.tensor([res.reward], dtype=_F32)
        out["terminated"] = torch.tensor([res.terminated])
        out["truncated"] = torch.tensor([res.truncated])
        out["done"] = torch.tensor([res.terminated or res.truncated])
        return TensorDict._new_unsafe(out, batch_size=torch.Size([]))

    def _set_seed(self, seed: int | None) -> None:
        self.sim.rng = np.random.default_rng(seed)
        self.task.rng = self.sim.rng
        self.task._episodes = 0
        self.sim._episodes = 0

    def set_scenario(self, name: str | int | None) -> None:
        """Evaluation scenario for the next resets (with ``task.reset_mode='eval'``)."""
        self.task.set_scenario(name)

    @property
    def world(self) -> World:
        return self.sim.world

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.sim.close()
        try:
            super().close(raise_if_closed=raise_if_closed)
        except TypeError:  # older signature
            super().close()


_RESERVED_KEYS = {
    "velocity", "goal", "imu", "pose", "true_pose", "contact", "clearance", "goal_reached",
    "subgoal_index", "crash", "reward", "done", "terminated", "truncated", "action", "observation",
}
