"""Which checkpoint of a training run to ship: a fixed rule on the training world only.

    python -m wcrl.reproduce select --run outputs/train/baseline_seed0 [--episodes 10]

The candidates are the run's ``checkpoints/best.pt``, ``last.pt`` and every kept ``step_<N>.pt``
(``train.keep_every``), those of step ``--from-step`` or later when it is given (the plateau's window,
fixed before any candidate is scored). Each is evaluated on ``wst_train``'s Sc.1 and Sc.2 from their starts
(``--episodes`` each, the tables' start jitter, seed ``--seed``) and scored by
:func:`wcrl.reproduce.runs.selection_score` (the mean full success over Sc.1 and Sc.2, then the mean
episode return): the same rule that picks a seed. ``wst_unseen`` never enters the choice. Writes
``select.md`` (and ``select.json``) into ``--out`` (default: the run dir) and prints the chosen path.
A candidate's evaluation (``<out>/select/<name>/``) is reused when it was run on the same file
(sha256) with the same settings, so a selection cut off by a session's end goes on where it stopped.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import re
from pathlib import Path

from .common import eval_config
from .runs import selection_score


def _step(path: Path) -> int:
    return int(re.sub(r"\D", "", path.stem) or 0)


def candidates(run_dir: Path, from_step: int = 0) -> list[Path]:
    """``best.pt``, ``last.pt`` and the kept ``step_<N>.pt`` with ``N >= from_step``, in step order."""
    ck = run_dir / "checkpoints"
    steps = sorted((p for p in ck.glob("step_*.pt") if _step(p) >= from_step), key=_step)
    return [p for p in [ck / "best.pt", ck / "last.pt", *steps] if p.is_file()]


def _evaluate_cached(path: Path, folder: Path, settings: dict) -> dict:
    """``wcrl.evaluate`` of one candidate into ``folder``, or its earlier result there when that was run on
    the same file (sha256) with the same ``settings``."""
    from ..evaluate import evaluate

    key = {**settings, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    stamp, summary = folder / "select_settings.json", folder / "eval_summary.json"
    if stamp.is_file() and summary.is_file():
        try:
            if json.loads(stamp.read_text()) == key:
                return json.loads(summary.read_text())
        except (ValueError, OSError):
            pass  # unreadable: evaluate again
    stamp.unlink(missing_ok=True)
    res = evaluate(eval_config(str(path), "wst_train", settings["episodes"], False, seed=settings["seed"],
                               max_steps=settings["max_steps"], scenarios=["sc1", "sc2"],
                               overrides=["eval.latency_samples=10"]
                               + ([f"eval.num_envs={settings['num_envs']}"] if settings["num_envs"] else [])),
                   folder)
    stamp.write_text(json.dumps(key))
    return res


def select(run_dir: str | Path, episodes: int = 10, seed: int = 0, out: str | Path | None = None,
           max_steps: int | None = None, num_envs: int | None = None, from_step: int = 0) -> dict:
    """Evaluate every candidate of ``run_dir`` on wst_train and return ``{"chosen": path, "rows": [...]}``."""
    run_dir = Path(run_dir)
    cands = candidates(run_dir, from_step)
    if not cands:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/best.pt, last.pt or step_<N>.pt to choose from")
    out = Path(out) if out is not None else run_dir
    settings = {"episodes": episodes, "seed": seed, "max_steps": max_steps, "num_envs": num_envs}
    rows, best, best_score = [], None, None
    for path in cands:
        res = _evaluate_cached(path, out / "select" / path.stem, settings)
        score = selection_score(res["summary"])
        by = {r["scenario"]: r for r in res["summary"]}
        rows.append({"checkpoint": str(path), "score": list(score),
                     **{f"{sc}_full_success": float(by[sc]["full_success"]) for sc in ("sc1", "sc2") if sc in by},
                     **{f"{sc}_goal_success": float(by[sc]["goal_success"]) for sc in ("sc1", "sc2") if sc in by}})
        if best_score is None or score > best_score:
            best, best_score = path, score
    window = f", step files from {from_step}" if from_step else ""
    lines = [f"Checkpoint choice for `{run_dir}` on wst_train, {episodes} episodes of Sc.1 and Sc.2 each, seed {seed}{window} "
             "(mean full success, then mean return; `python -m wcrl.reproduce select`).", "",
             "| checkpoint | Sc.1 full | Sc.1 goals | Sc.2 full | Sc.2 goals | mean return | chosen |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {Path(r['checkpoint']).name} | {r.get('sc1_full_success', float('nan')):.2f} | "
                     f"{r.get('sc1_goal_success', float('nan')):.2f} | {r.get('sc2_full_success', float('nan')):.2f} | "
                     f"{r.get('sc2_goal_success', float('nan')):.2f} | {r['score'][1]:.1f} | "
                     f"{'yes' if r['checkpoint'] == str(best) else ''} |")
    out.mkdir(parents=True, exist_ok=True)
    (out / "select.md").write_text("\n".join(lines) + "\n")
    result = {"chosen": str(best), "episodes": episodes, "seed": seed, "from_step": from_step, "rows": rows}
    (out / "select.json").write_text(json.dumps(result, indent=1))
    print("\n".join(lines))
    print(f"chosen: {best}")
    return result


def add_parser(sub) -> None:
    p = sub.add_parser("select", help="the checkpoint of a run to ship, chosen on wst_train only")
    p.add_argument("--run", required=True, help="a training run dir (with checkpoints/)")
    p.add_argument("--episodes", type=int, default=10, help="episodes of Sc.1 and of Sc.2 per candidate")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--out", default=None, help="where select.md goes (default: the run dir)")
    p.add_argument("--num-envs", type=int, default=None, help="chairs run side by side per evaluation")
    p.add_argument("--from-step", type=int, default=0,
                   help="only step_<N>.pt with N >= this (best.pt and last.pt stay candidates)")


def main(args: argparse.Namespace) -> dict:
    if args.episodes < 1:
        raise SystemExit("error: --episodes must be >= 1")
    return select(args.run, args.episodes, args.seed, args.out, args.max_steps, args.num_envs, args.from_step)
