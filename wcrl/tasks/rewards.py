"""Reward functions: autonomous navigation (Eq. 3.18-3.21, Table 3.1) and shared control
(Eq. 4.13-4.14), with the errata of docs/thesis_notes.md §3 applied.

Errata and choices (each constant here is configuration: ``conf/task/*.yaml`` is the source, the
defaults of :class:`RewardConfig` mirror it, tests/test_defaults.py):
- Table 3.1 prints r_crash = 100 and t_p = -0.1 under "- t_p": crash *replaces* the step reward by
  ``crash_reward = -100`` and the time term *adds* ``time_penalty = -0.1`` every step.
- d_min = 0.1 m cannot be met in one 0.05 s step (0.034 m at full speed), so the "not moving"
  branch of Eq. 3.19 tests the goal-distance change over the last ``d_min_window`` steps (20 = 1 s),
  once that many steps have passed since the reset or the last subgoal.
- The danger zones of Eq. 3.20 use ``s_min = 0.25`` m measured from the chassis (zones below
  0.375 m and 0.625 m): with the printed 0.5 m every corridor of the track would be a danger zone
  and the 90 cm door (0.13 m side clearance) a crash. Crash itself is the bumper or any range
  below ``crash_range`` (see :class:`~wcrl.tasks.navigation.TaskConfig`).
- l_d, l_s, l_g are not given: l_d = 5 makes full-speed progress (+0.17 per step) outweigh the
  time penalty; l_s = l_g = 1. ``scripts/reward_budget.py`` splits the scripted driver's episode
  reward into these terms: with these defaults a perfect Sc.2 scores -551 (stall -599, danger
  -347: its turns in place and 1 m corridors), below a crash at its start, while the thesis's
  agent scored +297.9 there (Table 3.5); ``alpha = -0.05, l_s = 0.25`` gives +188 (Sc.1 510).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from ..options import dataclass_from_mapping


@dataclass
class RewardConfig:
    mode: str = "autonomous"  # autonomous (Eq. 3.18) | shared_control (Eq. 4.13)
    # --- Eq. 3.18-3.21, Table 3.1
    l_d: float = 5.0
    l_s: float = 0.25  # danger-zone weight (not in the thesis; docs/decisions.md "Reward constants")
    l_g: float = 1.0
    alpha: float = -0.05  # not-moving penalty of Eq. 3.19 (Table 3.1 prints -0.25; docs/decisions.md)
    d_min: float = 0.1  # m, over d_min_window steps
    d_min_window: int = 20
    beta1: float = -0.25
    beta2: float = -0.125
    s_min: float = 0.25  # m, danger zones at 1.5 s_min and 2.5 s_min
    goal_reward: float = 100.0  # gamma of Eq. 3.21
    time_penalty: float = -0.1  # t_p
    crash_reward: float = -100.0  # r_crash (total reward of a crash step)
    stuck_reward: float = -50.0  # total reward of the step that ends an episode as stuck (task.stuck_terminates)
    # --- Eq. 4.13-4.14 (constants not given in the thesis)
    survival: float = 0.1  # t_r > 0
    l_p: float = -0.5  # < 0
    k: float = 10.0  # proximity sharpness, 1/m (conf/task/shared_control.yaml says why)
    min_safety_range: float = 0.10  # m, collision imminent: above crash_range, below a 0.9 m door's 0.13 m
    l_v: float = 0.2  # > 0, times the normalised forward speed

    @classmethod
    def from_mapping(cls, cfg):
        out = dataclass_from_mapping(cls, cfg, "reward")
        if out.mode not in ("autonomous", "shared_control"):
            raise ValueError(f"unknown reward mode {out.mode!r}; expected 'autonomous' or 'shared_control'")
        if out.d_min_window < 1:
            raise ValueError("reward.d_min_window must be >= 1")
        return out


def distance_reward(delta_d: float, window_progress: float | None, cfg: RewardConfig) -> float:
    """r_d of Eq. 3.19. ``delta_d`` = d_t - d_{t-1}; ``window_progress`` = d_t - d_{t-W} (or None
    while fewer than W steps have passed)."""
    if window_progress is not None and abs(window_progress) < cfg.d_min:
        return cfg.alpha
    if delta_d < 0:
        return -delta_d
    return 0.0


def sensor_reward(min_range: float, cfg: RewardConfig) -> float:
    """r_s of Eq. 3.20 from the smallest range reading."""
    if min_range < 1.5 * cfg.s_min:
        return cfg.beta1
    if min_range < 2.5 * cfg.s_min:
        return cfg.beta2
    return 0.0


def autonomous_reward(delta_d: float, window_progress: float | None, min_range: float, goal_reached: bool, crashed: bool, cfg: RewardConfig) -> float:
    """Eq. 3.18: r = l_d r_d + l_s r_s + l_g r_g + t_p; a crash step gets ``crash_reward`` instead."""
    if crashed:
        return cfg.crash_reward
    r_g = cfg.goal_reward if goal_reached else 0.0
    return (
        cfg.l_d * distance_reward(delta_d, window_progress, cfg)
        + cfg.l_s * sensor_reward(min_range, cfg)
        + cfg.l_g * r_g
        + cfg.time_penalty
    )


def shared_control_reward(min_range: float, v_normalised: float, crashed: bool, cfg: RewardConfig) -> float:
    """Eq. 4.13-4.14: r = t_r + l_p exp(-k (minSensorRange - minSafetyRange)) + l_v v; crash or
    overturn gets ``crash_reward``. The proximity term r_p is 1 at the safety range, grows below it
    and decays above it, as printed; ``v_normalised`` is the odometry speed over v_max."""
    if crashed:
        return cfg.crash_reward
    r_p = math.exp(-cfg.k * (min_range - cfg.min_safety_range))
    return cfg.survival + cfg.l_p * r_p + cfg.l_v * v_normalised
