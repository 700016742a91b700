"""The evaluation core: one loading path, one rollout loop, one metric set.

* :mod:`wcrl.eval.checkpoints`: checkpoint -> stored config (safe, current layout) -> env + policy
  (:func:`load_policy`), or the actor alone (:func:`load_actor`, the simulated user's intent);
* :mod:`wcrl.eval.rollout`: :func:`run_episodes` over any driver (a TorchRL policy, or a scripted
  driver / planner through :class:`DriverPolicy`), :func:`episode_metrics` (:data:`METRICS`).

Every evaluator uses them: ``wcrl.evaluate`` (autonomous tables), ``wcrl.evaluate_shared`` (shared
control), ``wcrl.drive`` (the scripted driver), ``wcrl.baselines.run_planner`` (DWA) and the
trainer's in-training evaluation (``wcrl.train.evaluate_policy``).
"""
from .checkpoints import (StoredPolicy, load_actor, load_parts, load_policy, open_checkpoint, project_root,
                          resolve_checkpoint_path, stored_config)
from .rollout import METRICS, DriverPolicy, Episode, end_reason, episode_metrics, latency, run_episodes

__all__ = ["StoredPolicy", "load_actor", "load_parts", "load_policy", "open_checkpoint", "project_root",
           "resolve_checkpoint_path", "stored_config", "METRICS", "DriverPolicy", "Episode", "end_reason", "episode_metrics", "latency", "run_episodes"]
