"""Chapter 4: the thesis's reference numbers (docs/thesis_notes.md §5), Tables 4.1-4.3, Fig. 4.7 and
the Fig. 4.3 noise sweep, from shared-control evaluations.

    python -m wcrl.reproduce table4 [--episodes 100] [--num-envs 4] [--out docs/results/ch4/user4650k] [--force]
                                    [--only table4_1,table4_2,table4_3,fig4_7] [--variants none,uc_sac_laggy]
                                    [--from policies/ch4_u4650k | multirun/... [--shipped-fallback] | manifest]
                                    [--max-steps N]
    python -m wcrl.reproduce fig4_3 [--episodes 20] [--num-envs 4] [--out docs/results/ch4] [--force]

A *cell* is the summary of one :func:`wcrl.evaluate_shared.evaluate_user` run (one assistive
variant, one simulated user) on the combined WST scenario, cached as ``<variant>__<user>.json``
(``--force`` reruns); the tables are built from cells, so Table 4.1, Table 4.2 and Fig. 4.7 share
their runs. Variants are the training runs under ``--from`` (default: the committed runs of
``policies/ch4_u4650k``, every seed) plus ``none`` (the user drives alone) and the DLAFF baselines
``dlaff_sonar`` / ``dlaff_lidar``; ``--from manifest`` evaluates one ``policies/manifest.yaml``
checkpoint per variant instead (cached in ``<out>/cells/``). The SR (reached goals / all goals) and
CR (episodes ending in a crash) carry their 95 % Wilson score interval: SR over the goals of all
episodes pooled, CR over the episodes. A cached cell is reused only when it was run with the same
checkpoint (by SHA-256), user model, episodes, ``--max-steps``, ``--num-envs`` and seed (cells from
before these were recorded are reused as they are).

From scratch in two commands (Sec. 4.6): one Hydra multirun trains a table's models, ``--from`` reads
its runs (:mod:`wcrl.reproduce.runs`). A row's model is one choice of the ``assist_variant`` group
(``conf/assist_variant/``: ``footprint``, the thesis's "user-compliant SAC" rows; ``literal``,
``norisk``, ``agreeability``), so a sweep over it trains a table's rows; ``hydra.sweep.dir`` keeps them
in one folder. Fig. 4.7 on three seeds, Table 4.1, Table 4.2:

    python -m wcrl.train -m +experiment=assist user=laggy +assist_variant=footprint,norisk seed=0,1,2 hydra.sweep.dir=multirun/fig4_7
    python -m wcrl.reproduce table4 --only fig4_7 --from multirun/fig4_7

    python -m wcrl.train -m +experiment=assist user=shaky,laggy,twitchy +assist_variant=footprint seed=0,1,2 hydra.sweep.dir=multirun/table4_1
    python -m wcrl.reproduce table4 --only table4_1 --from multirun/table4_1

    python -m wcrl.train -m +experiment=assist user=laggy +assist_variant=footprint,literal,norisk,agreeability seed=0,1,2 hydra.sweep.dir=multirun/table4_2
    python -m wcrl.reproduce table4 --only table4_2 --from multirun/table4_2

``--from`` takes every run below the folder: runs of the same variant from two multiruns are pooled
as more seeds.

With ``--from DIR`` every run below ``DIR`` is mapped to its variant by its config
(:func:`wcrl.reproduce.runs.shared_control_variant`: ``uc_sac_laggy``, ``uc_sac_laggy_norisk``,
``sac_agreeability_laggy``, ``uc_sac_laggy_dr``, ``uc_sac_laggy_footprint``, ...), and every seed of every
variant a wanted table needs is evaluated, one cell per seed and user, cached as
``<out>/runs/<DIR's name>/<the run's path below DIR>/cells/<variant>__<user>.json``
(:func:`wcrl.reproduce.runs.cache_key`: apart from the shipped checkpoints' ``<out>/cells/`` and from
any other run's; a run and its committed copy share their cells). No seed is chosen: a
table's rate is pooled over the seeds' episodes with its 95 % Wilson interval, followed by the seed
mean ± sample std and the number of seeds (``seeds 45.0 ± 3.2 % (n=3)``). The built-in variants
(none, DLAFF) are evaluated as without ``--from``. A trained variant the folder does not hold is
marked ``missing``; with ``--shipped-fallback`` its shipped ``policies/manifest.yaml`` checkpoint is
evaluated instead (into ``<out>/cells/``, as without ``--from``); the note above each table says which.

Each table ends with the thesis's qualitative claims about it (``CLAIMS``: Sec. 4.6.1 for Tables
4.1-4.3, Fig. 4.7 for risk awareness), each judged per user from the pooled intervals (SR and CR:
Wilson; clearance: the normal interval of the episodes' mean clearance), with the claimed-better row
A and the other row B oriented so that larger is better (the crash rate negated):

* **held**: A's interval lies wholly above B's, the difference of the seed means exceeds the
  claim's margin (Fig. 4.7: 5 points of success), and the seed bands (mean ± std; one seed: its
  value) do not overlap either: the pooled interval treats episodes of different training seeds as
  one sample, the seed bands guard against one lucky seed;
* **not held**: even the far ends of the intervals (A's upper minus B's lower end) fall short of the
  margin: B is credibly better, or A credibly not better by the margin;
* **undecided**: anything else, including a missing cell or a clearance without stored episodes.

A claim about several users holds when it holds for every one of them, is not held when it is not
held for at least one, and is undecided otherwise. This is deliberately conservative (non-overlapping
intervals is a stricter test than an interval of the difference): a "held" is evidence, an
"undecided" mostly says the episodes or seeds are too few.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from .common import ROOT, load_manifest, repo_relative
from .stats import count, is_missing, mean_ci, mean_std, pct, pct_spread, rate_ci, wilson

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

#: The thesis's "user-compliant SAC" rows are the footprint-risk models (``task.risk.mode=footprint``): the
#: literal Eq. 4.10-4.11 risk was shown to fail on the track (docs/decisions.md "A risk of what the command
#: does": 500k steps with the 4.65M user, 100 episodes per user, about one goal of 11 and the chair stalled);
#: the literal models stay as their own rows.
#: UC-SAC with the footprint risk that flags imminent crashes (``+assist_variant=imminent``, docs/decisions.md "A
#: risk that flags what crashes"), as :func:`wcrl.reproduce.runs.shared_control_variant` names its runs
IMMINENT = "uc_sac_{user}_footprint_h0.25_m0.05"
IMMINENT_LAGGY = IMMINENT.format(user="laggy")  # the laggy user's, the rows' model
TABLES = {
    "table4_1": {"none": "none", "shaky": "uc_sac_shaky_footprint", "laggy": "uc_sac_laggy_footprint",
                 "twitchy": "uc_sac_twitchy_footprint",
                 # variants of the models (not in the thesis's table)
                 "laggy, imminent risk": IMMINENT_LAGGY,
                 "laggy, no risk discount": "uc_sac_laggy_norisk",
                 "laggy, literal risk (Eq. 4.10-4.11)": "uc_sac_laggy"},
    "table4_2": {"no assistance": "none", "original SAC + agreeability": "sac_agreeability_laggy",
                 "user-compliant SAC": "uc_sac_laggy_footprint",
                 "user-compliant SAC, imminent risk": IMMINENT_LAGGY,
                 "user-compliant SAC, literal risk (Eq. 4.10-4.11)": "uc_sac_laggy",
                 "user-compliant SAC, no risk discount": "uc_sac_laggy_norisk"},
    # risk awareness (the footprint risk) against the same model without the risk discount
    "fig4_7": {"risk-aware": "uc_sac_laggy_footprint", "no risk": "uc_sac_laggy_norisk"},
    # the imminent-crash footprint risk against the same ablation
    "fig4_7_imminent": {"risk-aware": IMMINENT_LAGGY, "no risk": "uc_sac_laggy_norisk"},
    # the literal Eq. 4.10-4.11 risk against the same ablation
    "fig4_7_literal": {"risk-aware": "uc_sac_laggy", "no risk": "uc_sac_laggy_norisk"},
    "table4_3": {"no assistance": "none", "user-compliant SAC": "uc_sac_laggy_footprint", "DLAFF (sonar)": "dlaff_sonar",
                 "DLAFF (LiDAR)": "dlaff_lidar",
                 # the variants of the laggy model that Table 4.2 shows as well (not in the thesis's table)
                 "user-compliant SAC, imminent risk": IMMINENT_LAGGY,
                 "user-compliant SAC, literal risk (Eq. 4.10-4.11)": "uc_sac_laggy",
                 "user-compliant SAC, no risk discount": "uc_sac_laggy_norisk"},
}
BUILTIN = ("none", "dlaff_sonar", "dlaff_lidar")  # variants that are not checkpoints


@dataclass(frozen=True)
class Claim:
    """A qualitative claim of the thesis about a table: row ``better`` beats row ``worse`` (labels of
    ``TABLES[table]``) in ``metric`` by more than ``margin`` (a fraction: 0.05 = 5 points), for ``users``."""
    text: str
    better: str
    worse: str
    metric: str  # success_rate | crash_rate (lower is better) | clearance_m
    margin: float = 0.0
    users: tuple = USERS


NOISY = ("shaky", "laggy", "twitchy")
#: per table, the claims its verdict lines judge (:func:`claim_lines`); Sec. 4.6.1 and Fig. 4.7
CLAIMS = {
    "table4_1": (Claim("the model trained with the laggy user reaches more goals than no assistance, for every user",
                       "laggy", "none", "success_rate"),),
    "table4_2": (Claim("user-compliant SAC reaches more goals than no assistance", "user-compliant SAC", "no assistance",
                       "success_rate"),
                 Claim("user-compliant SAC crashes less than no assistance", "user-compliant SAC", "no assistance",
                       "crash_rate"),
                 Claim("user-compliant SAC reaches more goals than original SAC + agreeability", "user-compliant SAC",
                       "original SAC + agreeability", "success_rate"),
                 Claim("user-compliant SAC with the imminent risk reaches more goals than no assistance",
                       "user-compliant SAC, imminent risk", "no assistance", "success_rate"),
                 Claim("user-compliant SAC with the imminent risk crashes less than no assistance",
                       "user-compliant SAC, imminent risk", "no assistance", "crash_rate"),
                 Claim("user-compliant SAC with the imminent risk reaches more goals than with the footprint risk",
                       "user-compliant SAC, imminent risk", "user-compliant SAC", "success_rate"),
                 Claim("user-compliant SAC with the imminent risk reaches more goals than original SAC + agreeability",
                       "user-compliant SAC, imminent risk", "original SAC + agreeability", "success_rate"),
                 Claim("user-compliant SAC with the literal risk reaches more goals than no assistance",
                       "user-compliant SAC, literal risk (Eq. 4.10-4.11)", "no assistance", "success_rate"),
                 Claim("user-compliant SAC with the literal risk crashes less than no assistance",
                       "user-compliant SAC, literal risk (Eq. 4.10-4.11)", "no assistance", "crash_rate"),
                 Claim("user-compliant SAC without the risk discount reaches more goals than no assistance",
                       "user-compliant SAC, no risk discount", "no assistance", "success_rate"),
                 Claim("user-compliant SAC without the risk discount crashes less than no assistance",
                       "user-compliant SAC, no risk discount", "no assistance", "crash_rate"),
                 Claim("user-compliant SAC without the risk discount reaches more goals than original SAC + agreeability",
                       "user-compliant SAC, no risk discount", "original SAC + agreeability", "success_rate")),
    "table4_3": tuple(Claim(f"user-compliant SAC reaches more goals than {d} with the noisy users", "user-compliant SAC", d,
                            "success_rate", users=NOISY) for d in ("DLAFF (sonar)", "DLAFF (LiDAR)")),
    "fig4_7": (Claim("risk awareness: more than 5 points more success", "risk-aware", "no risk", "success_rate", 0.05),
               Claim("risk awareness: a lower crash rate", "risk-aware", "no risk", "crash_rate"),
               Claim("risk awareness: more clearance", "risk-aware", "no risk", "clearance_m")),
}
CLAIMS["fig4_7_literal"] = CLAIMS["fig4_7_imminent"] = CLAIMS["fig4_7"]
LOWER_IS_BETTER = ("crash_rate",)
RULE = ("Claims, judged per user from the 95 % intervals (pooled over the seeds): **held** = the claimed-better row's "
        "interval lies wholly beyond the other's, the seed means differ by more than the claim's margin and the seeds' "
        "mean ± std bands do not overlap; **not held** = even the intervals' far ends differ by less than the margin; "
        "else **undecided** (rule: wcrl.reproduce.chapter4). A claim holds when it holds for every user it names.")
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


def _counts(s: dict, n_goals: int = COMBINED_GOALS) -> dict:
    """``{"success_rate": (goals reached, goals), "crash_rate": (crashed episodes, episodes)}`` behind a
    summary's rates: its exact counts when it has them, else ``n_goals`` per episode."""
    n = int(s["episodes"])
    goals = ((int(s["goals_reached"]), int(s["goals_total"])) if "goals_total" in s
             else (count(s["success_rate"], n * n_goals), n * n_goals))
    crashes = int(s["crash_episodes"]) if "crash_episodes" in s else count(s["crash_rate"], n)
    return {"success_rate": goals, "crash_rate": (crashes, n)}


