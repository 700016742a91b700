"""Chapter 3: the thesis's reference numbers (docs/thesis_notes.md §3), Tables 3.4 and 3.5, built
from :func:`wcrl.evaluate.evaluate` runs.

    python -m wcrl.reproduce table3_4 [--checkpoint P] [--episodes 100] [--from-shipped | --dwa-from-shipped]
    python -m wcrl.reproduce table3_5 [--episodes 100] [--only baseline lidar] [--from-shipped]
    python -m wcrl.reproduce table3_4|table3_5 --from multirun/train/sac/<date>      # every seed, one chosen

Every wcrl number of a generated table comes from an evaluation made by these commands (or, with
``--from-shipped``, stored by ``scripts/ship_policy.py`` beside the shipped checkpoint). Rates carry
their 95 % Wilson score interval (:mod:`wcrl.reproduce.stats`).
"""
from __future__ import annotations

import json
from pathlib import Path

from .common import ROOT, attach_counts, crash_count, eval_config, goal_counts, load_manifest
from .stats import frac_ci, pct, pct_spread, rate_ci

# Table 3.4: success / collisions per episode / time (s); None where the thesis gives no number
TABLE_3_4 = {
    ("sc1", "RL"): {"wst_train": (0.88, 0.12, 53.5), "wst_unseen": (0.86, 0.14, 45.2)},
    ("sc1", "RL(safe)"): {"wst_train": (0.98, 0.0, 54.7), "wst_unseen": (0.94, 0.0, 46.6)},
    ("sc2", "RL"): {"wst_train": (0.74, 0.26, 79.4), "wst_unseen": (0.87, 0.13, 47.8)},
    ("sc2", "RL(safe)"): {"wst_train": (0.89, 0.0, 82.8), "wst_unseen": (0.97, 0.0, 49.3)},
    # the planners: the thesis gives only "fails" / "ok" and the time of the successful runs
    ("sc1", "DWA"): {"wst_train": (0.0, None, None), "wst_unseen": (1.0, None, 103.4)},
    ("sc1", "TEB"): {"wst_train": (1.0, None, 75.8), "wst_unseen": (1.0, None, 58.7)},
    ("sc2", "DWA"): {"wst_train": (0.0, None, None), "wst_unseen": (1.0, None, 94.6)},
    ("sc2", "TEB"): {"wst_train": (0.0, None, None), "wst_unseen": (1.0, None, 65.2)},
}
# methods with no implementation in wcrl, and why (shown in the table instead of numbers)
NOT_IMPLEMENTED = {"TEB": "not implemented (no faithful Python TEB)"}
# unseen-env scenarios pair with the training ones in order
UNSEEN_NAMES = {"sc1": "path1", "sc2": "path2"}
WORLDS = ("wst_train", "wst_unseen")

# Table 3.5 (training env): full success / goal success / collisions / steps / reward
TABLE_3_5 = {
    ("sc1", "baseline"): (0.88, 0.933, 0.12, 1070, 503.4),
    ("sc1", "+2 past"): (0.93, 0.963, 0.07, None, None),
    ("sc1", "no IMU"): (0.0, 0.613, None, None, None),
    ("sc1", "LiDAR"): (0.0, 0.6875, None, None, None),
    ("sc1", "DQN"): (None, 0.75, None, None, None),
    ("sc2", "baseline"): (0.74, 0.832, 0.26, 1588, 297.9),
    ("sc2", "+2 past"): (0.80, 0.8925, None, None, None),
    ("sc2", "no IMU"): (0.0, 0.446, None, None, None),
    ("sc2", "LiDAR"): (0.0, 0.332, None, None, None),
    ("sc2", "DQN"): (0.0, 0.37, None, None, None),
}
#: manifest key / --from variant -> Table 3.5 row label
VARIANTS = {"baseline": "baseline", "history2": "+2 past", "no_imu": "no IMU", "lidar": "LiDAR", "dqn": "DQN"}

NOTE = ("wcrl's numbers first, each rate with its 95 % Wilson score interval in square brackets, the thesis's in round "
        "brackets. Full success: episodes that reach every subgoal; goal success: reached subgoals / all subgoals, its "
        "interval over the goals of all episodes (pooled); a collision ends an episode, so collisions per episode is the "
        "crash rate (interval over the episodes).")


def fmt(v, pct=False, digits=2) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return "-"
    if pct:
        return f"{100 * v:.1f}%"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def _success(r: dict) -> str:
    n = int(r.get("episodes", 0))
    return rate_ci(round(float(r["full_success"]) * n), n) if n else pct(r["full_success"])


