"""TorchRL environments over the wheelchair simulator (installed as ``wcrl.envs``)."""
from .wheelchair_env import WheelchairEnv
from .transforms import ObservationAssembler, ObsEntry, autonomous_observation
from .factory import make_env, make_train_env
from .risk import Risk
from .users import (LaggyUser, OptimalUser, ShakyUser, SimulatedUser, TwitchyUser, UserPrior, available_users, load_user,
                    register_user)
from .discrete import DiscreteActions
from .autonomous_user import AutonomousUser
from .agreeability import AgreeabilityReward
from .shared_control import SharedControlEnv, ZeroRisk, user_passthrough_policy

__all__ = ["WheelchairEnv", "ObservationAssembler", "ObsEntry", "autonomous_observation", "make_env", "make_train_env", "Risk", "LaggyUser", "OptimalUser", "ShakyUser", "TwitchyUser", "UserPrior", "SimulatedUser", "register_user", "available_users", "load_user", "DiscreteActions",
           "AutonomousUser", "AgreeabilityReward", "SharedControlEnv", "ZeroRisk", "user_passthrough_policy"]

from .users import discover as _discover_users

_discover_users()  # envs/user_models/*: their users are registered (and allowed as config targets) before any config check
