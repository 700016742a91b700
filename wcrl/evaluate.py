"""Evaluate a trained policy over many episodes per scenario (Sec. 3.5.2, Tables 3.4-3.5).

    python -m wcrl.evaluate checkpoint=policies/sac_wst/policy.pt world=wst_unseen eval.episodes=100
    python -m wcrl.evaluate checkpoint=... eval.safety=true          # RL(safe): Sec. 3.5.2, Fig. 3.10

The policy is rebuilt from the configuration stored in the checkpoint (algo, sensors, robot, so
the observation is assembled exactly as in training); ``world`` and the ``eval`` block come from
the command line. Each episode starts at the scenario's start pose moved by a small jitter
(``eval.start_jitter``, ``eval.yaw_jitter_deg``: with a deterministic policy and a deterministic
simulator, 100 episodes from one pose would be 100 copies of one) and runs the scenario's
subgoals in order.

Per scenario: full-scenario success, goal success (reached subgoals / subgoals), collisions per
episode, completion time in seconds and in steps (successful episodes), episode reward, mean
clearance; plus the policy's decision latency at batch 1 (p50/p99) and its control rate.
Written as ``eval_summary.{csv,md,json}``, ``eval_episodes.csv`` and ``trajectories.png``: the first
``eval.draw_episodes`` episodes of each scenario, each over the world it ran in (:func:`draw_trajectories`:
one figure per world; ``world=procedural`` and ``world=arena`` change worlds between episodes and chairs,
their further worlds go to ``trajectories_2.png``, ..., and each of their episodes is drawn with its own
start pose and goals).
"""
from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs.utils import ExplorationType

from .config import CONFIG_PATH, register_resolvers
from .eval import episode_metrics, load_policy as _load_policy, run_episodes as core_run_episodes, stored_config as _stored_config

register_resolvers()

SUMMARY_COLUMNS = ["world", "scenario", "policy", "episodes", "full_success", "goal_success", "collisions_per_episode",
                   "time_s", "steps", "reward", "mean_clearance_m"]


def load_policy(checkpoint: str | Path, world: DictConfig | None = None, task_overrides: dict | None = None, num_envs=None):
    """(env, policy, cfg) for a checkpoint: the env built as in training, the policy with its weights
    (:func:`wcrl.eval.load_policy`, the one loading path)."""
    return _load_policy(checkpoint, world, task_overrides, num_envs)


def decision_latency(policy, env, samples: int = 1000) -> dict[str, float]:
    """p50 / p99 wall time of one policy decision at batch 1 (no env step), and the rate."""
    td = env.reset()
    if td.batch_size:  # a batched env: one chair's input
        td = td[:1]
    times = []
    with torch.no_grad():
        for i in range(samples + 20):
            t0 = time.perf_counter()
            policy(td.clone(False))
            if i >= 20:
                times.append(time.perf_counter() - t0)
    p50, p99 = np.percentile(times, [50, 99])
    return {"p50_ms": 1e3 * p50, "p99_ms": 1e3 * p99, "rate_hz": 1.0 / p50}


def run_episodes(env, policy, scenario: str, episodes: int, deterministic: bool) -> list[dict]:
    """``episodes`` episodes of ``scenario`` from its start (:func:`wcrl.eval.run_episodes`); one row per
    episode with :func:`wcrl.eval.episode_metrics` (float32 reductions, as the tables always had)."""
    env.base_env.set_scenario(scenario)
    dt = env.base_env.sim.physics.control_period
    max_steps = env.base_env.task.max_steps
    etype = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    rows = []
    for ep in core_run_episodes(env, policy, episodes, max_steps=max_steps, exploration=etype):
        m = episode_metrics(ep, dt, max_steps, precision="float32")
        nxt = ep.next
        rows.append({
            "scenario": scenario, "episode": ep.index, "success": m["full_success"], "goals_reached": m["goals_reached"],
            "n_goals": m["n_goals"], "collisions": m["collisions"], "steps": m["steps"], "time_s": m["time_s"],
            "reward": m["reward"], "mean_clearance_m": m["mean_clearance_m"], "safety_stops": m["safety_stops"],
            "xy": ep.xy, "crash_xy": ep.crash_xy, "scene": (ep.world, ep.arena), "route": ep.route,  # drawn on / with
            # per step, after it: (x, y, yaw), nearest range reading, subgoals reached so far
            "trace": {"pose": nxt["true_pose"].numpy(), "clearance": nxt["clearance"].reshape(-1).numpy(),
                      "subgoal_index": nxt["subgoal_index"].reshape(-1).numpy()},
        })
    return rows


def summarise(rows: list[dict], world: str, policy_name: str) -> dict:
    ok = [r for r in rows if r["success"]]
    return {
        "world": world, "scenario": rows[0]["scenario"], "policy": policy_name, "episodes": len(rows),
        "full_success": float(np.mean([r["success"] for r in rows])),
        "goal_success": float(np.mean([r["goals_reached"] / r["n_goals"] for r in rows])),
        "collisions_per_episode": float(np.mean([r["collisions"] for r in rows])),
        "time_s": float(np.mean([r["time_s"] for r in ok])) if ok else float("nan"),
        "steps": float(np.mean([r["steps"] for r in rows])),
        "reward": float(np.mean([r["reward"] for r in rows])),
        "mean_clearance_m": float(np.mean([r["mean_clearance_m"] for r in rows])),
    }


