"""In-training evaluation curves of several runs side by side (experiments, provenance).

    python -m wcrl.reproduce curves --runs outputs/train/a outputs/train/b [--keys success_sc1 goals_sc2]
                                    [--out docs/results/curves] [--name compare]

Reads what ``wcrl.train`` logs after every in-training evaluation (the CSV logger's
``<run>/logs/<exp>/scalars/eval/<key>.csv``, rows ``step,value``; ``procedural/success`` names a world's
own evaluation) and writes ``<out>/<name>.png`` (one panel per key, one line per run) and
``<out>/<name>.md``: per run and key, the evaluations, the last value, the best and where it came,
and the mean of the last five; the x axis is env steps. The in-training evaluations are a few
deterministic episodes each: curves to compare, never a table's figures (those need 100 episodes per
cell).
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from .common import RESULTS

__all__ = ["read_curves", "curves_table", "plot_curves", "run_curves", "add_parser"]

DEFAULT_KEYS = ("success_sc1", "goals_sc1", "success_sc2", "goals_sc2")


def _eval_dir(run: Path) -> Path:
    dirs = sorted(run.glob("logs/*/scalars/eval"))
    if not dirs:
        raise FileNotFoundError(f"{run}: no in-training evaluation logs (logs/<exp>/scalars/eval/*.csv; CSV logger)")
    return dirs[0]


def read_curves(run: str | Path, keys=None) -> dict[str, np.ndarray]:
    """{key: array of (step, value) rows} of ``run``'s in-training evaluations; ``keys`` None: every key."""
    root = _eval_dir(Path(run))
    if keys is None:
        keys = sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.csv"))
    out = {}
    for key in keys:
        path = root / f"{key}.csv"
        if not path.is_file():
            continue
        rows = []
        with path.open() as f:
            for i, row in enumerate(csv.reader(f)):
                if not row:
                    continue
                try:
                    rows.append((float(row[0]), float(row[1])))
                except (ValueError, IndexError):
                    if i == 0:  # a header row
                        continue
                    raise ValueError(f"{path}: line {i + 1} is not 'step,value': {row!r}") from None
        out[key] = np.asarray(rows, dtype=np.float64).reshape(-1, 2)
    return out


def curves_table(curves: dict[str, dict[str, np.ndarray]], command: str) -> str:
    lines = [f"In-training evaluation curves (`{command}`): a few deterministic episodes per evaluation, to compare "
             "runs, not a table's figures.", "",
             "| run | key | evaluations | steps | last | best (at step) | mean of last 5 |", "|---|---|---|---|---|---|---|"]
    for run, by_key in curves.items():
        for key, rows in by_key.items():
            if len(rows) == 0:
                lines.append(f"| {run} | {key} | 0 | - | - | - | - |")
                continue
            i = int(np.argmax(rows[:, 1]))
            lines.append(f"| {run} | {key} | {len(rows)} | {rows[0, 0]:.0f}-{rows[-1, 0]:.0f} | {rows[-1, 1]:.3f} | "
                         f"{rows[i, 1]:.3f} ({rows[i, 0]:.0f}) | {rows[-5:, 1].mean():.3f} |")
    return "\n".join(lines) + "\n"


def plot_curves(curves: dict[str, dict[str, np.ndarray]], keys, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(keys)
    cols = min(2, n)
    rows_n = -(-n // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(6.5 * cols, 3.4 * rows_n), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        for run, by_key in curves.items():
            rows = by_key.get(key)
            if rows is not None and len(rows):
                ax.plot(rows[:, 0], rows[:, 1], "o-", ms=2.5, lw=1.0, label=run, alpha=0.85)
        ax.set_title(key)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run_curves(args: argparse.Namespace) -> dict:
    runs = [Path(r) for r in args.runs]
    keys = list(args.keys) if args.keys else list(DEFAULT_KEYS)
    curves = {r.name: read_curves(r, keys) for r in runs}
    if len(set(curves)) != len(runs):
        raise SystemExit("error: two runs share a folder name; give runs with distinct names")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m wcrl.reproduce curves --runs " + " ".join(str(r) for r in runs) + " --keys " + " ".join(keys)
    text = curves_table(curves, command)
    (out / f"{args.name}.md").write_text(text)
    plot_curves(curves, keys, out / f"{args.name}.png")
    print(text)
    print(f"wrote {out / (args.name + '.md')} and {out / (args.name + '.png')}")
    return curves


def add_parser(sub) -> None:
    p = sub.add_parser("curves", help="in-training evaluation curves of several runs side by side")
    p.add_argument("--runs", nargs="+", required=True, help="training run folders (outputs/train/<run>)")
    p.add_argument("--keys", nargs="+", default=None, help=f"eval keys (default {' '.join(DEFAULT_KEYS)})")
    p.add_argument("--out", default=str(RESULTS / "curves"), help="output folder (default docs/results/curves)")
    p.add_argument("--name", default="curves", help="file stem of the .md and .png (default curves)")
