"""Regenerate Table 3.4 (RL and RL(safe), training and unseen env) from a checkpoint.

    python scripts/table3_4.py [--checkpoint policies/sac_wst/policy.pt] [--episodes 100] [--out docs/results]
                               [--from-shipped | --dwa-from-shipped]

Writes ``table3_4.md`` (wcrl's numbers with the thesis's in brackets) and, per world and variant,
the evaluation folder (summary, episodes, trajectories on the map). The DWA rows come from
``wcrl.baselines.run_planner`` (A* + DWA, ground-truth localisation); TEB is not implemented and
the table says so.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from wcrl.evaluate import evaluate
from wcrl.reproduce import eval_config, load_manifest, table_3_4

ROOT = Path(__file__).resolve().parents[1]


def dwa_summary(world: str, args, out: Path) -> list[dict]:
    """The DWA rows (wcrl.baselines.run_planner): stored under docs/results/planners with
    ``--from-shipped``, else run with ``--planner-episodes`` episodes (start jitter 0.1 m / 5 deg)."""
    if args.from_shipped or args.dwa_from_shipped:
        stored = ROOT / "docs" / "results" / "planners" / f"dwa_{world}" / "eval_summary.json"
        return json.loads(stored.read_text())["summary"] if stored.exists() else []
    from wcrl.baselines.run_planner import run
    from wcrl.config import compose

    cfg = compose("planner", [f"world={world}", f"planner.episodes={args.planner_episodes}", "planner.start_jitter=0.1",
                              "planner.yaw_jitter_deg=5"] + ([f"planner.max_steps={args.max_steps}"] if args.max_steps else []))
    return run(cfg, out / "table3_4" / f"{world}_dwa")["summary"]


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=None, help="default: the 'baseline' entry of policies/manifest.yaml")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--planner-episodes", type=int, default=5, help="DWA episodes per scenario (deterministic but for the start jitter)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results"))
    ap.add_argument("--from-shipped", action="store_true",
                    help="RL rows from the evaluations ship_policy.py stored beside the checkpoint, RL(safe) rows from an "
                         "earlier run's folders under --out, DWA rows from docs/results/planners: nothing is run")
    ap.add_argument("--dwa-from-shipped", action="store_true",
                    help="only the DWA rows from docs/results/planners (the RL rows are run)")
    args = ap.parse_args(argv)
    ckpt = args.checkpoint or str(ROOT / load_manifest(ROOT / "policies" / "manifest.yaml")["baseline"])
    out = Path(args.out)
    results = {}
    for world in ("wst_train", "wst_unseen"):
        for variant, safety in (("RL", False), ("RL(safe)", True)):
            folder = out / "table3_4" / f"{world}_{'safe' if safety else 'rl'}"
            if args.from_shipped:  # RL: the shipped evaluation; RL(safe): an earlier run of this script
                stored = (folder if safety else Path(ckpt).parent / f"eval_{world}") / "eval_summary.json"
                if stored.exists():
                    results[(world, variant)] = json.loads(stored.read_text())["summary"]
                continue
            res = evaluate(eval_config(ckpt, world, args.episodes, safety, max_steps=args.max_steps), folder)
            results[(world, variant)] = res["summary"]
        results[(world, "DWA")] = dwa_summary(world, args, out)
    text = table_3_4(results, out / "table3_4.md")
    print(text)
    return text


if __name__ == "__main__":
    main()
