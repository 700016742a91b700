"""Where does an assistive model stop its user? Its overrides of the user's forward command by place (issue 17).

    python -m wcrl.reproduce braking --checkpoint P [--user twitchy] [--steps 4000] [--num-envs 4] [--seed 0]
                                     [--worlds training,track] [--out docs/results/ch4/braking]

The UC-SAC objective (Eq. 4.5-4.6) weighs the shared-control reward (Eq. 4.13-4.14: survival, proximity, speed)
against the KL to the user's action prior, with the weight alpha that the dual update (Eq. 4.7-4.9) sets from the
target divergence. A model that brakes where its user drives on has learnt there that stopping pays more than
following; where it learnt that shows in its training data. This runs the model (its mean action, as the
tables evaluate it) with the simulated ``--user`` (default: the checkpoint's own) for about ``--steps`` steps
(``--num-envs`` chairs, episodes restarting as they end, seeded) in each of ``--worlds``:

* ``training``: the model's training world as its checkpoint stores it (the procedural buildings with the
  generator settings it trained with), training resets;
* ``track``: the shared-control evaluation's scenario (``conf/evaluate_shared.yaml``: the combined WST
  scenario, all 11 goals, the tables' start jitter).

Each step is binned by the passage width the side sonars see (:func:`wcrl.envs.risk.passage_width`, the bins
of :mod:`wcrl.reproduce.risk_scale`) and by the smallest sonar reading (:data:`RANGE_BANDS`). Per bin: the
share of the steps, the share of the user's forward commands (normalised v > :data:`FORWARD`) that the agent
turns into a stop or a reverse (its v < 0), and the mean normalised v of the agent and of the user. Writes
``<out>/<name>.md`` and ``.json`` (``<name>``: the run folder's name for ``<run>/checkpoints/*.pt``, else
the file's stem).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from .common import RESULTS

__all__ = ["FORWARD", "RANGE_BANDS", "WORLDS", "bins", "measure", "braking_table", "run_braking", "add_parser"]

#: a user command counts as forward above this normalised linear speed
FORWARD = 0.1
#: (label, low, high) bands of the smallest sonar reading, m: the chassis next to a wall (the track's 1 m
#: corridor leaves 0.18 m a side), within half a metre of one, and clear of both
RANGE_BANDS = (("min sonar < 0.3 m", 0.0, 0.3), ("min sonar 0.3-0.5 m", 0.3, 0.5), ("min sonar >= 0.5 m", 0.5, math.inf))
WORLDS = ("training", "track")


def run_name(checkpoint: str | Path) -> str:
    """``uc_sac_twitchy_imminent_s0`` for ``.../uc_sac_twitchy_imminent_s0/checkpoints/best.pt``, else the stem."""
    p = Path(checkpoint)
    return p.parent.parent.name if p.parent.name == "checkpoints" else p.stem


def _build(checkpoint: str, user: str | None, world: str, num_envs: int, seed: int):
    """(env, policy, user name) of ``checkpoint`` in ``world`` (:data:`WORLDS`)."""
    from ..eval.checkpoints import load_policy
    from ..evaluate_shared import build, load_user_config

    if world == "training":
        name = {}

        def configure(cfg):
            if user is not None:
                cfg.user = load_user_config(user)
            name["user"] = str(cfg.user.get("name", user))

        env, policy, _ = load_policy(checkpoint, None, num_envs=num_envs, seed=seed, what="assistive-model checkpoint",
                                     require_mode="shared_control", configure=configure)
        return env, policy, name["user"]
    if world == "track":
        from ..config import compose
        from ..eval.checkpoints import open_checkpoint

        if user is None:
            user = str(open_checkpoint(checkpoint, "assistive-model checkpoint").cfg.user.name)
        cfg = compose("evaluate_shared", [f"assist={checkpoint}", f"eval.num_envs={num_envs}"])
        env, policy, _ = build(cfg, user, num_envs, seed)
        return env, policy, user
    raise ValueError(f"unknown braking world {world!r}; known: {', '.join(WORLDS)}")


def measure(checkpoint: str, world: str, user: str | None = None, steps: int = 4000, num_envs: int = 4, seed: int = 0) -> dict:
    """Roll ``checkpoint`` out in ``world`` and summarise per bin (:func:`bins`); plus ``steps``, ``episodes``,
    ``crashes``, ``goals`` and ``user``."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..envs.risk import Risk, passage_width, sensor_groups
    from ..envs.shared_control import _transforms

    if steps < 1 or num_envs < 1:
        raise ValueError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    env, policy, user_name = _build(str(checkpoint), user, world, num_envs, seed)
    try:
        mounts = np.asarray(env.base_env.sim.layouts["sonar"].mounts, dtype=float).reshape(-1, 3)
        risk = next((t for t in _transforms(env.transform) if isinstance(t, Risk)), None)  # the run's side sonars
        groups = risk.groups if risk is not None else sensor_groups(mounts[:, 2], mounts[:, 0])
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = env.rollout(math.ceil(steps / num_envs), policy, break_when_any_done=False)
    finally:
        env.close()
    sonar = td["sonar"].reshape(-1, td["sonar"].shape[-1]).numpy()
    user_v = td["user_action"].reshape(-1, td["user_action"].shape[-1])[:, 0].numpy()
    agent_v = td["action"].reshape(-1, td["action"].shape[-1])[:, 0].numpy()
    nxt = td["next"]
    out = {"user": user_name, "steps": int(len(sonar)), "episodes": int(nxt["done"].sum()),
           "crashes": int(nxt["crash"].sum()), "goals": int(nxt["goal_reached"].sum())}
    out["bins"] = bins(passage_width(sonar, groups, mounts[:, 1]), sonar.min(-1), user_v, agent_v)
    return out