def _goals(r: dict, world: str) -> str:
    k, n = goal_counts(r, world)
    return rate_ci(k, n) if n else pct(r["goal_success"])


def _collisions(r: dict) -> str:
    c = crash_count(r)
    n = int(r.get("episodes", 0))
    return frac_ci(c, n) if c is not None and n else fmt(r["collisions_per_episode"])


def _episodes_line(rows: list[dict]) -> str:
    counts = sorted({int(r["episodes"]) for r in rows if "episodes" in r})
    if not counts:
        return ""
    return (f"{counts[0]} episodes per scenario. " if len(counts) == 1
            else f"{counts[0]}-{counts[-1]} episodes per scenario (per row: see each evaluation). ")


def _write(text: str, out: Path | None) -> str:
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    return text


def table_3_4(results: dict, out: Path | None = None, note: bool = True) -> str:
    """``results[(world, variant)]`` = the ``summary`` list of an evaluate run (variant RL, RL(safe), DWA)."""
    lines = ["| Scenario | Method | train: success [95 % CI] (thesis) | train: collisions (thesis) | train: time s (thesis) "
             "| unseen: success [95 % CI] (thesis) | unseen: collisions (thesis) | unseen: time s (thesis) |",
             "|---|---|---|---|---|---|---|---|"]
    for sc in ("sc1", "sc2"):
        for variant in ("RL", "RL(safe)", "DWA", "TEB"):
            cells = [sc.replace("sc", "Sc."), variant]
            for world in WORLDS:
                name = sc if world == "wst_train" else UNSEEN_NAMES[sc]
                rows = {r["scenario"]: r for r in results.get((world, variant), [])}
                r = rows.get(name)
                ref = TABLE_3_4[(sc, variant)][world]
                if variant in NOT_IMPLEMENTED:
                    cells += [f"{NOT_IMPLEMENTED[variant]} ({pct(ref[0])})", f"- ({fmt(ref[1])})",
                              f"- ({fmt(ref[2], digits=1)})"]
                elif r is None:
                    cells += ["not run"] * 3
                else:
                    cells += [f"{_success(r)} ({pct(ref[0])})", f"{_collisions(r)} ({fmt(ref[1])})",
                              f"{fmt(r['time_s'], digits=1)} ({fmt(ref[2], digits=1)})"]
            lines.append("| " + " | ".join(cells) + " |")
    head = (_episodes_line([r for rows in results.values() for r in rows]) + NOTE + "\n\n") if note else ""
    return _write(head + "\n".join(lines) + "\n", out)


def table_3_5(results: dict, out: Path | None = None, note: bool = True) -> str:
    """``results[label]`` = the ``summary`` list of an evaluate run on wst_train (labels: ``VARIANTS``'
    values; any other label is a row without thesis numbers)."""
    lines = ["| Scenario | Model | full success [95 % CI] (thesis) | goal success [95 % CI] (thesis) | collisions (thesis) "
             "| steps (thesis) | reward (thesis) |",
             "|---|---|---|---|---|---|---|"]
    labels = list(VARIANTS.values()) + [k for k in results if k not in VARIANTS.values()]
    for sc in ("sc1", "sc2"):
        for variant in labels:
            ref = TABLE_3_5.get((sc, variant), (None,) * 5)
            rows = {r["scenario"]: r for r in results.get(variant, [])}
            r = rows.get(sc)
            if r is None:
                got = ["not run"] * 5
            else:
                got = [_success(r), _goals(r, "wst_train"), _collisions(r), fmt(r["steps"], digits=0), fmt(r["reward"], digits=1)]
            refs = [pct(ref[0]), pct(ref[1]), fmt(ref[2]), fmt(ref[3]), fmt(ref[4])]
            lines.append("| " + " | ".join([sc.replace("sc", "Sc."), variant] + [f"{g} ({t})" for g, t in zip(got, refs)]) + " |")
    head = (_episodes_line([r for rows in results.values() for r in rows]) + NOTE + "\n\n") if note else ""
    return _write(head + "\n".join(lines) + "\n", out)


# ---------------------------------------------------------------------------------------------
# The runs behind the tables


def _evaluate(ckpt: str, world: str, args, safety: bool, folder: Path, scenarios=None) -> list[dict]:
    from ..evaluate import evaluate

    n = getattr(args, "num_envs", None)
    res = evaluate(eval_config(ckpt, world, args.episodes, safety, seed=args.seed, max_steps=args.max_steps,
                               scenarios=scenarios, overrides=[f"eval.num_envs={n}"] if n else None), folder)
    return attach_counts(res["summary"], folder)


