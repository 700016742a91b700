"""The main job: drive the chair through a world's scenarios and write the picture and metrics.

    python -m wcrl.drive                              # WST track, scripted path follower
    python -m wcrl.drive world=wst_unseen drive.policy=random seed=3

For every scenario (or ``drive.scenarios``), one evaluation episode from the scenario's start
(``task.reset_mode=eval``) driven by the scripted :class:`~wcrl.drivers.PathFollower` or by
random actions (``world=arena`` and ``world=procedural`` draw each episode's start and goals: random
only). Writes, in the Hydra run directory (``outputs/drive/<date>/``):

- ``trajectories.png``: the world seen from above with each episode's trajectory and crashes, each
  episode over the world it ran in (:func:`wcrl.render.save_trajectories_png`): ``world=procedural``
  generates a building every ``regenerate_every`` episodes and ``world=arena`` re-samples its obstacles
  every ``respawn_every`` episodes, their further worlds go to ``trajectories_2.png``, ..., each
  episode drawn with its own start pose and goals;
- ``metrics.json``, ``metrics.csv``, ``metrics.md``: per scenario, full success, goals reached /
  subgoals, collisions, steps, time (s), episode reward, mean and minimum clearance, and why the
  episode ended.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from wcrl.config import CONFIG_PATH, register_resolvers
from wcrl.envs import make_env
from wcrl.drivers import PathFollower, RandomDriver, front_slice
from wcrl.eval import DriverPolicy, episode_metrics, run_episodes

register_resolvers()

METRIC_COLUMNS = ["scenario", "policy", "success", "goals_reached", "n_goals", "goal_success", "collisions", "steps", "time_s",
                  "reward", "mean_clearance_m", "min_clearance_m", "end"]


def run_episode(env, scenario: str, driver) -> tuple[dict, dict]:
    """One evaluation episode (:func:`wcrl.eval.run_episodes` with the driver as a
    :class:`~wcrl.eval.DriverPolicy`); returns (metrics row, trajectory record for the picture)."""
    env.set_scenario(scenario)
    base = env.base_env
    dt = base.sim.physics.control_period
    range_key = base.range_keys[0]
    policy = DriverPolicy(driver, range_key, front_slice(range_key))
    ep = run_episodes(env, policy, 1)[0]
    m = episode_metrics(ep, dt, base.task.max_steps)
    reached, n_goals, end = m["goals_reached"], m["n_goals"], m["end"]
    row = {
        "scenario": scenario, "policy": type(driver).__name__, "success": m["full_success"],
        "goals_reached": reached, "n_goals": n_goals, "goal_success": m["goal_success"],
        "collisions": m["collisions"], "steps": m["steps"], "time_s": round(m["time_s"], 2), "reward": round(m["reward"], 2),
        "mean_clearance_m": round(m["mean_clearance_m"], 3), "min_clearance_m": round(m["min_clearance_m"], 3), "end": end,
    }
    traj = {"xy": ep.path_xy, "crash_xy": ep.crash_xy, "label": f"{scenario} ({end}, {reached}/{n_goals})",
            "scene": (ep.world, ep.arena), "route": ep.route}  # the rows of wcrl.render.save_trajectories_png
    return row, traj


def write_metrics(rows: list[dict], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(rows, indent=2))
    with open(out / "metrics.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=METRIC_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(METRIC_COLUMNS) + " |", "|" + "---|" * len(METRIC_COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in METRIC_COLUMNS) + " |")
    (out / "metrics.md").write_text("\n".join(lines) + "\n")


def drive(cfg: DictConfig, out_dir: Path) -> list[dict]:
    env = make_env(cfg)
    world = env.base_env.world
    names = list(cfg.drive.scenarios) if cfg.drive.scenarios else [s.name for s in world.scenarios]
    rows, trajs = [], []
    for name in names:
        scenario = world.scenario(name)
        if cfg.drive.policy == "scripted":
            driver = PathFollower(list(scenario.path) if scenario.path and len(scenario.path) > 1 else [(scenario.start.x, scenario.start.y)],
                                  lookahead=cfg.drive.lookahead, cruise=cfg.drive.cruise,
                                  turn_done_deg=cfg.drive.get("turn_done_deg"))
        elif cfg.drive.policy == "random":
            driver = RandomDriver(int(cfg.seed))
        else:
            raise ValueError(f"unknown drive.policy {cfg.drive.policy!r}; expected 'scripted' or 'random'")
        if (world.procedural is not None or env.base_env.task.worlds is not None) and cfg.drive.policy == "scripted":
            raise ValueError("the scripted driver follows fixed reference paths; the arena and the generated buildings "
                             "have random goals: use drive.policy=random")
        row, traj = run_episode(env, name, driver)
        rows.append(row)
        trajs.append(traj)
        print(" ".join(f"{k}={v}" for k, v in row.items()))
    write_metrics(rows, out_dir)
    from wcrl.render import save_trajectories_png

    paths = save_trajectories_png(trajs, out_dir / "trajectories.png", lambda t: t["label"],
                                  lambda w: f"{w.name}: {cfg.drive.policy} driver", world)
    env.close()
    print(f"wrote {', '.join(str(p) for p in paths)} and {out_dir / 'metrics.md'}")
    return rows


@hydra.main(config_path=CONFIG_PATH, config_name="drive", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .cli import one_line_errors
    from .validation import validate

    with one_line_errors():
        validate("drive", cfg)
        out = Path(HydraConfig.get().runtime.output_dir) / cfg.drive.out_dir
        (out / "config.yaml").parent.mkdir(parents=True, exist_ok=True)
        (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
        drive(cfg, out)


def cli_main() -> None:
    """The ``wcrl-drive`` console script: :func:`main` with one-line errors (wcrl.cli)."""
    from .cli import run as _run_cli

    _run_cli(main)


if __name__ == "__main__":
    from .cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
