"""Drive a world's scenarios with a planner baseline and write the evaluation tables (Table 3.4 rows).

    python -m wcrl.baselines.run_planner                          # baseline=dwa, world=wst_train
    python -m wcrl.baselines.run_planner world=wst_unseen planner.episodes=10
    python -m wcrl.baselines.run_planner baseline.dwa.path_weight=0.5 planner.scenarios=[sc1]

For every scenario (``planner.scenarios``, default the world's training scenarios), ``planner.episodes``
evaluation episodes from the scenario's start (``task.reset_mode=eval``; ``planner.start_jitter``
and ``planner.yaw_jitter_deg`` move the start per episode as in ``wcrl.evaluate``; with no jitter
the planner and the simulator are deterministic, so one episode says it all), the planner
choosing every control step's action from the ground-truth pose (perfect localisation, see
:mod:`wcrl.baselines.dwa`). Writes, in the Hydra run directory
(``outputs/planner/<baseline>/<world>/<date>/``), the same files as ``wcrl.evaluate``:

- ``eval_summary.{csv,md,json}``: per scenario, full success, goal success, collisions per
  episode, time (s, successful episodes), steps, reward, mean clearance; and the planner's
  decision latency (p50 / p99 of every ``act`` call during the episodes, A* replans included:
  they are the p99 tail) with its rate;
- ``eval_episodes.csv``: one row per episode (with ``end``: success / crash / overturn / stuck /
  max_steps, minimum clearance, A* plans and failures);
- ``trajectories.png``: the world from above with the driven trajectories and crashes.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..config import CONFIG_PATH, register_resolvers

register_resolvers()


def make_planner(cfg: DictConfig, world, scenario, control_period: float, arena=None):
    """The planner of ``cfg.baseline`` for one scenario (only ``dwa`` so far)."""
    name = cfg.baseline.get("name")
    if name == "dwa":
        from .dwa import build_dwa_planner

        return build_dwa_planner(cfg.baseline, world, scenario.subgoals, OmegaConf.to_container(cfg.robot, resolve=True),
                                 control_period=control_period, arena=arena)
    raise ValueError(f"run_planner drives planner baselines (baseline=dwa); got baseline {name!r}. "
                     "DLAFF is a shared-control filter: it runs through the shared-control evaluation.")


def episode_end(td, steps: int, max_steps: int, n_goals: int) -> str:
    """Why the episode ended, from its last step's keys (:func:`wcrl.eval.end_reason`)."""
    from ..eval import end_reason

    return end_reason(bool(td["crash"]), bool(td["terminated"]), int(td["subgoal_index"]), n_goals, steps, max_steps)


def run_episode(env, scenario: str, planner, episode: int = 0) -> tuple[dict, list[float]]:
    """One episode (:func:`wcrl.eval.run_episodes`, the planner as a :class:`~wcrl.eval.DriverPolicy`);
    returns (episode row in ``wcrl.evaluate``'s format, per-decision wall times)."""
    from ..eval import DriverPolicy, episode_metrics, run_episodes

    base = env.base_env
    base.set_scenario(scenario)
    policy = DriverPolicy(planner, base.range_keys[0], time_decisions=True)
    ep = run_episodes(env, policy, 1)[0]
    m = episode_metrics(ep, base.sim.physics.control_period, base.task.max_steps)
    row = {
        "scenario": scenario, "episode": episode, "success": m["full_success"], "goals_reached": m["goals_reached"],
        "n_goals": m["n_goals"], "collisions": m["collisions"], "steps": m["steps"], "time_s": round(m["time_s"], 2),
        "reward": round(m["reward"], 2), "mean_clearance_m": round(m["mean_clearance_m"], 4),
        "min_clearance_m": round(m["min_clearance_m"], 4), "end": m["end"], "safety_stops": 0,
        "plans": len(getattr(planner, "plans", [])), "plan_failures": int(getattr(planner, "plan_failures", 0)),
        "xy": ep.path_xy, "crash_xy": ep.crash_xy.astype(float).reshape(-1, 2),
    }
    return row, policy.times


