"""wcrl: reinforcement-learning shared autonomy for powered wheelchairs (TorchRL + PyBullet).

Subpackages: ``wcrl.sim`` (PyBullet chair, sensors, worlds), ``wcrl.tasks`` (subgoals, rewards,
terminal states), ``wcrl.envs`` (TorchRL env and transforms), ``wcrl.losses``, ``wcrl.conf``
(Hydra configs).
"""
__version__ = "0.1.0"
