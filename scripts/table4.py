"""Regenerate Table 4.1, Table 4.2 and Fig. 4.7 from the shipped shared-control checkpoints.

    python scripts/table4.py [--episodes 100] [--num-envs 4] [--out docs/results/ch4] [--force]
                             [--only table4_1,table4_2,table4_3,fig4_7] [--variants none,uc_sac_laggy]

Every (variant, user) pair is one evaluation on the combined WST scenario
(``wcrl.evaluate_shared``), cached as ``<out>/cells/<variant>__<user>.json`` (re-used by the
tables that share it: the unassisted and the laggy rows; ``--force`` reruns). Variants are the
``policies/manifest.yaml`` entries ``uc_sac_shaky``, ``uc_sac_laggy``, ``uc_sac_twitchy``,
``sac_agreeability_laggy``, ``uc_sac_laggy_norisk`` plus ``none`` (the user drives alone) and the
DLAFF baselines ``dlaff_sonar`` / ``dlaff_lidar`` (Table 4.3). Writes
``table4_1.md``, ``table4_2.md``, ``table4_3.md``, ``fig4_7.md`` / ``fig4_7.png`` (wcrl, with the thesis's numbers
in brackets) and ``trajectories_laggy.png``: the laggy user unassisted and assisted on one map.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from wcrl.config import compose
from wcrl.evaluate_shared import draw_trajectories, evaluate_user
from wcrl.reproduce import load_manifest
from wcrl.reproduce_shared import USERS, cell_path, load_cell, plot_risk, table_4_1, table_4_2, table_4_3, table_risk

ROOT = Path(__file__).resolve().parents[1]
TABLES = {
    "table4_1": {"none": "none", "shaky": "uc_sac_shaky", "laggy": "uc_sac_laggy", "twitchy": "uc_sac_twitchy",
                 # variants of the laggy model (not in the thesis's table)
                 "laggy, no risk discount": "uc_sac_laggy_norisk", "laggy, trained on WST": "uc_sac_laggy_wst",
                 "laggy, no risk discount, trained on WST": "uc_sac_laggy_norisk_wst"},
    "table4_2": {"no assistance": "none", "original SAC + agreeability": "sac_agreeability_laggy",
                 "user-compliant SAC": "uc_sac_laggy",
                 # the same two trained on the WST track itself instead of the arena (not the thesis's protocol)
                 "original SAC + agreeability (trained on WST)": "sac_agreeability_laggy_wst",
                 "user-compliant SAC (trained on WST)": "uc_sac_laggy_wst"},
    "fig4_7": {"risk-aware": "uc_sac_laggy", "no risk": "uc_sac_laggy_norisk"},
    "fig4_7_wst": {"risk-aware": "uc_sac_laggy_wst", "no risk": "uc_sac_laggy_norisk_wst"},  # both trained on WST
    "table4_3": {"no assistance": "none", "user-compliant SAC": "uc_sac_laggy", "DLAFF (sonar)": "dlaff_sonar",
                 "DLAFF (LiDAR)": "dlaff_lidar"},
}
BUILTIN = ("none", "dlaff_sonar", "dlaff_lidar")  # variants that are not checkpoints


def run_cell(variant: str, user: str, checkpoint: str, args, cells: Path) -> dict:
    path = cell_path(cells, variant, user)
    if path.exists() and not args.force:
        return json.loads(path.read_text())
    cfg = compose("evaluate_shared", [f"assist={checkpoint}", f"eval.episodes={args.episodes}",
                                      f"eval.num_envs={args.num_envs}", f"seed={args.seed}", "eval.draw_episodes=1"])
    summary, rows = evaluate_user(cfg, user)
    summary["assist"] = variant
    out = {"summary": summary, "checkpoint": checkpoint, "episodes": [
        {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()} for r in rows]}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    print(f"{variant:22s} {user:8s} SR {summary['success_rate']:.3f} CR {summary['crash_rate']:.3f} "
          f"ESR {summary['step_ratio']:.3f} clearance {summary['clearance_m']:.3f} psi {summary['agreeability']:.3f}",
          flush=True)
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--num-envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "ch4"))
    ap.add_argument("--only", default=",".join(TABLES))
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--variants", default=None, help="comma-separated: evaluate only these variants' cells, write no table")
    args = ap.parse_args(argv)
    out = Path(args.out)
    cells = out / "cells"
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    wanted = [t.strip() for t in args.only.split(",") if t.strip()]
    for t in wanted:
        if t not in TABLES:
            raise SystemExit(f"unknown table {t!r}; expected {sorted(TABLES)}")
    variants = list(dict.fromkeys(v for t in wanted for v in TABLES[t].values()))
    if args.variants:
        variants, wanted = [v.strip() for v in args.variants.split(",") if v.strip()], []
    missing = [v for v in variants if v not in BUILTIN and v not in manifest]
    if missing:
        raise SystemExit(f"policies/manifest.yaml has no entry for {missing}")
    for v in variants:
        ckpt = v if v in BUILTIN else str(ROOT / manifest[v])
        results = {u: run_cell(v, u, ckpt, args, cells)["summary"] for u in USERS}
        prov = Path(ckpt).parent / "provenance.json"
        if v not in BUILTIN and prov.exists():  # the shipped model's evaluation goes into its provenance
            p = json.loads(prov.read_text())
            p["evaluation_shared"] = {"scenario": "wst_train combined (11 goals)", "episodes": results[USERS[0]]["episodes"],
                                      "seed": args.seed, "command": "python scripts/table4.py", "summary": results}
            prov.write_text(json.dumps(p, indent=2))
    texts = {}
    if "table4_1" in wanted:
        texts["table4_1"] = table_4_1(cells, TABLES["table4_1"])
    if "table4_2" in wanted:
        texts["table4_2"] = table_4_2(cells, TABLES["table4_2"])
    if "table4_3" in wanted:
        texts["table4_3"] = table_4_3(cells, TABLES["table4_3"])
    for fig in ("fig4_7", "fig4_7_wst"):
        if fig in wanted:
            texts[fig] = table_risk(cells, TABLES[fig]["risk-aware"], TABLES[fig]["no risk"])
            plot_risk(cells, TABLES[fig]["risk-aware"], TABLES[fig]["no risk"], out / f"{fig}.png")
    summaries = {(v, u): load_cell(cells, v, u) for v in variants for u in USERS}
    counts = sorted({int(c["episodes"]) for c in summaries.values() if c})
    per_variant = ", ".join(f"{v} {summaries[v, USERS[0]]['episodes']}" for v in variants if summaries[v, USERS[0]])
    header = (f"{'-'.join(map(str, [counts[0], counts[-1]] if len(counts) > 1 else counts))} episodes per cell "
              f"({per_variant}) on the combined WST scenario (11 goals), seed {args.seed}; "
              "wcrl's numbers, the thesis's in brackets.\n\n")
    for name, text in texts.items():
        (out / f"{name}.md").write_text(header + text)
        print(f"## {name}\n{text}")
    if not wanted:
        return texts
    # the laggy user, unassisted and assisted, on one map
    rows = []
    for v in ("none", TABLES["table4_2"]["user-compliant SAC"], TABLES["table4_2"]["user-compliant SAC (trained on WST)"]):
        p = cell_path(cells, v, "laggy")
        if p.exists():
            ep = json.loads(p.read_text())["episodes"][0]
            ep["xy"], ep["crash_xy"] = np.asarray(ep["xy"]).reshape(-1, 2), np.asarray(ep["crash_xy"]).reshape(-1, 2)
            ep["assist"] = "unassisted" if v == "none" else v
            rows.append(ep)
    if rows:
        draw_trajectories(compose("evaluate_shared"), rows, out / "trajectories_laggy.png",
                          "laggy user on the combined WST scenario: unassisted vs assisted (arena- and WST-trained)")
    return texts


if __name__ == "__main__":
    main()
