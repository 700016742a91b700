"""How often does a world's training start see open space? Saturated range sensors per start (issue 16).

    python -m wcrl.reproduce coverage [--worlds procedural wst_train empty_hall] [--resets 60] [--set k=v ...]

A policy only knows the inputs its training worlds show it. In an open hall every sonar reads its
maximum (3 m: nothing in range), a state that never occurs along the WST track's corridors, and
there the shipped policies turn on the spot whatever the goal heading says (the hall check,
:mod:`wcrl.reproduce.hall`). This counts, over ``--resets`` training resets of 4 chairs per world
(``task.reset_mode=train``: the starts training draws, Sec. 3.5.1 on the track, random free poses
in generated buildings), how many of the range sensors read at least 99.5 % of their maximum, and
prints the share of starts with all of them, at least 9 and at least 6 saturated. ``--set`` passes
Hydra overrides to every world, e.g. ``--set world.generator.open_hall_p=0`` (only meaningful for
``procedural``). Writes ``<out>/coverage.md``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .common import RESULTS

__all__ = ["saturated_counts", "coverage_table", "run_coverage", "add_parser"]

NUM_ENVS = 4


def saturated_counts(world: str, resets: int = 60, seed: int = 0, overrides=()) -> tuple[np.ndarray, int]:
    """(saturated sensors per start [resets * 4], sensors per reading) over training resets of ``world``."""
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("train", [f"world={world}", *overrides])
    env = make_env(cfg, seed=int(seed), num_envs=NUM_ENVS)
    try:
        base = env.base_env
        key = base.tasks[0].range_keys[0]
        max_range = float(cfg.sensors.range_sensors[key].max_range)
        counts = []
        for _ in range(int(resets)):
            ranges = env.reset()[key].reshape(NUM_ENVS, -1)
            counts.append((ranges >= 0.995 * max_range).sum(-1).numpy())
        return np.concatenate(counts), int(ranges.shape[-1])
    finally:
        env.close()


def coverage_table(rows: list[tuple[str, np.ndarray, int]], resets: int, seed: int, overrides) -> str:
    flag = "".join(f" --set {o}" for o in overrides)
    names = " ".join(name for name, _, _ in rows)
    lines = [f"Range sensors reading their maximum at training starts (`python -m wcrl.reproduce coverage --worlds {names} "
             f"--resets {resets} --seed {seed}{flag}`): {resets} resets of {NUM_ENVS} chairs per world.", "",
             "| world | starts | all saturated | >= 9 | >= 6 | mean saturated |", "|---|---|---|---|---|---|"]
    for name, c, n in rows:
        lines.append(f"| {name} | {len(c)} | {np.mean(c == n):.1%} | {np.mean(c >= 9):.1%} | {np.mean(c >= 6):.1%} | "
                     f"{c.mean():.2f} of {n} |")
    return "\n".join(lines + [""])


def run_coverage(args: argparse.Namespace) -> dict:
    if args.resets < 1:
        raise SystemExit("error: --resets must be >= 1")
    rows = [(w, *saturated_counts(w, args.resets, args.seed, args.set)) for w in args.worlds]
    text = coverage_table(rows, args.resets, args.seed, args.set)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "coverage.md").write_text(text)
    print(text)
    return {name: c for name, c, _ in rows}


def add_parser(sub) -> None:
    p = sub.add_parser("coverage", help="the share of training starts whose range sensors see nothing in range (issue 16)")
    p.add_argument("--worlds", nargs="+", default=["procedural", "wst_train", "empty_hall"])
    p.add_argument("--resets", type=int, default=60, help=f"resets of {NUM_ENVS} chairs per world (default 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="Hydra overrides for every world")
    p.add_argument("--out", default=str(RESULTS), help="where coverage.md goes (default docs/results)")
