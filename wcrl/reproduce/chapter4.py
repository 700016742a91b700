"""Chapter 4: the thesis's reference numbers (docs/thesis_notes.md §5), Tables 4.1-4.3, Fig. 4.7 and
the Fig. 4.3 noise sweep, from shared-control evaluations.

    python -m wcrl.reproduce table4 [--episodes 100] [--num-envs 4] [--out docs/results/ch4] [--force]
                                    [--only table4_1,table4_2,table4_3,fig4_7] [--variants none,uc_sac_laggy]
    python -m wcrl.reproduce fig4_3 [--episodes 20] [--num-envs 4] [--out docs/results/ch4] [--force]

A *cell* is the summary of one :func:`wcrl.evaluate_shared.evaluate_user` run (one assistive
variant, one simulated user) on the combined WST scenario, cached as
``<out>/cells/<variant>__<user>.json`` (``--force`` reruns); the tables are built from cells, so
Table 4.1, Table 4.2 and Fig. 4.7 share their runs. Variants are ``policies/manifest.yaml`` entries
plus ``none`` (the user drives alone) and the DLAFF baselines ``dlaff_sonar`` / ``dlaff_lidar``.
The SR (reached goals / all goals) and CR (episodes ending in a crash) carry their 95 % Wilson
score interval: SR over the goals of all episodes pooled, CR over the episodes.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from .common import ROOT, load_manifest
from .stats import count, pct, rate_ci

#: the thesis's Table 4.1-4.3 columns, the order of the reference tuples below (thesis data, not a
#: list of users to extend: every simulated user is in the registry, wcrl.envs.users.available_users)
USERS = ("optimal", "shaky", "laggy", "twitchy")
COMBINED_GOALS = 11  # subgoals of the combined WST scenario (the cells' scenario)

# Table 4.1: success rate (reached goals / all goals), rows = training user, columns = USERS
TABLE_4_1 = {
    "none": (0.93, 0.81, 0.23, 0.21),
    "shaky": (0.94, 0.86, 0.51, 0.60),
    "laggy": (0.96, 0.84, 0.81, 0.55),
    "twitchy": (0.59, 0.48, 0.41, 0.56),
}
# Table 4.2: (success rate, crash rate, episode step ratio) per user
TABLE_4_2 = {
    "no assistance": {"optimal": (0.93, 0.2, 0.77), "shaky": (0.81, 0.5, 0.82), "laggy": (0.23, 1.0, 0.24),
                      "twitchy": (0.21, 1.0, 0.37)},
    "original SAC + agreeability": {"optimal": (0.54, 0.12, 0.88), "shaky": (0.33, 0.08, 0.92),
                                    "laggy": (0.25, 0.0, 1.0), "twitchy": (0.16, 0.17, 0.84)},
    "user-compliant SAC": {"optimal": (0.96, 0.1, 0.7), "shaky": (0.84, 0.24, 0.76), "laggy": (0.81, 0.36, 0.69),
                           "twitchy": (0.55, 0.48, 0.83)},
}
# Table 4.3: (success, crash rate) per user; its no-assistance and user-compliant rows are Table 4.2's
TABLE_4_3 = {
    "no assistance": {u: v[:2] for u, v in TABLE_4_2["no assistance"].items()},
    "user-compliant SAC": {u: v[:2] for u, v in TABLE_4_2["user-compliant SAC"].items()},
    "DLAFF (sonar)": {"optimal": (0.95, 0.12), "shaky": (0.7, 0.68), "laggy": (0.2, 1.0), "twitchy": (0.31, 0.92)},
    "DLAFF (LiDAR)": {"optimal": (0.94, 0.16), "shaky": (0.63, 0.68), "laggy": (0.26, 1.0), "twitchy": (0.23, 1.0)},
}
# Fig. 4.7, in words: risk awareness gives > 5 % more success, a lower crash rate, ~8 % more
# clearance and up to ~10 % longer completion times.
FIG_4_7_CLAIMS = "risk awareness: success +>5 %, lower crash rate, clearance ~+8 %, completion time up to ~+10 %"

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
NOTE = ("Rates (SR, CR) with their 95 % Wilson score interval in square brackets: SR = reached goals / all goals, "
        "its interval over the goals of all episodes (pooled); CR = episodes that end in a crash, over the episodes.")

SWEEP = {
    "laggy": ("p", (0.0, 0.2, 0.4, 0.55, 0.7, 0.85)),
    "shaky": ("sigma", (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)),
    "twitchy": ("p", (0.0, 0.15, 0.3, 0.45, 0.6, 0.75)),
}


def fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}f}"


def counts(rows: list[dict]) -> dict:
    """The counts behind a summary's rates, from its episode rows: goals reached / goals, crashed episodes."""
    return {"goals_reached": int(sum(int(r["goals_reached"]) for r in rows)),
            "goals_total": int(sum(int(r["n_goals"]) for r in rows)),
            "crash_episodes": int(sum(bool(r["crash"]) for r in rows))}