def _stored(folder: Path) -> list[dict] | None:
    p = folder / "eval_summary.json"
    return attach_counts(json.loads(p.read_text())["summary"], folder) if p.exists() else None


def dwa_summary(world: str, args, out: Path) -> list[dict]:
    """The DWA rows (wcrl.baselines.run_planner): stored under docs/results/planners with
    ``--from-shipped`` / ``--dwa-from-shipped``, else run with ``--planner-episodes`` episodes
    (start jitter 0.1 m / 5 deg)."""
    if args.from_shipped or args.dwa_from_shipped:
        return _stored(ROOT / "docs" / "results" / "planners" / f"dwa_{world}") or []
    from ..baselines.run_planner import run
    from ..config import compose

    cfg = compose("planner", [f"world={world}", f"planner.episodes={args.planner_episodes}", "planner.start_jitter=0.1",
                              "planner.yaw_jitter_deg=5"] + ([f"planner.max_steps={args.max_steps}"] if args.max_steps else []))
    folder = out / "table3_4" / f"{world}_dwa"
    return attach_counts(run(cfg, folder)["summary"], folder)


def run_table3_4(args) -> str:
    """Table 3.4 of one checkpoint (``--checkpoint``, default the manifest's ``baseline``), or with
    ``--from`` of every run under a folder (:func:`run_table3_4_from`). Writes ``<out>/table3_4.md``."""
    if args.from_:
        return run_table3_4_from(args)
    ckpt = args.checkpoint or str(ROOT / load_manifest(ROOT / "policies" / "manifest.yaml")["baseline"])
    out = Path(args.out)
    results = {}
    for world in WORLDS:
        for variant, safety in (("RL", False), ("RL(safe)", True)):
            folder = out / "table3_4" / f"{world}_{'safe' if safety else 'rl'}"
            if args.from_shipped:  # RL: the shipped evaluation; RL(safe): an earlier run of this table
                stored = _stored(folder if safety else Path(ckpt).parent / f"eval_{world}")
                if stored is not None:
                    results[(world, variant)] = stored
                continue
            if not safety and getattr(args, "rl_from_shipped", False):  # RL rows: ship_policy.py's evaluation
                stored = _stored(Path(ckpt).parent / f"eval_{world}")
                if stored is None:
                    raise FileNotFoundError(f"--rl-from-shipped: no stored evaluation beside {ckpt} (eval_{world}/)")
                results[(world, variant)] = stored
                continue
            results[(world, variant)] = _evaluate(ckpt, world, args, safety, folder)
        results[(world, "DWA")] = dwa_summary(world, args, out)
    text = table_3_4(results, out / "table3_4.md")
    print(text)
    return text


def run_table3_5(args) -> str:
    """Table 3.5 of the manifest's checkpoints (keys: baseline, history2, no_imu, lidar, dqn), or with
    ``--from`` of every run under a folder. Writes ``<out>/table3_5.md``."""
    if args.from_:
        return run_table3_5_from(args)
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    out = Path(args.out)
    results = {}
    for key, label in VARIANTS.items():
        if key not in manifest or (args.only and key not in args.only):
            continue
        if args.from_shipped:
            stored = _stored((ROOT / manifest[key]).parent / "eval_wst_train")
            if stored is None:
                raise FileNotFoundError(f"{key}: no stored evaluation beside {manifest[key]} (eval_wst_train/eval_summary.json)")
            results[label] = stored
            continue
        results[label] = _evaluate(str(ROOT / manifest[key]), "wst_train", args, False, out / "table3_5" / key)
    text = table_3_5(results, out / "table3_5.md")
    print(text)
    return text


# --- --from: every seed of every variant under a folder of training runs -----------------------------


def _slug(variant: str) -> str:
    return variant.replace(", ", "_").replace(" ", "_")


def evaluate_runs(runs, worlds, args, folder: Path) -> dict[str, dict[str, list[dict]]]:
    """``{run name: {world: summary}}``: each run's checkpoint evaluated on ``worlds`` into
    ``folder/<run name>/<world>``."""
    out = {}
    for r in runs:
        out[r.name] = {w: _evaluate(str(r.checkpoint), w, args, False, folder / r.name / w) for w in worlds}
    return out


def _seed_label(run) -> str:
    return f"{run.name} (seed {run.seed})" if run.seed is not None else run.name


