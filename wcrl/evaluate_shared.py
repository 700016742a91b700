"""Evaluate shared control (Sec. 4.5): an assistive model, or none, with every simulated user.

    python -m wcrl.evaluate_shared assist=policies/uc_sac_laggy_footprint/policy.pt            # assisted
    python -m wcrl.evaluate_shared assist=none                                      # the user alone
    python -m wcrl.evaluate_shared assist=dlaff_sonar                               # DLAFF (Table 4.3)
    python -m wcrl.evaluate_shared assist=... 'users=[laggy]' eval.episodes=100 world=wst_train

The evaluation scenario is the combined WST run (all 11 subgoals, ``eval.scenario=combined``),
started at the scenario start with a small jitter, with the autonomous policy as the user's intent
(``task.user_model``) corrupted by each user model of ``users`` (``conf/user/<name>.yaml``). With
``assist=<checkpoint>`` the assistive agent's action is executed (the env is rebuilt from the
configuration stored in the checkpoint, so its observation is assembled as in training); with
``assist=none`` the noisy user command itself is executed (Table 4.1 row "none", Table 4.2 "no
assistance"); with ``assist=dlaff_sonar|dlaff_lidar`` the DLAFF potential field
(:mod:`wcrl.baselines.dlaff`, ``conf/baseline/``) damps it (Table 4.3).

Metrics per user (Sec. 4.5, Tables 4.1-4.2, Fig. 4.7), over ``eval.episodes`` episodes:

* ``success_rate``: reached subgoals / all subgoals, mean over episodes (the thesis's SR);
* ``crash_rate``: episodes that end in a crash or overturn (CR);
* ``step_ratio``: steps before the episode ends / max steps (ESR);
* ``clearance_m``: the minimum obstacle distance of each step (the ``clearance`` key), averaged
  over the steps of all episodes;
* ``time_s``: completion time of the episodes that reach every subgoal (NaN when none does) and
  ``episode_time_s``: mean episode duration;
* ``agreeability``: action similarity with the user, psi = exp(-k ||a_h - a||) (Eq. 4.15) with
  ``eval.agreeability_k``, averaged over steps (1 for the unassisted user);
* ``reward``: the shared-control reward (Eq. 4.13-4.14) per episode.

Episodes run ``eval.num_envs`` chairs at a time (one natively batched env with partial resets);
episode ``i`` is the ``i``-th episode to finish, so the set of episodes is fixed by the seed.
Outputs: ``shared_eval.{csv,md,json}``, ``shared_episodes.csv`` and ``trajectories.png``: the first
``eval.draw_episodes`` episodes of each user, each over the world it ran in (:func:`draw_trajectories`:
one figure per world; ``world=procedural`` gives every chair its own generated building and
``world=arena`` re-samples its obstacles, their further worlds go to ``trajectories_2.png``, ..., each
episode drawn with its own start pose and goals; ``world=arena`` needs ``eval.scenario=arena``).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from collections.abc import Sequence
from typing import Iterable

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf
from torchrl.envs.utils import ExplorationType

from .config import CONFIG_PATH, register_resolvers
from .eval import episode_metrics, load_policy, run_episodes as core_run_episodes

register_resolvers()


class _UserNames(Sequence):
    """A live view of :func:`wcrl.envs.users.available_users` (``in`` checks, ``list()``, messages)."""

    @staticmethod
    def _names() -> list[str]:
        from .envs.users import available_users

        return available_users()

    def __getitem__(self, i):
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __contains__(self, name) -> bool:
        return name in self._names()

    def __repr__(self) -> str:
        return repr(self._names())


#: every simulated user: conf/user/*.yaml and the registered ones (wcrl.envs.users.register_user)
USERS = _UserNames()
COLUMNS = ["assist", "user", "episodes", "success_rate", "crash_rate", "step_ratio", "steps", "clearance_m", "time_s",
           "episode_time_s", "agreeability", "reward", "full_success"]


def conf_option(group: str, name: str) -> DictConfig:
    """``conf/<group>/<name>.yaml`` of the packaged configs, loaded as it is (no composition)."""
    import wcrl.conf

    path = Path(wcrl.conf.__file__).parent / group / f"{name}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise ValueError(f"unknown {group} {name!r}; expected one of {known}")
    return OmegaConf.load(path)


def load_user_config(name: str) -> DictConfig:
    """The simulated user ``name`` as a DictConfig (``conf/user/<name>.yaml`` or a registered user:
    :func:`wcrl.envs.users.load_user`)."""
    from .envs.users import load_user

    return load_user(name)


def _eval_task(cfg: DictConfig, e: DictConfig) -> None:
    t = cfg.task
    t.reset_mode = "eval"
    t.scenario = str(e.scenario)
    t.eval_start_jitter = float(e.start_jitter)
    t.eval_yaw_jitter_deg = float(e.yaw_jitter_deg)
    if e.get("max_steps"):
        t.max_steps = int(e.max_steps)


def build(cfg: DictConfig, user, num_envs: int, seed: int):
    """(env, policy, name) for ``cfg.assist`` (a checkpoint or "none") with the simulated ``user``
    (a name of ``conf/user/`` or a user config: Hydra ``_target_`` and its arguments)."""
    user = load_user_config(user) if isinstance(user, str) else user
    from wcrl.envs import user_passthrough_policy

    e = cfg.eval
    if str(cfg.assist).lower() in ("none", "null", ""):
        from wcrl.envs import make_env

        pcfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
        OmegaConf.set_struct(pcfg, False)
        pcfg.user = user
        _eval_task(pcfg, e)
        env = make_env(pcfg, seed=seed, num_envs=num_envs)
        return env, user_passthrough_policy(), "none"
    if str(cfg.assist) in DLAFF_ASSISTS:
        return _build_dlaff(cfg, user, num_envs, seed)

    def configure(pcfg: DictConfig) -> None:  # the evaluated user, its intent model, no randomisation
        pcfg.user = user
        if OmegaConf.select(cfg, "task.user_model") is not None:  # the evaluated user's intent model
            pcfg.task.user_model = cfg.task.user_model
        pcfg.randomization = cfg.randomization
        _eval_task(pcfg, e)

    env, policy, pcfg = load_policy(str(cfg.assist), cfg.world, num_envs=num_envs, seed=seed,
                                    what="assistive-model checkpoint", require_mode="shared_control", configure=configure)
    return env, policy, str(pcfg.algo.name)


DLAFF_ASSISTS = ("dlaff_sonar", "dlaff_lidar")


def _build_dlaff(cfg: DictConfig, user: DictConfig, num_envs: int, seed: int):
    """The DLAFF potential field (Sec. 4.5.2, Table 4.3) damping the user's command. For
    ``dlaff_lidar`` the chair also carries the front LiDAR of ``conf/sensors/lidar.yaml`` (the user
    policy and the risk keep reading the sonars)."""
    from wcrl.baselines.dlaff import DLAFFModule, build_dlaff
    from wcrl.envs import make_env

    baseline = conf_option("baseline", str(cfg.assist))
    pcfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    OmegaConf.set_struct(pcfg, False)
    pcfg.user = user
    key = str(baseline.sensor_key)
    if key not in pcfg.sensors.range_sensors:
        pcfg.sensors.range_sensors[key] = conf_option("sensors", key).range_sensors[key]
    _eval_task(pcfg, cfg.eval)
    env = make_env(pcfg, seed=seed, num_envs=num_envs)
    plain = OmegaConf.to_container(pcfg, resolve=True)
    dlaff = build_dlaff(OmegaConf.to_container(baseline, resolve=True), plain["robot"], plain["sensors"]["range_sensors"])
    return env, DLAFFModule(dlaff, action_key="user_action"), str(baseline.name)


def run_episodes(env, policy, episodes: int, deterministic: bool, k: float, keep_xy: int = 1) -> list[dict]:
    """``episodes`` episodes over the env's chairs (batched, partial resets: :func:`wcrl.eval.run_episodes`);
    one row per episode (:func:`wcrl.eval.episode_metrics`, agreeability with ``k``); the trajectories
    of the first ``keep_xy`` episodes, with the world they ran in (``scene``, ``route``: what they are drawn on)."""
    base = env.base_env
    max_steps = base.task.max_steps
    dt = base.sim.physics.control_period
    etype = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    rows = []
    for ep in core_run_episodes(env, policy, episodes, exploration=etype):
        m = episode_metrics(ep, dt, max_steps, precision="float64", agreeability_k=k)
        keep = ep.index < keep_xy
        rows.append(_shared_row(ep.index, m, ep.xy if keep else None, ep.crash_xy if keep else None,
                                (ep.world, ep.arena) if keep else None, ep.route if keep else None))
    return rows


#: the keys of a row that are drawn, not tabled: the trajectory, its crashes, its world and its start and goals
DRAW_KEYS = ("xy", "crash_xy", "scene", "route")


def _shared_row(ep: int, m: dict, xy=None, crash_xy=None, scene=None, route=None) -> dict:
    """The row of one episode in ``shared_episodes.csv``'s columns, from :func:`wcrl.eval.episode_metrics`,
    plus :data:`DRAW_KEYS` (``scene``: the episode's (world, arena), None: ``cfg.world``'s file)."""
    return {
        "episode": ep, "goals_reached": m["goals_reached"], "n_goals": m["n_goals"], "success_rate": m["goal_success"],
        "full_success": m["full_success"], "crash": m["crash"], "steps": m["steps"], "step_ratio": m["step_ratio"],
        "time_s": m["time_s"], "clearance_m": m["mean_clearance_m"], "agreeability": m["agreeability"],
        "reward": m["reward"],
        "xy": np.zeros((0, 2), np.float32) if xy is None else np.asarray(xy).reshape(-1, 2),
        "crash_xy": np.zeros((0, 2), np.float32) if crash_xy is None else np.asarray(crash_xy).reshape(-1, 2),
        "scene": scene, "route": route,
    }


def _fresh() -> dict:
    """Running sums of one episode (for building rows by hand: tests/test_evaluate_shared.py)."""
    return {"steps": 0, "psi": 0.0, "clear": 0.0, "reward": 0.0, "xy": [], "crash_xy": []}


def _row(ep: int, s: dict, reached: int, n_goals: int, crashed: bool, max_steps: int, dt: float) -> dict:
    """The row of an episode given by its running sums :func:`_fresh` (the metric set of
    :func:`wcrl.eval.episode_metrics`, from sums)."""
    steps = s["steps"]
    m = {"goals_reached": reached, "n_goals": n_goals, "goal_success": reached / n_goals,
         "full_success": reached >= n_goals and not crashed, "crash": crashed, "steps": steps,
         "step_ratio": steps / max_steps, "time_s": steps * dt, "mean_clearance_m": s["clear"] / steps,
         "agreeability": s["psi"] / steps, "reward": s["reward"]}
    return _shared_row(ep, m, s["xy"], s["crash_xy"])


def summarise(rows: list[dict], assist: str, user: str) -> dict:
    ok = [r["time_s"] for r in rows if r["full_success"]]
    mean = lambda key: float(np.mean([float(r[key]) for r in rows]))  # noqa: E731
    return {
        "assist": assist, "user": user, "episodes": len(rows), "success_rate": mean("success_rate"),
        "crash_rate": mean("crash"), "step_ratio": mean("step_ratio"), "steps": mean("steps"),
        "clearance_m": float(sum(r["clearance_m"] * r["steps"] for r in rows) / sum(r["steps"] for r in rows)),
        "time_s": float(np.mean(ok)) if ok else float("nan"), "episode_time_s": mean("time_s"),
        "agreeability": float(sum(r["agreeability"] * r["steps"] for r in rows) / sum(r["steps"] for r in rows)),
        "reward": mean("reward"), "full_success": mean("full_success"),
    }


def markdown(summary: Iterable[dict]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in summary:
        lines.append("| " + " | ".join(f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def evaluate_user(cfg: DictConfig, user, label: str | None = None) -> tuple[dict, list[dict]]:
    """Summary and episode rows of ``cfg.assist`` with one simulated user (a name or a config)."""
    e = cfg.eval
    label = label or (user if isinstance(user, str) else str(user.get("name", "user")))
    env, policy, name = build(cfg, user, int(e.num_envs), int(cfg.seed))
    try:
        rows = run_episodes(env, policy, int(e.episodes), bool(e.deterministic), float(e.agreeability_k),
                            keep_xy=int(e.draw_episodes))
    finally:
        env.close()
    for r in rows:
        r["user"], r["assist"] = label, name
    return summarise(rows, name, label), rows


def evaluate(cfg: DictConfig, out_dir: Path) -> list[dict]:
    out_dir.mkdir(parents=True, exist_ok=True)
    users = [str(u) for u in cfg.users]
    summary, episodes = [], []
    for user in users:
        s, rows = evaluate_user(cfg, user)
        summary.append(s)
        episodes += rows
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in s.items()), flush=True)
    with open(out_dir / "shared_eval.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(summary)
    cols = [c for c in episodes[0] if c not in DRAW_KEYS]
    with open(out_dir / "shared_episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows([{c: r[c] for c in cols} for r in episodes])
    (out_dir / "shared_eval.md").write_text(markdown(summary))
    (out_dir / "shared_eval.json").write_text(json.dumps({"summary": summary, "assist": str(cfg.assist)}, indent=2))
    draw_trajectories(cfg, [r for r in episodes if len(r["xy"])], out_dir / "trajectories.png",
                      f"{summary[0]['assist']} on {cfg.world.name} ({cfg.eval.scenario})")
    print(f"wrote {out_dir / 'shared_eval.md'}")
    return summary


def draw_trajectories(cfg: DictConfig, rows: list[dict], path: Path, title: str) -> list[Path]:
    """Draw each episode of ``rows`` over the world it ran in (``row["scene"]``), one figure per world
    (:func:`wcrl.render.save_trajectories_png`): ``path`` for the first, ``<stem>_2.png``, ... for further
    ones; an episode of a generated building or the arena with its own start pose and goals. Rows
    without a scene (read back from JSON: ``wcrl.reproduce``) ran in ``cfg.world``'s file; no rows: that
    world alone (none for ``world=procedural``, which has no file). Returns the paths written."""
    from .render import save_trajectories_png
    from .sim.world import load_world_config

    unseen = any(r.get("scene") is None for r in rows) or (not rows and cfg.world.get("generator") is None)
    world = load_world_config(cfg.world) if unseen else None
    return save_trajectories_png(rows, path, lambda r: f"{r['assist']} / {r['user']} ({r['goals_reached']}/{r['n_goals']})",
                                 title, world)


@hydra.main(config_path=CONFIG_PATH, config_name="evaluate_shared", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .cli import one_line_errors
    from .validation import validate

    with one_line_errors():
        validate("evaluate_shared", cfg)
        evaluate(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    from .cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
