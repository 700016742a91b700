"""Tasks on top of the simulator: subgoal progression, resets, rewards and terminal states."""
from .navigation import NavigationTask, TaskConfig
from .rewards import RewardConfig

__all__ = ["NavigationTask", "TaskConfig", "RewardConfig"]