def bins(width, min_range, user_v, agent_v) -> dict:
    """``{label: {"steps", "share", "forward", "brake", "agent_v", "user_v"}}`` over the passage-width bins of
    :data:`wcrl.reproduce.risk_scale.SUBSETS` and :data:`RANGE_BANDS`: ``forward`` the bin's steps with the user's
    v above :data:`FORWARD`, ``brake`` the share of those where the agent's v is below 0 (NaN when none)."""
    from .risk_scale import SUBSETS

    width, min_range = np.asarray(width, dtype=float), np.asarray(min_range, dtype=float)
    user_v, agent_v = np.asarray(user_v, dtype=float), np.asarray(agent_v, dtype=float)
    masks = [(label, width < below) for label, below in SUBSETS]
    masks += [(label, (min_range >= lo) & (min_range < hi)) for label, lo, hi in RANGE_BANDS]
    out = {}
    for label, m in masks:
        fwd = m & (user_v > FORWARD)
        out[label] = {"steps": int(m.sum()), "share": float(m.mean()) if len(m) else math.nan, "forward": int(fwd.sum()),
                      "brake": float((agent_v[fwd] < 0).mean()) if fwd.any() else math.nan,
                      "agent_v": float(agent_v[m].mean()) if m.any() else math.nan,
                      "user_v": float(user_v[m].mean()) if m.any() else math.nan}
    return out


def _f(x: float, fmt: str) -> str:
    return "-" if x != x else format(x, fmt)


def braking_table(name: str, checkpoint: str, results: dict, steps: int, num_envs: int, seed: int) -> str:
    """The Markdown of ``results`` ({world: measure(...)})."""
    user = next(iter(results.values()))["user"] if results else "-"
    head = (f"`{name}` ({checkpoint}) with the {user} user, its mean action: about {steps} steps per world ({num_envs} "
            f"chairs, seed {seed}). `training`: its training world as stored, training resets; `track`: the "
            "shared-control evaluation's combined WST scenario. brake | user forward: the share of the user's forward "
            f"commands (v > {FORWARD}) the agent turns into a stop or reverse (v < 0); v normalised. "
            f"`python -m wcrl.reproduce braking --checkpoint {checkpoint} --user {user} --steps {steps} --num-envs {num_envs} "
            f"--seed {seed}`.")
    lines = ["| world | states | steps (share) | user forward | brake \\| user forward | agent v | user v |",
             "|---|---|---|---|---|---|---|"]
    eps = ["| world | steps | episodes ended | crashes | goals reached |", "|---|---|---|---|---|"]
    for world, m in results.items():
        eps.append(f"| {world} | {m['steps']} | {m['episodes']} | {m['crashes']} | {m['goals']} |")
        for label, b in m["bins"].items():
            lines.append(f"| {world} | {label} | {b['steps']} ({b['share']:.1%}) | {b['forward']} | {_f(b['brake'], '.0%')} "
                         f"| {_f(b['agent_v'], '+.2f')} | {_f(b['user_v'], '+.2f')} |")
    return head + "\n\n" + "\n".join(lines) + "\n\n" + "\n".join(eps) + "\n"


def run_braking(args: argparse.Namespace) -> dict:
    worlds = [w for w in str(args.worlds).split(",") if w]
    unknown = [w for w in worlds if w not in WORLDS]
    if unknown or not worlds:
        raise SystemExit(f"error: --worlds: one or more of {', '.join(WORLDS)}, got {args.worlds!r}")
    if args.steps < 1 or args.num_envs < 1:
        raise SystemExit("error: --steps and --num-envs must be >= 1")
    results = {}
    for world in worlds:
        results[world] = measure(args.checkpoint, world, args.user, args.steps, args.num_envs, args.seed)
        b = results[world]["bins"]
        print(f"{world:9s} {results[world]['user']}: brake | user forward, all {_f(b['all']['brake'], '.0%')}, "
              f"{RANGE_BANDS[0][0]} {_f(b[RANGE_BANDS[0][0]]['brake'], '.0%')} ({b[RANGE_BANDS[0][0]]['share']:.0%} of the steps)",
              flush=True)
    name = run_name(args.checkpoint)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = braking_table(name, str(args.checkpoint), results, args.steps, args.num_envs, args.seed)
    (out / f"{name}.md").write_text(text)
    (out / f"{name}.json").write_text(json.dumps({"checkpoint": str(args.checkpoint), "steps": args.steps, "num_envs": args.num_envs,
                                                  "seed": args.seed, "results": results}, indent=1))
    print(text)
    return results


def add_parser(sub) -> None:
    p = sub.add_parser("braking", help="where an assistive model stops its user's forward command, training world against track (issue 17)")
    p.add_argument("--checkpoint", required=True, help="an assistive-model checkpoint (uc_sac / sac_agreeability)")
    p.add_argument("--user", default=None, help="the simulated user (default: the checkpoint's own)")
    p.add_argument("--steps", type=int, default=4000, help="steps per world, all chairs together (default 4000)")
    p.add_argument("--num-envs", type=int, default=4, help="chairs side by side (default 4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--worlds", default=",".join(WORLDS), help=f"comma-separated, of {', '.join(WORLDS)}")
    p.add_argument("--out", default=str(RESULTS / "ch4" / "braking"), help="where <name>.md and .json go (default docs/results/ch4/braking)")