def spread_table(groups: dict, evals: dict, chosen: dict, columns: list[tuple[str, str, str]]) -> str:
    """One row per variant: the seeds, the chosen run, and per ``(header, world, scenario)`` the mean ±
    std of full success over the seeds and each seed's value."""
    lines = ["| variant | seeds | chosen (by wst_train) | " + " | ".join(f"{h}: full success, mean ± std over seeds" for h, _, _ in columns)
             + " |", "|---|---|---|" + "---|" * len(columns)]
    for variant, runs in groups.items():
        cells = []
        for _, world, sc in columns:
            vals = []
            for r in runs:
                row = next((x for x in evals[variant][r.name].get(world, []) if x["scenario"] == sc), None)
                vals.append(float(row["full_success"]) if row else float("nan"))
            per = ", ".join(pct(v, 0).replace(" %", "") for v in vals)
            cells.append(f"{pct_spread(vals)}; per seed: {per}")
        ch = next(r for r in runs if r.name == chosen[variant])
        lines.append(f"| {variant} | {len(runs)} | {_seed_label(ch)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _from_note(folder, skipped) -> str:
    text = (f"Runs under `{folder}`; per variant the row of the seed chosen on the training world only (highest full "
            "success on wst_train, the mean of Sc.1 and Sc.2, then the highest mean return), and the spread of full success "
            "over all its seeds (mean ± sample std, n = seeds).")
    if skipped:
        text += " Skipped: " + "; ".join(skipped) + "."
    return text


def run_table3_5_from(args) -> str:
    from .runs import ablation, choose, discover, group

    groups, skipped = group(discover(args.from_), ablation)
    if args.only:
        groups = {k: v for k, v in groups.items() if k in args.only}
    if not groups:
        raise ValueError(f"--from {args.from_}: no Chapter 3 run to evaluate" + (f" ({'; '.join(skipped)})" if skipped else ""))
    out = Path(args.out)
    evals, chosen, results = {}, {}, {}
    for variant, runs in groups.items():
        evals[variant] = evaluate_runs(runs, ["wst_train"], args, out / "table3_5" / "runs" / _slug(variant))
        chosen[variant] = choose({n: e["wst_train"] for n, e in evals[variant].items()})
        results[VARIANTS.get(variant, variant)] = evals[variant][chosen[variant]]["wst_train"]
    text = (table_3_5(results) + "\n" + _from_note(args.from_, skipped) + "\n\n"
            + spread_table(groups, evals, chosen, [("Sc.1", "wst_train", "sc1"), ("Sc.2", "wst_train", "sc2")]))
    _write(text, out / "table3_5.md")
    print(text)
    return text


def recipe_groups(args):
    """The runs under ``--from`` grouped by recipe (:func:`wcrl.reproduce.runs.recipe_variant`), and the
    skipped ones; none to evaluate is an error naming the folder."""
    from .runs import discover, group, recipe_variant

    groups, skipped = group(discover(args.from_), recipe_variant)
    if not groups:
        raise ValueError(f"--from {args.from_}: no Chapter 3 run to evaluate" + (f" ({'; '.join(skipped)})" if skipped else ""))
    return groups, skipped


def run_table3_4_from(args) -> str:
    from .runs import choose

    groups, skipped = recipe_groups(args)
    out = Path(args.out)
    dwa = {w: dwa_summary(w, args, out) for w in WORLDS}
    evals, chosen, sections = {}, {}, []
    for variant, runs in groups.items():
        folder = out / "table3_4" / "runs" / _slug(variant)
        evals[variant] = evaluate_runs(runs, WORLDS, args, folder)
        chosen[variant] = choose({n: e["wst_train"] for n, e in evals[variant].items()})  # never wst_unseen
        run = next(r for r in runs if r.name == chosen[variant])
        results = {}
        for w in WORLDS:
            results[(w, "RL")] = evals[variant][run.name][w]
            results[(w, "RL(safe)")] = _evaluate(str(run.checkpoint), w, args, True, folder / run.name / f"{w}_safe")
            results[(w, "DWA")] = dwa[w]
        sections.append(f"### {variant}: {_seed_label(run)}, chosen of {len(runs)}\n\n" + table_3_4(results, note=False))
    cols = [("train Sc.1", "wst_train", "sc1"), ("train Sc.2", "wst_train", "sc2"),
            ("unseen path1", "wst_unseen", "path1"), ("unseen path2", "wst_unseen", "path2")]
    all_rows = [r for v in evals.values() for e in v.values() for rows in e.values() for r in rows]
    text = (_episodes_line(all_rows) + NOTE + " " + _from_note(args.from_, skipped) + "\n\n" + "\n".join(sections) + "\n"
            + "### Spread over seeds\n\n" + spread_table(groups, evals, chosen, cols))
    _write(text, out / "table3_4.md")
    print(text)
    return text