def _spread(s: dict, key: str) -> str:
    """``, seeds 45.0 ± 3.2 % (n=3), per seed 41.5 / 46.0 / 47.5`` after a rate pooled over seeds
    (:func:`pool`; per seed in training-seed order, so that one seed's failure is seen); nothing for one cell."""
    if "seeds" not in s:
        return ""
    per = " / ".join(f"{100 * x[key]:.1f}" for x in s["seeds"])
    return f", seeds {pct_spread(x[key] for x in s['seeds'])}" + (f", per seed {per}" if len(s["seeds"]) > 1 else "")


def sr_ci(s: dict, n_goals: int = COMBINED_GOALS) -> str:
    """The SR with its interval over the goals (exact counts when the summary has them, else
    ``n_goals`` per episode), and over seeds their spread."""
    return rate_ci(*_counts(s, n_goals)["success_rate"]) + _spread(s, "success_rate")


def cr_ci(s: dict) -> str:
    return rate_ci(*_counts(s)["crash_rate"]) + _spread(s, "crash_rate")


def num(s: dict, key: str, digits: int = 2) -> str:
    """A mean that is no rate (the clearance of Fig. 4.7), and over seeds the seed mean ± std."""
    if "seeds" not in s:
        return fmt(s[key], digits)
    m, sd, n = mean_std(x.get(key) for x in s["seeds"])
    return f"{fmt(s[key], digits)}, seeds {fmt(m, digits)} ± {fmt(sd, digits)} (n={n})"