def write_tables(summary: list[dict], episodes: list[dict], out: Path, extra: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "eval_summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_COLUMNS)
        w.writeheader()
        w.writerows(summary)
    cols = [c for c in episodes[0] if c not in ("xy", "crash_xy", "trace", "scene", "route")] if episodes else []
    with open(out / "eval_episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows([{c: r[c] for c in cols} for r in episodes])
    lines = ["| " + " | ".join(SUMMARY_COLUMNS) + " |", "|" + "---|" * len(SUMMARY_COLUMNS)]
    for r in summary:
        lines.append("| " + " | ".join(f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in SUMMARY_COLUMNS) + " |")
    lines += ["", f"Decision latency at batch 1: p50 {extra['p50_ms']:.3f} ms, p99 {extra['p99_ms']:.3f} ms ({extra['rate_hz']:.0f} Hz)."]
    (out / "eval_summary.md").write_text("\n".join(lines) + "\n")
    (out / "eval_summary.json").write_text(json.dumps({"summary": summary, "latency": extra}, indent=2))


def draw_trajectories(rows: list[dict], out_dir: Path, policy_name: str, world=None) -> list[Path]:
    """Draw each episode of ``rows`` over the world it ran in, one figure per world
    (:func:`wcrl.render.save_trajectories_png`): ``trajectories.png`` for the first, ``trajectories_2.png``,
    ... for further ones (``world=procedural``: each chair's generated buildings, ``world=arena``: each
    obstacle layout), an episode of a generated building or the arena with its own start pose and goals.
    With several worlds each title says which world of how many it is. No rows: ``world`` alone.
    Returns the paths written."""
    from .render import save_trajectories_png

    return save_trajectories_png(rows, out_dir / "trajectories.png",
                                 lambda r: f"{r['scenario']} #{r['episode']} ({r['goals_reached']}/{r['n_goals']})",
                                 lambda w: f"{policy_name} on {w.name}", world)


def eval_task_overrides(e: DictConfig | None = None) -> dict:
    """The task overrides of a table run: evaluation resets with the ``eval`` group's start jitter
    (``conf/evaluate.yaml``: 0.1 m / 5 deg); ``e`` defaults to that file's ``eval`` node, so diagnostic
    scripts start their episodes as the tables do."""
    if e is None:
        from .config import compose
        e = compose("evaluate").eval
    return {"reset_mode": "eval", "eval_start_jitter": float(e.start_jitter), "eval_yaw_jitter_deg": float(e.yaw_jitter_deg)}


def stored_config(checkpoint: str | Path) -> DictConfig:
    """The training config stored in ``checkpoint`` (verified, allowlist-checked, current layout), nothing built."""
    return _stored_config(checkpoint)


def refuse_shared_control(checkpoint: str | Path) -> None:
    """``wcrl.evaluate`` runs autonomous-navigation policies; a shared-control model needs its user."""
    mode = OmegaConf.select(stored_config(checkpoint), "task.reward.mode")
    if mode == "shared_control":
        raise ValueError(f"checkpoint: {str(checkpoint)!r} is a shared-control model (task.reward.mode=shared_control); "
                         f"wcrl.evaluate runs autonomous policies: use python -m wcrl.evaluate_shared assist={checkpoint}")


def evaluate(cfg: DictConfig, out_dir: Path) -> dict:
    e = cfg.eval
    refuse_shared_control(cfg.checkpoint)
    overrides = eval_task_overrides(e)
    if e.max_steps:
        overrides["max_steps"] = int(e.max_steps)
    num_envs = e.get("num_envs")
    env, policy, pcfg = load_policy(cfg.checkpoint, cfg.world, overrides, int(num_envs) if num_envs else None)
    env.set_seed(int(cfg.seed))
    name = pcfg.algo.name
    if e.safety:
        from .safety import SafetyFilter

        base = env.base_env
        key = base.range_keys[0]
        r = base.sim.robot
        policy = SafetyFilter(base.sim.layouts[key], r.max_linear_speed, r.max_angular_speed, float(e.safety_range), key,
                              robot=r, horizon=float(e.safety_horizon), stop_clearance=float(e.safety_stop_clearance),
                              policy=policy, resamples=int(e.safety_resamples))  # conf/evaluate.yaml
        name += "(safe)"
    world = env.base_env.world
    names = list(e.scenarios) if e.scenarios else [s.name for s in world.scenarios if s.train]
    # Sec. 3.5.2: the safe variant samples; eval.safety_sampling=resample (default) keeps the mean action
    # and samples only while the filter stops it (wcrl/safety.py), =always samples every action
    deterministic = bool(e.deterministic) and not (e.safety and e.get("safety_sampling", "resample") == "always")
    summary, episodes = [], []
    for sc in names:
        rows = run_episodes(env, policy, sc, int(e.episodes), deterministic)
        episodes += rows
        summary.append(summarise(rows, world.name, name))
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in summary[-1].items()))
    latency = decision_latency(policy, env, int(e.latency_samples))
    write_tables(summary, episodes, out_dir, latency)
    draw_trajectories([r for r in episodes if r["episode"] < int(e.draw_episodes)], out_dir, name, world)
    env.close()
    print(f"latency p50 {latency['p50_ms']:.3f} ms p99 {latency['p99_ms']:.3f} ms; wrote {out_dir / 'eval_summary.md'}")
    return {"summary": summary, "latency": latency}


@hydra.main(config_path=CONFIG_PATH, config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .cli import one_line_errors
    from .validation import validate

    with one_line_errors():
        validate("evaluate", cfg)
        evaluate(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    from .cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