def sr_ci(s: dict, n_goals: int = COMBINED_GOALS) -> str:
    """The SR with its interval over the goals (exact counts when the summary has them, else
    ``n_goals`` per episode)."""
    if "goals_total" in s:
        return rate_ci(int(s["goals_reached"]), int(s["goals_total"]))
    n = int(s["episodes"]) * n_goals
    return rate_ci(count(s["success_rate"], n), n)


def cr_ci(s: dict) -> str:
    n = int(s["episodes"])
    k = int(s["crash_episodes"]) if "crash_episodes" in s else count(s["crash_rate"], n)
    return rate_ci(k, n)


def cell_path(cells: Path, variant: str, user: str) -> Path:
    return Path(cells) / f"{variant}__{user}.json"


def load_cell(cells: Path, variant: str, user: str) -> dict | None:
    """A cell's summary (with the counts of its stored episodes, when it has them), or None."""
    p = cell_path(cells, variant, user)
    if not p.exists():
        return None
    data = json.loads(p.read_text())
    s = dict(data["summary"])
    eps = data.get("episodes")
    if eps and len(eps) == int(s.get("episodes", -1)) and all("goals_reached" in e and "n_goals" in e for e in eps):
        s.update(counts(eps))
    return s


def table_4_1(cells: Path, rows: dict[str, str]) -> str:
    """``rows``: Table 4.1 row label (none / shaky / laggy / twitchy) -> variant name of the cells."""
    lines = ["| training user (delta) | " + " | ".join(f"{u}: SR [95 % CI] (thesis)" for u in USERS) + " |",
             "|---|" + "---|" * len(USERS)]
    deltas = {"none": "", "shaky": " (0.3)", "laggy": " (0.5)", "twitchy": " (1.2)"}
    for label, variant in rows.items():
        base = label.split(",")[0]  # "laggy, a variant" compares with the thesis's laggy row
        cells_ = []
        for j, u in enumerate(USERS):
            c = load_cell(cells, variant, u)
            cells_.append(f"{sr_ci(c) if c else 'not run'} ({pct(TABLE_4_1[base][j], 0)})")
        name = f"{base}{deltas.get(base, '')}{label[len(base):]}"
        lines.append(f"| {name} | " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


_CELL = {"success_rate": sr_ci, "crash_rate": cr_ci}


def _ref(key: str, v) -> str:
    return pct(v, 0) if key in _CELL else fmt(v)


def _per_user_table(cells: Path, rows: dict[str, str], ref: dict, keys: tuple, header: str) -> str:
    """One row per ``rows`` label (-> variant), one cell per user: ``keys`` of the cell, wcrl then (thesis)."""
    lines = ["| method | " + " | ".join(f"{u}: {header}" for u in USERS) + " |", "|---|" + "---|" * len(USERS)]
    for label, variant in rows.items():
        out = []
        for u in USERS:
            c = load_cell(cells, variant, u)
            got = " / ".join(_CELL[k](c) if k in _CELL else fmt(c[k]) for k in keys) if c else "not run"
            r = ref.get(label) or ref.get(label.split(" (")[0])  # "X (a variant)" compares with the thesis's X
            out.append(f"{got} ({' / '.join(_ref(k, v) for k, v in zip(keys, r[u]))})" if r else got)
        lines.append(f"| {label} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"


def table_4_2(cells: Path, rows: dict[str, str]) -> str:
    """``rows``: Table 4.2 row label -> variant. Cells: SR / CR / ESR, wcrl then (thesis)."""
    return _per_user_table(cells, rows, TABLE_4_2, ("success_rate", "crash_rate", "step_ratio"), "SR / CR / ESR")


def table_4_3(cells: Path, rows: dict[str, str]) -> str:
    """``rows``: Table 4.3 row label -> variant (dlaff_sonar, dlaff_lidar). Cells: success / crash rate."""
    return _per_user_table(cells, rows, TABLE_4_3, ("success_rate", "crash_rate"), "success / crash rate")


def table_risk(cells: Path, with_risk: str, without_risk: str) -> str:
    """Fig. 4.7 as a table: success, crash rate, clearance and completion time with and without risk."""
    lines = ["| user | model | success rate [95 % CI] | crash rate [95 % CI] | clearance (m) | completion time (s) "
             "| episode time (s) |", "|---|---|---|---|---|---|---|"]
    for u in USERS:
        for label, variant in (("risk-aware", with_risk), ("no risk", without_risk)):
            c = load_cell(cells, variant, u)
            if c is None:
                lines.append(f"| {u} | {label} | not run | | | | |")
                continue
            lines.append(f"| {u} | {label} | {sr_ci(c)} | {cr_ci(c)} | {fmt(c['clearance_m'], 3)} "
                         f"| {fmt(c['time_s'], 1)} | {fmt(c['episode_time_s'], 1)} |")
    return "\n".join(lines) + "\n"


def plot_risk(cells: Path, with_risk: str, without_risk: str, path: Path) -> None:
    """Fig. 4.7: bars of success, crash rate and clearance per user, with vs without risk awareness."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    metrics = (("success_rate", "success rate"), ("crash_rate", "crash rate"), ("clearance_m", "clearance (m)"),
               ("episode_time_s", "episode time (s)"))
    fig, axes = plt.subplots(1, len(metrics), figsize=(14, 3.4))
    x = np.arange(len(USERS))
    for ax, (key, title) in zip(axes, metrics):
        for off, (label, variant) in ((-0.2, ("risk-aware", with_risk)), (0.2, ("no risk", without_risk))):
            vals = [(load_cell(cells, variant, u) or {}).get(key, float("nan")) for u in USERS]
            ax.bar(x + off, vals, width=0.4, label=label)
        ax.set_xticks(x, USERS)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# table4: Tables 4.1-4.3 and Fig. 4.7


def run_cell(variant: str, user: str, checkpoint: str, args, cells: Path) -> dict:
    import numpy as np

    from ..config import compose
    from ..evaluate_shared import evaluate_user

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


def run_table4(args) -> dict:
    """Every (variant, user) cell of the wanted tables, then ``table4_1.md``, ``table4_2.md``,
    ``table4_3.md``, ``fig4_7.md`` / ``fig4_7.png`` and ``trajectories_laggy.png`` under ``--out``."""
    import numpy as np

    from ..config import compose
    from ..evaluate_shared import draw_trajectories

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
                                      "seed": args.seed, "command": "python -m wcrl.reproduce table4", "summary": results}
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
    counts_ = sorted({int(c["episodes"]) for c in summaries.values() if c})
    per_variant = ", ".join(f"{v} {summaries[v, USERS[0]]['episodes']}" for v in variants if summaries[v, USERS[0]])
    header = (f"{'-'.join(map(str, [counts_[0], counts_[-1]] if len(counts_) > 1 else counts_))} episodes per cell "
              f"({per_variant}) on the combined WST scenario (11 goals), seed {args.seed}; "
              f"wcrl's numbers, the thesis's in round brackets. {NOTE}\n\n")
    for name, text in texts.items():
        (out / f"{name}.md").write_text(header + text)
        print(f"## {name}\n{text}")
    if not wanted:
        return texts
    # the laggy user, unassisted and assisted, on one map
    rows = []
    for v in ("none", TABLES["table4_2"]["user-compliant SAC"], TABLES["table4_2"]["user-compliant SAC (trained on WST)"]):
        p = cell_path(cells, v, "laggy")
        eps = json.loads(p.read_text()).get("episodes") if p.exists() else None
        if eps:
            ep = eps[0]
            ep["xy"], ep["crash_xy"] = np.asarray(ep["xy"]).reshape(-1, 2), np.asarray(ep["crash_xy"]).reshape(-1, 2)
            ep["assist"] = "unassisted" if v == "none" else v
            rows.append(ep)
    if rows:
        draw_trajectories(compose("evaluate_shared"), rows, out / "trajectories_laggy.png",
                          "laggy user on the combined WST scenario: unassisted vs assisted (arena- and WST-trained)")
    return texts


# ---------------------------------------------------------------------------------------------
# fig4_3: the noise sweep


def run_fig4_3(args) -> dict:
    """Fig. 4.3: the autonomous agent as a user under a sweep of each noise level, unassisted.

    For each noise model (laggy p, shaky sigma, twitchy p) and level, the shipped autonomous policy
    (``task.user_model``) drives the combined WST scenario with its command corrupted by the noise and
    executed directly (``assist=none``). Plots episode reward, episode steps and success rate against
    the level (``fig4_3.png``) and writes ``fig4_3.md``; runs are cached in ``<out>/sweep/``."""
    from omegaconf import OmegaConf

    from ..config import compose
    from ..evaluate_shared import evaluate_user, load_user_config

    out = Path(args.out)
    cfg = compose("evaluate_shared", ["assist=none", f"eval.episodes={args.episodes}", f"eval.num_envs={args.num_envs}",
                                      f"seed={args.seed}", "eval.draw_episodes=0"])
    results: dict[str, list] = {}
    for noise, (param, levels) in SWEEP.items():
        results[noise] = []
        for level in levels:
            path = out / "sweep" / f"{noise}_{param}{level:g}.json"
            if path.exists() and not args.force:
                s = json.loads(path.read_text())
            else:
                user = load_user_config(noise)
                OmegaConf.set_struct(user, False)
                user[param] = float(level)
                s, rows = evaluate_user(cfg, user, label=f"{noise} {param}={level:g}")
                s.update(counts(rows))
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(s))
                print(f"{noise:8s} {param}={level:<5g} SR {s['success_rate']:.3f} reward {s['reward']:.1f} "
                      f"steps {s['step_ratio']:.3f} crash {s['crash_rate']:.2f}", flush=True)
            results[noise].append((level, s))
    text = fig4_3_table(results, args.episodes, args.seed)
    (out / "fig4_3.md").write_text(text)
    _plot_sweep(results, out / "fig4_3.png")
    print(text)
    return results


def fig4_3_table(results: dict, episodes: int, seed: int) -> str:
    lines = ["| noise | level | success rate [95 % CI] | crash rate [95 % CI] | episode steps | episode reward |",
             "|---|---|---|---|---|---|"]
    for noise, (param, _) in SWEEP.items():
        for level, s in results.get(noise, []):
            lines.append(f"| {noise} | {param}={level:g} | {sr_ci(s)} | {cr_ci(s)} | {s['steps']:.0f} | {s['reward']:.1f} |")
    return (f"{episodes} episodes per level, combined WST scenario, unassisted, seed {seed}. The thesis "
            "shows the same three curves (Fig. 4.3) without a table; its chosen levels (laggy 0.55, shaky 0.6, "
            f"twitchy 0.45) are where the success falls off. {NOTE}\n\n" + "\n".join(lines) + "\n")


def _plot_sweep(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for noise, rows in results.items():
        param = SWEEP[noise][0]
        x = [lv for lv, _ in rows]
        for ax, (key, title) in zip(axes, (("reward", "episode reward"), ("steps", "episode steps"),
                                           ("success_rate", "success rate"))):
            ax.plot(x, [s[key] for _, s in rows], "o-", label=f"{noise} ({param})")
            ax.set_title(title)
            ax.set_xlabel("noise level")
            ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
