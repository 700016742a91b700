"""Non-learned drivers: a scripted path follower and a random policy (demos, tests, baselines)."""
from .path_follower import PathFollower, RandomDriver, front_slice

__all__ = ["PathFollower", "RandomDriver", "front_slice"]