def cell_path(cells: Path, variant: str, user: str) -> Path:
    return Path(cells) / f"{variant}__{user}.json"


def load_cell(cells: Path, variant: str, user: str) -> dict | None:
    """A cell's summary (with the counts and the clearances of its stored episodes, when it has them), or None."""
    p = cell_path(cells, variant, user)
    if not p.exists():
        return None
    data = json.loads(p.read_text())
    s = dict(data["summary"])
    eps = data.get("episodes")
    if eps and len(eps) == int(s.get("episodes", -1)) and all("goals_reached" in e and "n_goals" in e for e in eps):
        s.update(counts(eps))
        if all("clearance_m" in e for e in eps):
            s["clearance_episodes"] = [float(e["clearance_m"]) for e in eps]
    return s


def _wmean(seeds: list[dict], key: str, weights: list[float]) -> float:
    pairs = [(float(x[key]), w) for x, w in zip(seeds, weights) if w and not is_missing(x.get(key))]
    total = sum(w for _, w in pairs)
    return sum(v * w for v, w in pairs) / total if total else float("nan")


def pool(seeds: list[dict]) -> dict:
    """The cells of one (variant, user) over training seeds as one: the counts summed (the pooled
    Wilson intervals), the means weighted by what they average over (episodes; steps for the
    clearance and the agreeability; fully successful episodes for the completion time), the seeds'
    own summaries under ``seeds`` (their spread)."""
    eps = [int(x["episodes"]) for x in seeds]
    steps = [float(x["steps"]) * n for x, n in zip(seeds, eps)]
    out = {key: _wmean(seeds, key, eps) for key in ("step_ratio", "steps", "episode_time_s", "reward", "full_success")}
    out |= {"clearance_m": _wmean(seeds, "clearance_m", steps), "agreeability": _wmean(seeds, "agreeability", steps),
            "time_s": _wmean(seeds, "time_s", [float(x.get("full_success", 0.0)) * n for x, n in zip(seeds, eps)])}
    c = [_counts(x) for x in seeds]
    out |= {"episodes": sum(eps), "seeds": seeds, "goals_reached": sum(x["success_rate"][0] for x in c),
            "goals_total": sum(x["success_rate"][1] for x in c), "crash_episodes": sum(x["crash_rate"][0] for x in c)}
    out |= {"success_rate": out["goals_reached"] / max(out["goals_total"], 1),
            "crash_rate": out["crash_episodes"] / max(out["episodes"], 1)}
    if all("clearance_episodes" in x for x in seeds):
        out["clearance_episodes"] = [v for x in seeds for v in x["clearance_episodes"]]
    return out


