"""The scale of the Eq. 4.10-4.11 risk where the assistive agents train and where they are tested (issue 17).

    python -m wcrl.reproduce risk_scale [--steps 3000] [--num-envs 2] [--seed 0]
                                        [--worlds arena,procedural,wst_train,wst_train_scripted] [--users optimal,laggy]
                                        [--override KEY=VALUE ...]

For each world of ``--worlds`` (:data:`WORLDS`) and each user of ``--users``, the simulated user of
``+experiment=assist`` (``task.user_model``, the frozen autonomous policy, with the user's noise model)
drives alone (:func:`wcrl.envs.shared_control.user_passthrough_policy`) for ``--steps`` steps
(``--num-envs`` chairs side by side, episodes restarting as they end; seeded). Every step's state is
binned by the width of the passage the chair is in (:func:`wcrl.envs.risk.passage_width`: the nearest
left and right side sonar readings plus the chair's width) into :data:`SUBSETS`, and the risk of the
user's command there (``risk`` = [r_v, r_w], the transform the agent is trained with,
``task.risk``) is summarised by :func:`wcrl.envs.risk.risk_scale_stats`: its p10 / p50 / p90 and
the fraction of steps above 0.5 (where the UC-SAC loss keeps less than half of the KL to the user,
Eq. 4.12), with the step reward of Eq. 4.13-4.14 there (``task.reward``: its mean and the share of
steps below 0, the crash and stuck steps left out). Writes ``<out>/risk_scale.md`` and ``risk_scale.json`` (default ``docs/results/ch4/``).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from .common import RESULTS

__all__ = ["WORLDS", "SCRIPTED", "SUBSETS", "USERS", "world_config", "measure", "reward_stats", "risk_scale_table", "run_risk_scale",
           "add_parser"]

#: the worlds measured, as Hydra overrides of ``+experiment=assist``: the arena (Sec. 4.5.1, the thesis's
#: training world); the Chapter 3 generator (the assistive default since issue 17), a new building every
#: episode (training keeps one for 20 episodes; a few thousand steps would otherwise see two buildings);
#: the test track's combined scenario (all 11 goals from the start, the tables' 0.1 m / 5 deg start
#: jitter); and the same scenario driven by the scripted path follower (:data:`SCRIPTED`)
WORLDS = {
    "arena": ("world=arena",),
    "procedural": ("world=procedural", "world.generator.regenerate_every=1"),
    "wst_train": ("world=wst_train", "task.reset_mode=eval", "task.scenario=combined", "task.eval_start_jitter=0.1",
                  "task.eval_yaw_jitter_deg=5"),
    "wst_train_scripted": ("world=wst_train", "task.reset_mode=eval", "task.scenario=combined"),
}
#: worlds driven not by the simulated user but by :class:`wcrl.drivers.PathFollower` along the scenario's
#: reference path (``python -m wcrl.drive``'s settings: collision-free through all 11 goals), one episode
#: to its end whatever ``--steps``; the risk is that of the follower's command: a command that passes the
#: track's 0.9 m doors and 1 m corridors safely, which the simulated user never reaches
SCRIPTED = ("wst_train_scripted",)
USERS = ("optimal", "laggy")
#: (label, the passage width the state is narrower than, m): every state; the track's 1-1.5 m corridors and
#: 1.4 m ramp (5 cm over 1.5 m for the estimate's noise); its 0.9 m doors and 1 m corridors
SUBSETS = (("all", math.inf), ("passage < 1.55 m", 1.55), ("passage < 1.2 m", 1.2))
THRESHOLD = 0.5


def world_config(world: str, user: str, overrides=()):
    """The ``train`` config of ``+experiment=assist`` in ``world`` (a key of :data:`WORLDS`) with ``user``."""
    from ..config import compose

    if world not in WORLDS:
        raise ValueError(f"unknown risk_scale world {world!r}; known: {sorted(WORLDS)}")
    return compose("train", ["+experiment=assist", f"user={user}", *WORLDS[world], *overrides])


def measure(cfg, steps: int, seed: int = 0, num_envs: int = 2, scripted: bool = False) -> dict:
    """Roll the simulated user of ``cfg`` (a shared-control ``train`` config) out unassisted for about
    ``steps`` steps (``num_envs`` chairs x ceil(steps / num_envs)), or with ``scripted`` one episode of the
    path follower along ``task.scenario``'s reference path (the risk of its command), and summarise the
    risk per :data:`SUBSETS`: ``{"steps", "episodes", "crashes", "goals", "subsets": {label:
    risk_scale_stats + "share" (of all steps), "clearance_p50" (m, the chassis's ground-truth obstacle
    distance)}}``."""
    import torch

    from ..drivers import PathFollower, front_slice
    from ..envs.factory import make_env
    from ..envs.risk import Risk, passage_width, risk_scale_stats, sensor_groups
    from ..envs.shared_control import _transforms, user_passthrough_policy
    from ..eval import DriverPolicy

    if steps < 1 or num_envs < 1:
        raise ValueError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    env = make_env(cfg, seed=seed, num_envs=None if scripted else num_envs)
    try:
        mounts = np.asarray(env.base_env.sim.layouts["sonar"].mounts, dtype=float).reshape(-1, 3)
        side_deg = float(((cfg.get("task") or {}).get("risk") or {}).get("side_deg", 75.0))
        groups = sensor_groups(mounts[:, 2], mounts[:, 0], side_deg)
        if scripted:
            path = env.base_env.world.scenario(cfg.task.scenario).path
            policy = DriverPolicy(PathFollower(list(path), lookahead=0.6, cruise=0.6), "sonar", front_slice("sonar"))
            td = env.rollout(int(env.base_env.task.max_steps), policy, break_when_any_done=True)
            risk_tr = next(t for t in _transforms(env.transform) if isinstance(t, Risk))
            with torch.no_grad():
                td.set("risk", risk_tr.compute(td["sonar"], td["action"]))
        else:
            td = env.rollout(math.ceil(steps / num_envs), user_passthrough_policy(), break_when_any_done=False)
    finally:
        env.close()
    risk = td["risk"].reshape(-1, td["risk"].shape[-1]).numpy()
    width = passage_width(td["sonar"].reshape(-1, td["sonar"].shape[-1]).numpy(), groups, mounts[:, 1])
    clearance = td["clearance"].reshape(-1).numpy()
    nxt = td["next"]
    reward = nxt["reward"].reshape(-1).numpy()
    ended = (nxt["terminated"].reshape(-1) | nxt["truncated"].reshape(-1)).numpy()
    out = {"steps": int(len(risk)), "episodes": int(nxt["done"].sum()), "crashes": int(nxt["crash"].sum()),
           "goals": int(nxt["goal_reached"].sum()), "subsets": {}}
    for label, below in SUBSETS:
        mask = width < below
        s = risk_scale_stats(risk[mask], THRESHOLD)
        s["share"] = float(mask.mean())
        s["clearance_p50"] = float(np.median(clearance[mask])) if mask.any() else math.nan
        s.update(reward_stats(reward[mask & ~ended]))
        out["subsets"][label] = s
    return out


def reward_stats(reward) -> dict:
    """``{"reward_mean", "reward_below_0"}`` of the step rewards ``reward`` (NaN when empty)."""
    r = np.asarray(reward, dtype=float).reshape(-1)
    if not len(r):
        return {"reward_mean": math.nan, "reward_below_0": math.nan}
    return {"reward_mean": float(r.mean()), "reward_below_0": float((r < 0).mean())}


def _f(x: float, fmt: str = ".2f") -> str:
    return "-" if x != x else format(x, fmt)


def risk_scale_table(results: dict, steps: int, num_envs: int, seed: int, overrides=()) -> str:
    """The Markdown of ``results`` ({world: {user: measure(...)}})."""
    lines = ["| world | user | states | steps (share) | r_v p10 / p50 / p90 | r_w p10 / p50 / p90 | r_v > 0.5 | r_w > 0.5 "
             "| either > 0.5 | clearance p50 (m) | step reward mean | reward < 0 |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    eps = ["| world | user | steps | episodes ended | crashes | goals reached |", "|---|---|---|---|---|---|"]
    for world, by_user in results.items():
        for user, m in by_user.items():
            eps.append(f"| {world} | {user} | {m['steps']} | {m['episodes']} | {m['crashes']} | {m['goals']} |")
            for label, s in m["subsets"].items():
                pct = {k: " / ".join(_f(s[k][q]) for q in ("p10", "p50", "p90")) for k in ("r_v", "r_w")}
                lines.append(f"| {world} | {user} | {label} | {s['steps']} ({s['share']:.1%}) | {pct['r_v']} | {pct['r_w']} "
                             f"| {_f(s['r_v']['above'], '.0%')} | {_f(s['r_w']['above'], '.0%')} "
                             f"| {_f(s['any_above'], '.0%')} | {_f(s['clearance_p50'])} "
                             f"| {_f(s.get('reward_mean', math.nan), '+.3f')} | {_f(s.get('reward_below_0', math.nan), '.0%')} |")
    per = math.ceil(steps / num_envs)
    head = (f"The simulated user alone (`task.user_model` with the user's noise, unassisted), {num_envs * per} steps per "
            f"world and user ({num_envs} chairs x {per}), seed {seed}; `risk` = [r_v, r_w] of Eq. 4.10-4.11 as the "
            "agent is trained with it (`task.risk`). States binned by the passage width the side sonars see "
            "(nearest left + nearest right reading + the chair's 0.64 m: `envs/risk.py` `passage_width`); "
            "wst_train: the combined scenario from its start; wst_train_scripted: the same driven once to its end by "
            "the scripted path follower (`python -m wcrl.drive`: collision-free through the 0.9 m doors and 1 m "
            "corridors the user never reaches), the risk of its command; procedural: a new building every episode. "
            "Step reward: Eq. 4.13-4.14 with `task.reward` (the steps that end an episode left out). "
            "`python -m wcrl.reproduce risk_scale`.")
    if overrides:
        head += " Overrides: " + " ".join(f"`{o}`" for o in overrides) + "."
    return head + "\n\n" + "\n".join(lines) + "\n\n" + "\n".join(eps) + "\n"


def run_risk_scale(args: argparse.Namespace) -> dict:
    worlds = [w for w in str(args.worlds).split(",") if w]
    users = [u for u in str(args.users).split(",") if u]
    unknown = [w for w in worlds if w not in WORLDS]
    if unknown or not worlds or not users:
        raise SystemExit(f"error: --worlds: one or more of {sorted(WORLDS)}, got {args.worlds!r}; --users: {args.users!r}")
    if args.steps < 1 or args.num_envs < 1:
        raise SystemExit("error: --steps and --num-envs must be >= 1")
    results: dict = {}
    for world in worlds:
        results[world] = {}
        for user in (["path follower"] if world in SCRIPTED else users):
            cfg = world_config(world, users[0] if world in SCRIPTED else user, args.override)
            m = measure(cfg, args.steps, args.seed, args.num_envs, scripted=world in SCRIPTED)
            results[world][user] = m
            s = m["subsets"]
            print(f"{world:10s} {user:8s} narrow {s[SUBSETS[1][0]]['share']:.1%} r_v p50 all {s['all']['r_v']['p50']:.2f} "
                  f"narrow {_f(s[SUBSETS[1][0]]['r_v']['p50'])}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = risk_scale_table(results, args.steps, args.num_envs, args.seed, args.override)
    (out / "risk_scale.md").write_text(text)
    (out / "risk_scale.json").write_text(json.dumps({"steps": args.steps, "num_envs": args.num_envs, "seed": args.seed,
                                                     "overrides": list(args.override), "results": results}, indent=1))
    print(text)
    return results


def add_parser(sub) -> None:
    p = sub.add_parser("risk_scale", help="the Eq. 4.10-4.11 risk's scale in the training worlds and on the track (issue 17)")
    p.add_argument("--steps", type=int, default=3000, help="steps per world and user (default 3000)")
    p.add_argument("--num-envs", type=int, default=2, help="chairs side by side (default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--worlds", default=",".join(WORLDS), help=f"comma-separated, of {', '.join(WORLDS)}")
    p.add_argument("--users", default=",".join(USERS), help="comma-separated simulated users (default optimal,laggy)")
    p.add_argument("--out", default=str(RESULTS / "ch4"), help="where risk_scale.md and .json go (default docs/results/ch4)")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="more Hydra overrides for every world's config, e.g. task.user_model.checkpoint=policies/generalist/policy.pt")
