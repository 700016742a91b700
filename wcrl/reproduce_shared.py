"""Thesis reference numbers of Chapter 4 (docs/thesis_notes.md §5) and the shared-control table builders.

Used by ``scripts/table4.py`` and ``scripts/fig4_3.py``. A *cell* is the summary of one
:func:`wcrl.evaluate_shared.evaluate_user` run (one assistive variant, one simulated user);
the tables are built from cells, so Table 4.1, Table 4.2 and Fig. 4.7 share their runs.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

USERS = ("optimal", "shaky", "laggy", "twitchy")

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


def fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}f}"


def cell_path(cells: Path, variant: str, user: str) -> Path:
    return Path(cells) / f"{variant}__{user}.json"


def load_cell(cells: Path, variant: str, user: str) -> dict | None:
    p = cell_path(cells, variant, user)
    return json.loads(p.read_text())["summary"] if p.exists() else None


def table_4_1(cells: Path, rows: dict[str, str]) -> str:
    """``rows``: Table 4.1 row label (none / shaky / laggy / twitchy) -> variant name of the cells."""
    lines = ["| training user (delta) | " + " | ".join(f"{u}: wcrl (thesis)" for u in USERS) + " |",
             "|---|" + "---|" * len(USERS)]
    deltas = {"none": "", "shaky": " (0.3)", "laggy": " (0.5)", "twitchy": " (1.2)"}
    for label, variant in rows.items():
        base = label.split(",")[0]  # "laggy, a variant" compares with the thesis's laggy row
        cells_ = []
        for j, u in enumerate(USERS):
            c = load_cell(cells, variant, u)
            cells_.append(f"{fmt(c['success_rate']) if c else 'not run'} ({fmt(TABLE_4_1[base][j])})")
        name = f"{base}{deltas.get(base, '')}{label[len(base):]}"
        lines.append(f"| {name} | " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


def _per_user_table(cells: Path, rows: dict[str, str], ref: dict, keys: tuple, header: str) -> str:
    """One row per ``rows`` label (-> variant), one cell per user: ``keys`` of the cell, wcrl then (thesis)."""
    lines = ["| method | " + " | ".join(f"{u}: {header}" for u in USERS) + " |", "|---|" + "---|" * len(USERS)]
    for label, variant in rows.items():
        out = []
        for u in USERS:
            c = load_cell(cells, variant, u)
            got = " / ".join(fmt(c[k]) for k in keys) if c else "not run"
            r = ref.get(label) or ref.get(label.split(" (")[0])  # "X (a variant)" compares with the thesis's X
            out.append(f"{got} ({' / '.join(fmt(v) for v in r[u])})" if r else got)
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
    lines = ["| user | model | success rate | crash rate | clearance (m) | completion time (s) | episode time (s) |",
             "|---|---|---|---|---|---|---|"]
    for u in USERS:
        for label, variant in (("risk-aware", with_risk), ("no risk", without_risk)):
            c = load_cell(cells, variant, u)
            if c is None:
                lines.append(f"| {u} | {label} | not run | | | | |")
                continue
            lines.append(f"| {u} | {label} | {fmt(c['success_rate'])} | {fmt(c['crash_rate'])} | {fmt(c['clearance_m'], 3)} "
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
