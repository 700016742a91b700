"""Regenerate Table 3.5 (ablations on the training env) from the shipped checkpoints.

    python scripts/table3_5.py [--episodes 100] [--out docs/results] [--only baseline lidar]

Variants and checkpoints come from ``policies/manifest.yaml`` (keys: baseline, history2, no_imu,
lidar, dqn); a variant without a checkpoint is reported as "not run". Writes ``table3_5.md``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from wcrl.evaluate import evaluate
from wcrl.reproduce import eval_config, load_manifest, table_3_5

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {"baseline": "baseline", "history2": "+2 past", "no_imu": "no IMU", "lidar": "LiDAR", "dqn": "DQN"}


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--out", default=str(ROOT / "docs" / "results"))
    ap.add_argument("--from-shipped", action="store_true",
                    help="use the evaluations ship_policy.py stored beside each checkpoint (eval_wst_train/) instead of re-running")
    args = ap.parse_args(argv)
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    out = Path(args.out)
    results = {}
    for key, label in VARIANTS.items():
        if key not in manifest or (args.only and key not in args.only):
            continue
        if args.from_shipped:
            stored = (ROOT / manifest[key]).parent / "eval_wst_train" / "eval_summary.json"
            results[label] = json.loads(stored.read_text())["summary"]
            continue
        res = evaluate(eval_config(str(ROOT / manifest[key]), "wst_train", args.episodes, False, max_steps=args.max_steps),
                       out / "table3_5" / key)
        results[label] = res["summary"]
    text = table_3_5(results, out / "table3_5.md")
    print(text)
    return text


if __name__ == "__main__":
    main()