def _source(cells, variant: str):
    return cells.get(variant, ()) if isinstance(cells, dict) else cells


def folders(cells, variant: str) -> list[Path]:
    """The cells folders of ``variant``. ``cells`` is one folder (the shipped checkpoints', ``<out>/cells``)
    or, with ``--from``, ``{variant: a list of its seeds' cells folders, or one folder (a built-in or
    shipped variant: no seeds)}``."""
    src = _source(cells, variant)
    return [Path(src)] if isinstance(src, (str, Path)) else [Path(f) for f in src]


def cell(cells, variant: str, user: str) -> dict | None:
    """The (variant, user) cell of ``cells`` (:func:`folders`); over a list of seeds' folders their
    cells pooled (:func:`pool`)."""
    src = _source(cells, variant)
    if isinstance(src, (str, Path)):
        return load_cell(src, variant, user)
    seeds = [c for c in (load_cell(f, variant, user) for f in src) if c]
    return pool(seeds) if seeds else None


def absent(cells, variant: str) -> str:
    """What a table shows for a cell it has not: ``missing`` (a variant the ``--from`` folder lacks) or ``not run``."""
    return "missing" if isinstance(cells, dict) and not cells.get(variant) else "not run"


def _shown(cells, rows: dict[str, str], thesis_rows) -> tuple[dict[str, str], str]:
    """``(rows to show, a note)``: the thesis's own rows always (``missing`` where nothing was run), a variant
    row of wcrl's (``"laggy, no risk discount"``, ``"... literal risk (Eq. 4.10-4.11)"``) only where some user has a cell;
    the others are named in the note."""
    shown = {k: v for k, v in rows.items() if k in thesis_rows or any(cell(cells, v, u) for u in USERS)}
    dropped = [k for k in rows if k not in shown]
    return shown, (f"\nRows without any cell, not shown: {'; '.join(dropped)}.\n" if dropped else "")