def latency(times: list[float]) -> dict[str, float]:
    """p50 / p99 / max decision time in ms, the p50 rate and the count (:func:`wcrl.eval.latency`)."""
    from ..eval import latency as _latency

    return _latency(times)


def run(cfg: DictConfig, out_dir: Path) -> dict:
    from ..envs import make_env
    from ..evaluate import summarise, write_tables
    from ..render import save_world_png

    p = cfg.planner
    OmegaConf.set_struct(cfg, False)
    cfg.task.reset_mode = "eval"
    cfg.task.eval_start_jitter = float(p.start_jitter)
    cfg.task.eval_yaw_jitter_deg = float(p.yaw_jitter_deg)
    if p.max_steps:
        cfg.task.max_steps = int(p.max_steps)
    env = make_env(cfg)
    env.set_seed(int(cfg.seed))
    base = env.base_env
    world = base.world
    if world.procedural is not None or base.task.worlds is not None or base.task._generated is not None:
        raise ValueError(f"world {world.name!r} has procedural obstacles or generated buildings and random goals: the "
                         "planner baseline runs on the fixed-scenario worlds (wst_train, wst_unseen, real_circuit)")
    names = list(p.scenarios) if p.scenarios else [s.name for s in world.scenarios if s.train]
    control_period = base.sim.physics.control_period
    summary, episodes, all_times, plan_ms = [], [], [], []
    label = str(cfg.baseline.name).upper()
    for name in names:
        planner = make_planner(cfg, world, world.scenario(name), control_period)
        rows = []
        for ep in range(int(p.episodes)):
            row, times = run_episode(env, name, planner, ep)
            rows.append(row)
            all_times += times
            plan_ms += [pl["time_ms"] for pl in planner.plans]
            print(" ".join(f"{k}={v}" for k, v in row.items() if k not in ("xy", "crash_xy")), flush=True)
        episodes += rows
        summary.append(summarise(rows, world.name, label))
    lat = latency(all_times)
    lat["astar_p50_ms"] = float(np.median(plan_ms)) if plan_ms else math.nan
    lat["astar_max_ms"] = float(np.max(plan_ms)) if plan_ms else math.nan
    write_tables(summary, episodes, out_dir, lat)
    extra = (f"A* plans: {len(plan_ms)}, p50 {lat['astar_p50_ms']:.1f} ms, max {lat['astar_max_ms']:.1f} ms; "
             f"max decision {lat['max_ms']:.1f} ms over {lat['decisions']} decisions (this CPU). "
             "Localisation: ground-truth pose (perfect localisation, the thesis used AMCL); map: the world file "
             "rasterised (the thesis used a laser-SLAM map).")
    with open(out_dir / "eval_summary.md", "a") as fh:
        fh.write(extra + "\n")
    ends = {}
    for r in episodes:
        ends.setdefault(r["scenario"], []).append(r["end"])
    (out_dir / "planner_info.json").write_text(json.dumps({"baseline": OmegaConf.to_container(cfg.baseline, resolve=True),
                                                           "latency": lat, "ends": ends}, indent=2))
    show = [r for r in episodes if r["episode"] < int(p.draw_episodes)]
    trajs = [{"xy": r["xy"], "label": f"{r['scenario']} #{r['episode']} ({r['end']}, {r['goals_reached']}/{r['n_goals']})",
              "crashes": r["crash_xy"]} for r in show]
    save_world_png(world, out_dir / "trajectories.png", trajectories=trajs, title=f"{label} on {world.name}")
    env.close()
    print(f"decision latency p50 {lat['p50_ms']:.2f} ms p99 {lat['p99_ms']:.2f} ms ({lat['rate_hz']:.0f} Hz); "
          f"wrote {out_dir / 'eval_summary.md'} and {out_dir / 'trajectories.png'}")
    return {"summary": summary, "latency": lat, "episodes": episodes}


@hydra.main(config_path=CONFIG_PATH, config_name="planner", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from ..cli import one_line_errors
    from ..validation import validate

    with one_line_errors():
        validate("planner", cfg)
        out = Path(HydraConfig.get().runtime.output_dir) / cfg.planner.out_dir
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
        run(cfg, out)


if __name__ == "__main__":
    from ..cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
