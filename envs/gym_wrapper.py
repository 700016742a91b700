"""A gymnasium view of the wheelchair env, for Stable-Baselines3 and other gymnasium users.

``WheelchairGymEnv(cfg)`` wraps the same TorchRL env that wcrl trains on (``make_env(cfg)``:
same simulator, task, reward and observation assembly), so a policy trained through either API
sees identical observations. Spaces: ``observation_space = Box(0, 1, (n,))`` (the assembled
``observation`` key; with ``sensors=history2`` the stacked one), ``action_space = Box(-1, 1, (2,))``.
``info`` carries the raw keys of the last step (NumPy) and ``terminated``/``truncated`` follow the
env's done states. ``reset(seed=s)`` reseeds the env's generators (same seed, same episode).

    from wcrl.config import compose
    from wcrl.envs.gym_wrapper import WheelchairGymEnv
    env = WheelchairGymEnv(compose("config"))
    # stable_baselines3.SAC("MlpPolicy", env).learn(10_000)
"""
from __future__ import annotations

from typing import Any, Mapping

import gymnasium as gym
import numpy as np
import torch

from .factory import make_env

_INFO_KEYS = ("goal", "velocity", "imu", "pose", "true_pose", "clearance", "contact", "crash", "goal_reached", "subgoal_index")


class WheelchairGymEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, cfg: Mapping | None = None, env=None):
        super().__init__()
        if env is None:
            from wcrl.config import compose

            env = make_env(cfg if cfg is not None else compose("config"))
        if env.batch_size:
            raise ValueError("WheelchairGymEnv needs an unbatched env (num_envs=None)")
        self.env = env
        n = env.observation_spec["observation"].shape[-1]
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(n,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._td = None

    def _info(self, td) -> dict[str, Any]:
        keys = list(self.env.base_env.range_keys) + [k for k in _INFO_KEYS if k in td.keys()]
        return {k: td.get(k).numpy().copy() for k in keys}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(int(seed))
        if options and "scenario" in options:
            self.env.base_env.set_scenario(options["scenario"])
        self._td = self.env.reset()
        return self._td.get("observation").numpy().copy(), self._info(self._td)

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        self._td.set("action", torch.as_tensor(np.asarray(action, dtype=np.float32).reshape(2)))
        out = self.env.step(self._td)
        nxt = out.get("next")
        self._td = nxt
        obs = nxt.get("observation").numpy().copy()
        reward = float(nxt.get("reward"))
        return obs, reward, bool(nxt.get("terminated")), bool(nxt.get("truncated")), self._info(nxt)

    def close(self):
        self.env.close()