def table_4_1(cells, rows: dict[str, str]) -> str:
    """``rows``: Table 4.1 row label (none / shaky / laggy / twitchy) -> variant name of the cells
    (``cells``: a folder or ``{variant: folders}``, :func:`folders`)."""
    rows, note = _shown(cells, rows, TABLE_4_1)
    lines = ["| training user (delta) | " + " | ".join(f"{u}: SR [95 % CI] (thesis)" for u in USERS) + " |",
             "|---|" + "---|" * len(USERS)]
    deltas = {"none": "", "shaky": " (0.3)", "laggy": " (0.5)", "twitchy": " (1.2)"}
    for label, variant in rows.items():
        base = label.split(",")[0]  # "laggy, a variant" compares with the thesis's laggy row
        cells_ = []
        for j, u in enumerate(USERS):
            c = cell(cells, variant, u)
            cells_.append(f"{sr_ci(c) if c else absent(cells, variant)} ({pct(TABLE_4_1[base][j], 0)})")
        name = f"{base}{deltas.get(base, '')}{label[len(base):]}"
        lines.append(f"| {name} | " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n" + note


_CELL = {"success_rate": sr_ci, "crash_rate": cr_ci}


def _ref(key: str, v) -> str:
    return pct(v, 0) if key in _CELL else fmt(v)


def _per_user_table(cells, rows: dict[str, str], ref: dict, keys: tuple, header: str) -> str:
    """One row per ``rows`` label (-> variant), one cell per user: ``keys`` of the cell, wcrl then (thesis)."""
    rows, note = _shown(cells, rows, ref)
    lines = ["| method | " + " | ".join(f"{u}: {header}" for u in USERS) + " |", "|---|" + "---|" * len(USERS)]
    for label, variant in rows.items():
        out = []
        for u in USERS:
            c = cell(cells, variant, u)
            got = " / ".join(_CELL[k](c) if k in _CELL else fmt(c[k]) for k in keys) if c else absent(cells, variant)
            r = ref.get(label) or ref.get(label.split(" (")[0])  # "X (a variant)" compares with the thesis's X
            out.append(f"{got} ({' / '.join(_ref(k, v) for k, v in zip(keys, r[u]))})" if r else got)
        lines.append(f"| {label} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n" + note


def table_4_2(cells, rows: dict[str, str]) -> str:
    """``rows``: Table 4.2 row label -> variant. Cells: SR / CR / ESR, wcrl then (thesis)."""
    return _per_user_table(cells, rows, TABLE_4_2, ("success_rate", "crash_rate", "step_ratio"), "SR / CR / ESR")


def table_4_3(cells, rows: dict[str, str]) -> str:
    """``rows``: Table 4.3 row label -> variant (dlaff_sonar, dlaff_lidar). Cells: success / crash rate."""
    return _per_user_table(cells, rows, TABLE_4_3, ("success_rate", "crash_rate"), "success / crash rate")


BUILDERS = {"table4_1": table_4_1, "table4_2": table_4_2, "table4_3": table_4_3}


def table_risk(cells, with_risk: str, without_risk: str) -> str:
    """Fig. 4.7 as a table: success, crash rate, clearance and completion time with and without risk."""
    lines = ["| user | model | success rate [95 % CI] | crash rate [95 % CI] | clearance (m) | completion time (s) "
             "| episode time (s) |", "|---|---|---|---|---|---|---|"]
    for u in USERS:
        for label, variant in (("risk-aware", with_risk), ("no risk", without_risk)):
            c = cell(cells, variant, u)
            if c is None:
                lines.append(f"| {u} | {label} | {absent(cells, variant)} | | | | |")
                continue
            lines.append(f"| {u} | {label} | {sr_ci(c)} | {cr_ci(c)} | {num(c, 'clearance_m', 3)} "
                         f"| {fmt(c['time_s'], 1)} | {fmt(c['episode_time_s'], 1)} |")
    return "\n".join(lines) + "\n"


def plot_risk(cells, with_risk: str, without_risk: str, path: Path) -> None:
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
            vals = [(cell(cells, variant, u) or {}).get(key, float("nan")) for u in USERS]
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
# the thesis's claims about each table, judged from the intervals (module docstring: the rule)


def interval(c: dict, metric: str) -> tuple[float, float, float] | None:
    """``(value, lo, hi)`` of a cell's ``metric``: SR and CR with their Wilson interval (goals / episodes),
    the clearance with the normal interval of its episodes' mean; None where there is none."""
    if metric == "clearance_m":
        eps = c.get("clearance_episodes")
        return mean_ci(eps) if eps else None
    k, n = _counts(c)[metric]
    return (k / n, *wilson(k, n)) if n else None


def _oriented(c: dict, metric: str):
    """(interval, seed mean, seed std) of a cell, negated for a metric where lower is better."""
    i = interval(c, metric)
    if i is None:
        return None
    m, sd, _ = mean_std(x.get(metric) for x in c.get("seeds", [c]))
    sd = 0.0 if math.isnan(sd) else sd
    return (i, m, sd) if metric not in LOWER_IS_BETTER else ((-i[0], -i[2], -i[1]), -m, sd)


def judge(better: dict | None, worse: dict | None, claim: Claim) -> str:
    """``held`` / ``not held`` / ``undecided``: the claim for one user, from the two cells."""
    a, b = (_oriented(c, claim.metric) if c else None for c in (better, worse))
    if a is None or b is None:
        return "undecided"
    ((_, lo_a, hi_a), m_a, s_a), ((_, lo_b, hi_b), m_b, s_b) = a, b
    if hi_a - lo_b < claim.margin:
        return "not held"
    if lo_a > hi_b and m_a - m_b > claim.margin and m_a - s_a > m_b + s_b:
        return "held"
    return "undecided"


def evidence(c: dict | None, metric: str) -> str:
    """The numbers a verdict rests on: the cell's pooled value and interval (and how many seeds)."""
    if c is None:
        return "missing"
    seeds = "" if "seeds" not in c else f" (n={len(c['seeds'])} seeds)"
    i = interval(c, metric)
    if i is None:
        return f"{fmt(c[metric], 3)} (no episodes stored: no interval)"
    if metric in _CELL:
        return rate_ci(*_counts(c)[metric]) + seeds
    lo, hi = (fmt(v, 3) if math.isfinite(v) else "-" for v in i[1:])
    return f"{fmt(i[0], 3)} [{lo}, {hi}]{seeds}"


def claim_lines(cells, rows: dict[str, str], claims: tuple[Claim, ...]) -> str:
    """The verdict of each claim (overall, then per user with its evidence), for a table whose rows
    (label -> variant) are ``rows``."""
    lines = [RULE, ""]
    for cl in claims:
        per = []
        for u in cl.users:
            a, b = cell(cells, rows[cl.better], u), cell(cells, rows[cl.worse], u)
            per.append((u, judge(a, b, cl), a, b))
        words = [w for _, w, _, _ in per]
        overall = "held" if all(w == "held" for w in words) else "not held" if "not held" in words else "undecided"
        detail = "; ".join(f"{u} {w}: {evidence(a, cl.metric)} vs {evidence(b, cl.metric)}" for u, w, a, b in per)
        lines.append(f"- **{overall}**: {cl.text} ({cl.better} vs {cl.worse}, {cl.metric}). {detail}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# table4: Tables 4.1-4.3 and Fig. 4.7


def _repo_path(path: str) -> str:
    return repo_relative(path) or str(Path(path).resolve())


def settings(checkpoint: str, args, user_model: str | None = None) -> dict:
    """What a cell is run with; a cached cell is reused only with the same (a cell of before they were
    recorded: always). The checkpoints relative to the repository when they are in it; ``user_model``
    is the simulated user's autonomous policy (``task.user_model.checkpoint``), which every cell's
    user drives with, so a cell of another user model is run again. Each file is also recorded by the
    SHA-256 of its bytes: a checkpoint replaced at the same path (a policy shipped again) reruns the cell."""
    ckpt = checkpoint if checkpoint in BUILTIN else _repo_path(checkpoint)
    out = {"checkpoint": ckpt, "episodes": args.episodes, "max_steps": getattr(args, "max_steps", None),
           "num_envs": args.num_envs, "seed": args.seed}
    if checkpoint not in BUILTIN and Path(checkpoint).is_file():  # a missing one fails where it is evaluated
        out["checkpoint_sha256"] = file_sha256(checkpoint)
    if user_model is not None:
        from ..eval.checkpoints import resolve_checkpoint_path

        resolved = resolve_checkpoint_path(user_model)
        out["user_model"] = _repo_path(str(resolved))
        out["user_model_sha256"] = file_sha256(resolved)
    return out


def same_settings(cached: dict, wanted: dict) -> bool:
    """Whether a cached cell's settings are ``wanted``: equal, where the checkpoint may lie at another
    path when both record the same SHA-256 (a run read from its committed copy: :func:`wcrl.reproduce.runs.cache_key`)."""
    if cached == wanted:
        return True
    sha = wanted.get("checkpoint_sha256")
    strip = lambda d: {k: v for k, v in d.items() if k != "checkpoint"}  # noqa: E731
    return sha is not None and cached.get("checkpoint_sha256") == sha and strip(cached) == strip(wanted)


def file_sha256(path) -> str:
    """SHA-256 (hex) of a file's bytes (``hashlib.file_digest``)."""
    import hashlib

    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def run_cell(variant: str, user: str, checkpoint: str, args, cells: Path) -> dict:
    import numpy as np
    from omegaconf import OmegaConf

    from ..config import compose
    from ..evaluate_shared import evaluate_user

    path = cell_path(cells, variant, user)
    max_steps = getattr(args, "max_steps", None)
    cfg = compose("evaluate_shared", [f"assist={checkpoint}", f"eval.episodes={args.episodes}",
                                      f"eval.num_envs={args.num_envs}", f"seed={args.seed}", "eval.draw_episodes=1"]
                  + ([f"eval.max_steps={max_steps}"] if max_steps else []))
    user_model = OmegaConf.select(cfg, "task.user_model.checkpoint")
    wanted = settings(checkpoint, args, None if user_model is None else str(user_model))
    if path.exists() and not args.force:
        cached = json.loads(path.read_text())
        if same_settings(cached.get("settings", wanted), wanted):
            return cached
    summary, rows = evaluate_user(cfg, user)
    summary["assist"] = variant
    out = {"summary": summary, "checkpoint": checkpoint, "settings": wanted, "episodes": [  # the world file's scene
        {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items() if k not in ("scene", "route")}
        for r in rows]}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    print(f"{variant:22s} {user:8s} SR {summary['success_rate']:.3f} CR {summary['crash_rate']:.3f} "
          f"ESR {summary['step_ratio']:.3f} clearance {summary['clearance_m']:.3f} psi {summary['agreeability']:.3f}",
          flush=True)
    return out


def wanted_tables(args) -> tuple[list[str], list[str]]:
    """``(tables, variants)`` of ``--only`` / ``--variants`` (``--variants``: those cells, no table)."""
    wanted = [t.strip() for t in args.only.split(",") if t.strip()]
    for t in wanted:
        if t not in TABLES:
            raise SystemExit(f"unknown table {t!r}; expected {sorted(TABLES)}")
    variants = list(dict.fromkeys(v for t in wanted for v in TABLES[t].values()))
    if args.variants:
        variants, wanted = [v.strip() for v in args.variants.split(",") if v.strip()], []
    return wanted, variants


def run_shipped(variant: str, manifest: dict, args, cells: Path) -> None:
    """Every user's cell of a built-in variant or a ``policies/manifest.yaml`` entry into ``cells``; a
    shipped model's evaluation also goes into its ``provenance.json``."""
    ckpt = variant if variant in BUILTIN else str(ROOT / manifest[variant])
    done = {u: run_cell(variant, u, ckpt, args, cells) for u in USERS}
    results = {u: c["summary"] for u, c in done.items()}
    prov = Path(ckpt).parent / "provenance.json"
    if variant not in BUILTIN and prov.exists():
        p = json.loads(prov.read_text())
        used = done[USERS[0]].get("settings", {})  # the simulated user's checkpoint the cells were run with
        p["evaluation_shared"] = {"scenario": "wst_train combined (11 goals)", "episodes": results[USERS[0]]["episodes"],
                                  "seed": args.seed, "command": "python -m wcrl.reproduce table4",
                                  "user_model": used.get("user_model"), "user_model_sha256": used.get("user_model_sha256"),
                                  "summary": results}
        prov.write_text(json.dumps(p, indent=2))


def users_of(args) -> tuple:
    """The users ``--users`` names (default: every column, :data:`USERS`); an unknown one is refused."""
    users = tuple(u.strip() for u in (getattr(args, "users", None) or ",".join(USERS)).split(",") if u.strip())
    unknown = [u for u in users if u not in USERS]
    if unknown or not users:
        raise SystemExit(f"--users: one or more of {list(USERS)}, got {getattr(args, 'users', None)!r}")
    return users


def run_from(args, variants: list[str], out: Path, manifest: dict) -> tuple[dict, str]:
    """``--from``: ``({variant: the cells folder of each of its runs, or one folder}, note)``. Every run
    of a wanted variant is evaluated into ``<out>/runs/<its path>/cells`` (:func:`wcrl.reproduce.runs.cache_key`);
    the built-in variants, and with ``--shipped-fallback`` the shipped checkpoint of a variant the
    folder lacks, into ``<out>/cells``; the other variants it lacks get no folder (``missing``). With
    ``--users`` only those users' cells of the runs are evaluated (the others show ``not run`` unless cached)."""
    from .runs import cache_key, discover, group, shared_control_variant

    groups, skipped = group(discover(args.from_), shared_control_variant, other="not a shared-control run (Chapter 3)")
    cells: dict = {}
    shipped, missing = [], []
    for v in variants:
        if v in groups:
            cells[v] = [out / "runs" / cache_key(r, args.from_) / "cells" for r in groups[v]]
            for r, folder in zip(groups[v], cells[v]):
                for u in users_of(args):
                    run_cell(v, u, str(r.checkpoint), args, folder)
        elif v in BUILTIN or (args.shipped_fallback and v in manifest):
            run_shipped(v, manifest, args, out / "cells")
            cells[v] = out / "cells"
            shipped += [] if v in BUILTIN else [v]
        else:
            cells[v], missing = [], missing + [v]
    return cells, _from_note(args, groups, variants, skipped, shipped, missing)


def _from_note(args, groups: dict, variants: list[str], skipped: list[str], shipped: list[str], missing: list[str]) -> str:
    """The note of a ``--from`` table: the folder, the seeds of each variant, what came from elsewhere or not at all."""
    seeds = "; ".join(f"{v}: " + ", ".join(f"{r.name} (seed {r.seed})" for r in groups[v]) for v in variants if v in groups)
    note = (f"Runs under `{repo_relative(args.from_) or args.from_}`, every seed evaluated, none chosen: each rate pooled over the seeds' episodes "
            f"with its 95 % Wilson interval, then `seeds` mean ± sample std over the seeds (n = seeds). "
            f"Seeds: {seeds or 'none'}.")
    if shipped:
        note += f" From the shipped checkpoints (--shipped-fallback: not in the folder): {', '.join(shipped)}."
    if missing:
        hint = "" if args.shipped_fallback else "; --shipped-fallback evaluates the shipped ones"
        note += f" Missing (not in the folder{hint}): {', '.join(missing)}."
    others = [f"{v} ({len(rs)} runs)" for v, rs in groups.items() if v not in variants]
    if others:
        note += f" Also found, in no wanted table (--variants evaluates them): {', '.join(others)}."
    if skipped:
        note += " Skipped: " + "; ".join(skipped) + "."
    return note


def run_table4(args) -> dict:
    """Every (variant, user) cell of the wanted tables, then ``table4_1.md``, ``table4_2.md``,
    ``table4_3.md``, ``fig4_7.md`` / ``fig4_7.png`` and ``trajectories_laggy.png`` under ``--out``; with
    ``--from`` the cells of the runs under a folder (:func:`run_from`)."""
    import numpy as np

    from ..config import compose
    from ..evaluate_shared import draw_trajectories

    out = Path(args.out)
    manifest = load_manifest(ROOT / "policies" / "manifest.yaml")
    wanted, variants = wanted_tables(args)
    if getattr(args, "from_", None):
        cells, from_note = run_from(args, variants, out, manifest)
    else:
        missing = [v for v in variants if v not in BUILTIN and v not in manifest]
        if missing:
            raise SystemExit(f"policies/manifest.yaml has no entry for {missing}")
        for v in variants:
            run_shipped(v, manifest, args, out / "cells")
        cells, from_note = out / "cells", ""
    texts = {}
    for name in (t for t in TABLES if t in wanted):
        rows = TABLES[name]
        if name.startswith("fig"):
            texts[name] = table_risk(cells, rows["risk-aware"], rows["no risk"]) + f"\nFig. 4.7 (thesis): {FIG_4_7_CLAIMS}. "
            plot_risk(cells, rows["risk-aware"], rows["no risk"], out / f"{name}.png")
        else:
            texts[name] = BUILDERS[name](cells, rows) + "\n"
        texts[name] += claim_lines(cells, rows, CLAIMS[name])
    summaries = {(v, u): cell(cells, v, u) for v in variants for u in USERS}
    counts_ = sorted({int(c["episodes"]) for c in summaries.values() if c})
    first = {v: next((summaries[v, u] for u in USERS if summaries[v, u]), None) for v in variants}  # any user's cell
    per_variant = ", ".join(f"{v} {first[v]['episodes']}" for v in variants if first[v])
    header = (f"{'-'.join(map(str, [counts_[0], counts_[-1]] if len(counts_) > 1 else counts_))} episodes per cell "
              f"({per_variant}) on the combined WST scenario (11 goals), seed {args.seed}; "
              f"wcrl's numbers, the thesis's in round brackets. {NOTE}" + (f" {from_note}" if from_note else "") + "\n\n")
    for name, text in texts.items():
        (out / f"{name}.md").write_text(header + text)
        print(f"## {name}\n{text}")
    if not wanted:
        return texts
    # the laggy user, unassisted and assisted, on one map
    rows = []
    for v in ("none", TABLES["table4_2"]["user-compliant SAC"], TABLES["table4_2"]["user-compliant SAC, literal risk (Eq. 4.10-4.11)"]):
        p = next((q for q in (cell_path(f, v, "laggy") for f in folders(cells, v)) if q.exists()), None)
        eps = json.loads(p.read_text()).get("episodes") if p else None
        if eps:
            ep = eps[0]
            ep["xy"], ep["crash_xy"] = np.asarray(ep["xy"]).reshape(-1, 2), np.asarray(ep["crash_xy"]).reshape(-1, 2)
            ep["assist"] = "unassisted" if v == "none" else v
            rows.append(ep)
    if rows:
        draw_trajectories(compose("evaluate_shared"), rows, out / "trajectories_laggy.png",
                          "laggy user on the combined WST scenario: unassisted vs assisted (footprint and literal risk)")
    return texts


# ---------------------------------------------------------------------------------------------
# fig4_3: the noise sweep


def run_fig4_3(args) -> dict:
    """Fig. 4.3: the autonomous agent as a user under a sweep of each noise level, unassisted.

    For each noise model (laggy p, shaky sigma, twitchy p) and level, the shipped autonomous policy
    (``task.user_model``) drives the combined WST scenario with its command corrupted by the noise and
    executed directly (``assist=none``). Plots episode reward, episode steps and success rate against
    the level (``fig4_3.png``) and writes ``fig4_3.md``; runs are cached in ``<out>/sweep/``, each with its
    settings (:func:`settings`: episodes, envs, seed, the user model and its SHA-256), and reused only with the
    same (a level cached before settings were recorded: as it is). Level 0 is the same noise-free user for every
    noise model (each user's draws come from its own generator, and with p = 0 or sigma = 0 every one of them
    emits the clean command), so it is evaluated once and shared by the three curves."""
    from omegaconf import OmegaConf

    from ..config import compose
    from ..evaluate_shared import evaluate_user, load_user_config

    out = Path(args.out)
    cfg = compose("evaluate_shared", ["assist=none", f"eval.episodes={args.episodes}", f"eval.num_envs={args.num_envs}",
                                      f"seed={args.seed}", "eval.draw_episodes=0"])
    user_model = OmegaConf.select(cfg, "task.user_model.checkpoint")
    wanted = settings("none", args, None if user_model is None else str(user_model))
    results: dict[str, list] = {}
    for noise, (param, levels) in SWEEP.items():
        results[noise] = []
        for level in levels:
            path = out / "sweep" / _level_file(noise, param, level)
            cached = _cached_level(out / "sweep", noise, param, level, wanted) if not args.force else None
            if cached is not None:
                s = cached
            else:
                user = load_user_config(noise)
                OmegaConf.set_struct(user, False)
                user[param] = float(level)
                s, rows = evaluate_user(cfg, user, label=f"{noise} {param}={level:g}")
                s.update(counts(rows))
                s["settings"] = wanted  # a level of another user model, episode count or seed is run again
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


def _level_file(noise: str, param: str, level: float) -> str:
    """The cache file name of one Fig. 4.3 level (``laggy_p0.55.json``)."""
    return f"{noise}_{param}{level:g}.json"


def _cached_level(sweep: Path, noise: str, param: str, level: float, wanted: dict) -> dict | None:
    """The cached result of one Fig. 4.3 level run with the ``wanted`` settings, or None. Level 0 (the
    noise-free user) may come from any noise model's level-0 file (:func:`run_fig4_3`)."""
    names = [_level_file(noise, param, level)]
    if level == 0:
        names += [_level_file(n, p, 0.0) for n, (p, _) in SWEEP.items() if n != noise]
    for name in names:
        path = sweep / name
        if path.exists():
            cached = json.loads(path.read_text())
            if same_settings(cached.get("settings", wanted), wanted):
                return cached
    return None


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
