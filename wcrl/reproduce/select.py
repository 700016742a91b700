"""Which checkpoint of a training run to ship: a fixed rule on the training world only.

    python -m wcrl.reproduce select --run outputs/train/baseline_seed0 [--episodes 10]

The candidates are the run's ``checkpoints/best.pt``, ``last.pt`` and every kept ``step_<N>.pt``
(``train.keep_every``). Each is evaluated on ``wst_train``'s Sc.1 and Sc.2 from their starts
(``--episodes`` each, the tables' start jitter, seed ``--seed``) and scored by
:func:`wcrl.reproduce.runs.selection_score` (the mean full success over Sc.1 and Sc.2, then the mean
episode return): the same rule that picks a seed. ``wst_unseen`` never enters the choice. Writes
``select.md`` (and ``select.json``) into ``--out`` (default: the run dir) and prints the chosen path.
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from .common import eval_config
from .runs import selection_score


def candidates(run_dir: Path) -> list[Path]:
    ck = run_dir / "checkpoints"
    steps = sorted(ck.glob("step_*.pt"), key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    return [p for p in [ck / "best.pt", ck / "last.pt", *steps] if p.is_file()]


def select(run_dir: str | Path, episodes: int = 10, seed: int = 0, out: str | Path | None = None,
           max_steps: int | None = None, num_envs: int | None = None) -> dict:
    """Evaluate every candidate of ``run_dir`` on wst_train and return ``{"chosen": path, "rows": [...]}``."""
    from ..evaluate import evaluate

    run_dir = Path(run_dir)
    cands = candidates(run_dir)
    if not cands:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/best.pt, last.pt or step_<N>.pt to choose from")
    out = Path(out) if out is not None else run_dir
    rows, best, best_score = [], None, None
    for path in cands:
        res = evaluate(eval_config(str(path), "wst_train", episodes, False, seed=seed, max_steps=max_steps,
                                   scenarios=["sc1", "sc2"], overrides=["eval.latency_samples=10"]
                                   + ([f"eval.num_envs={num_envs}"] if num_envs else [])),
                       out / "select" / path.stem)
        score = selection_score(res["summary"])
        by = {r["scenario"]: r for r in res["summary"]}
        rows.append({"checkpoint": str(path), "score": list(score),
                     **{f"{sc}_full_success": float(by[sc]["full_success"]) for sc in ("sc1", "sc2") if sc in by},
                     **{f"{sc}_goal_success": float(by[sc]["goal_success"]) for sc in ("sc1", "sc2") if sc in by}})
        if best_score is None or score > best_score:
            best, best_score = path, score
    lines = [f"Checkpoint choice for `{run_dir}` on wst_train, {episodes} episodes of Sc.1 and Sc.2 each, seed {seed} "
             "(mean full success, then mean return; `python -m wcrl.reproduce select`).", "",
             "| checkpoint | Sc.1 full | Sc.1 goals | Sc.2 full | Sc.2 goals | mean return | chosen |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {Path(r['checkpoint']).name} | {r.get('sc1_full_success', float('nan')):.2f} | "
                     f"{r.get('sc1_goal_success', float('nan')):.2f} | {r.get('sc2_full_success', float('nan')):.2f} | "
                     f"{r.get('sc2_goal_success', float('nan')):.2f} | {r['score'][1]:.1f} | "
                     f"{'yes' if r['checkpoint'] == str(best) else ''} |")
    out.mkdir(parents=True, exist_ok=True)
    (out / "select.md").write_text("\n".join(lines) + "\n")
    result = {"chosen": str(best), "episodes": episodes, "seed": seed, "rows": rows}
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


def main(args: argparse.Namespace) -> dict:
    if args.episodes < 1:
        raise SystemExit("error: --episodes must be >= 1")
    return select(args.run, args.episodes, args.seed, args.out, args.max_steps, args.num_envs)
