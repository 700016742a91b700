"""The human studies' tables (Sec. 4.6.3 joystick, Sec. 5.5 head control) from recorded trial runs,
with paired statistics, and a simulated cohort that runs the whole protocol (issue 21).

    python -m wcrl.study --runs outputs/study/joystick                # the study table of a trial folder
    python -m wcrl.study --runs outputs/study/head --out docs/results/my_study
    python -m wcrl.study --simulate --study head --participants 13 --max-time-s 60 \\
        --runs-dir outputs/study/sim_head --out docs/results/study_sim          # a simulated cohort, then its table

Input: a trial folder (``<folder>/runs/pNNN_runK.json``, or the ``runs`` folder itself) as
:class:`wcrl.deploy.trial.RunRecorder` writes it: from the real chair (``wcrl.deploy.node``, trial
mode), a person in the simulator (``python -m wcrl.interfaces.teleop --participant N --run K``) or
a simulated participant (:func:`simulate_cohort`).

The study (Sec. 4.6.3; Sec. 5.5.1 "identical"): every participant drives assisted and unassisted,
blind, in the counterbalanced order of :func:`wcrl.deploy.trial.assistance_order`. Per participant
and condition the runs are averaged (one run each in the thesis), and each metric is compared on the
participants' paired values, ``d = assisted - unassisted``:

* ``collisions`` per run (bumper events, on the robot; in the simulator the onsets of a crash: contact
  or a range below 5 cm; a collision does not end a trial run);
* ``completion time`` s, of completed runs only (a participant without a completed run in both
  conditions is left out of that metric's pairs; ``n`` says how many pairs are left);
* ``clearance`` cm: the run's mean of the per-step minimum obstacle distance (the thesis's "average
  minimum distance to nearest obstacle"; the robot's minimum sonar range, the simulator's exact one);
* ``agreeability``: the run's mean exp(-||a_h - a||) (Eq. 4.15, k = 1); 1 without assistance;
* ``distance travelled`` m (Sec. 4.6.3 lists it) and ``progress``, the fraction of subgoals reached
  (simulator runs; 1 for a completed run elsewhere).

Statistics of each metric's differences: mean and SD, the mean per-participant change in percent of
the unassisted value (Fig. 4.13 / 5.9 show it per participant), the Wilcoxon signed-rank test
(``scipy.stats.wilcoxon``, two-sided, zero differences dropped: Wilcoxon's method), and two effect
sizes: the matched-pairs rank-biserial correlation ``r = (R+ - R-) / (R+ + R-)`` over the ranked
non-zero ``|d|`` (Kerby 2014; +1: every participant higher with assistance) and Cohen's
``d_z = mean(d) / SD(d)``. The thesis's figures for the same metric are shown beside them.

Outputs in ``--out`` (default: the trial folder): ``study.md`` (the table, then one row per
participant), ``study.json``, ``study_participants.csv``, ``study.png`` (per-participant collisions,
completion time or progress, clearance: Fig. 4.12-4.13 / 5.9-5.10).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

__all__ = ["METRICS", "THESIS", "load_study", "pair_participants", "paired_stats", "rank_biserial", "cohens_dz",
           "study_report", "write_report", "simulate_cohort", "main"]

#: (key, label, unit scale applied to the stored value, digits)
METRICS = [
    ("collisions", "collisions per run", 1.0, 2),
    ("time_s", "completion time s", 1.0, 1),
    ("clearance_cm", "clearance cm", 1.0, 1),
    ("agreeability", "agreeability (Eq. 4.15)", 1.0, 3),
    ("distance_m", "distance travelled m", 1.0, 1),
    ("progress", "progress (subgoals reached)", 1.0, 2),
]

#: the thesis's figures: (unassisted, assisted), each (mean, SD) or None where not reported
THESIS = {
    "joystick": {  # Sec. 4.6.3, 13 participants, the standard joystick
        "section": "Sec. 4.6.3 (joystick)",
        "collisions": ((3 / 13, None), (0.0, None)),        # 3 collisions (2 participants) vs none
        "time_s": ((52.1, 4.69), (64.1, None)),             # 52.1 s, "increased by an average of 12 s" (+22.3 %)
        "clearance_cm": ((38.7, 3.2), (42.3, 1.9)),
        "agreeability": ((None, None), (0.79, 0.02)),
    },
    "head": {  # Sec. 5.5.2, 13 participants, head control in continuous mode
        "section": "Sec. 5.5 (head control)",
        "collisions": ((4.77, 2.58), (0.38, 0.62)),
        "time_s": ((159.36, 51.16), (135.4, 33.0)),
        "clearance_cm": ((31.8, 3.3), (36.8, 3.4)),
        "agreeability": ((None, None), (0.74, 0.08)),
    },
}


# ---------------------------------------------------------------------------------------------
# runs -> per-run values -> per-participant pairs


def _runs_folder(folder: str | Path) -> Path:
    f = Path(folder)
    if f.name == "runs" and not (f / "runs").is_dir():
        return f.parent
    return f


def _run_values(rec: dict) -> dict:
    row, extra = rec["row"], rec.get("extra") or {}
    steps = rec.get("steps") or []
    if "distance_m" in extra:
        dist = float(extra["distance_m"])
    elif len(steps) > 1:
        xy = np.array([[s["x"], s["y"]] for s in steps], dtype=float)
        dist = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
    else:
        dist = math.nan
    goals, n_goals = extra.get("goals_reached", row["goals_reached"]), extra.get("n_goals", row["n_goals"])
    completed = bool(extra.get("completed", int(row["goals_reached"]) >= int(row["n_goals"])))
    return {
        "participant": int(row["participant"]), "run": int(row["run"]), "assistance": bool(row["assistance"]),
        "completed": completed, "collisions": float(row["collisions"]),
        "time_s": float(row["time_s"]) if completed else math.nan,
        "clearance_cm": 100.0 * float(row["mean_clearance_m"]), "agreeability": float(row["agreeability"]),
        "distance_m": dist, "progress": float(goals) / float(n_goals) if n_goals else math.nan,
        "run_time_s": float(row["time_s"]),
        "interface": str(extra.get("interface", "joystick")), "study": extra.get("study"), "site": rec.get("site", "real_robot"),
        "model": extra.get("model"), "course": row.get("scenario"),
    }


def load_study(folder: str | Path) -> list[dict]:
    """The runs of a trial folder (``runs/*.json``), one dict of metric values per run."""
    from wcrl.deploy.trial import load_runs

    folder = _runs_folder(folder)
    if not (folder / "runs").is_dir():
        raise FileNotFoundError(f"{folder}: no runs/ folder (a trial folder holds runs/pNNN_runK.json)")
    recs = load_runs(folder)
    if not recs:
        raise ValueError(f"{folder}/runs holds no run records (pNNN_runK.json)")
    return [_run_values(r) for r in recs]


def study_kind(runs: Sequence[dict]) -> str:
    """``joystick`` (Sec. 4.6.3) or ``head`` (Sec. 5.5), from the runs' study / interface."""
    kinds = set()
    for r in runs:
        s = r.get("study")
        kinds.add(s if s in THESIS else ("head" if "head" in str(r.get("interface", "")) else "joystick"))
    if len(kinds) != 1:
        raise ValueError(f"the runs mix studies {sorted(kinds)}: report them separately or pass --kind")
    return kinds.pop()


def _mean(vals: Iterable[float]) -> float:
    v = [x for x in vals if not math.isnan(x)]
    return float(np.mean(v)) if v else math.nan


def pair_participants(runs: Sequence[dict]) -> tuple[list[dict], list[int]]:
    """Per participant with both conditions: each metric's mean over that condition's runs
    (``<metric>_off`` / ``<metric>_on``) and the order; plus the participants missing a condition."""
    by: dict[int, list[dict]] = {}
    for r in runs:
        by.setdefault(r["participant"], []).append(r)
    pairs, missing = [], []
    for p in sorted(by):
        rs = sorted(by[p], key=lambda r: r["run"])
        on = [r for r in rs if r["assistance"]]
        off = [r for r in rs if not r["assistance"]]
        if not on or not off:
            missing.append(p)
            continue
        d = {"participant": p, "order": "".join("A" if r["assistance"] else "B" for r in rs), "runs": len(rs)}
        for key, *_ in METRICS:
            d[f"{key}_off"] = _mean(r[key] for r in off)
            d[f"{key}_on"] = _mean(r[key] for r in on)
        d["completed_off"] = sum(r["completed"] for r in off) / len(off)
        d["completed_on"] = sum(r["completed"] for r in on) / len(on)
        pairs.append(d)
    return pairs, missing


# ---------------------------------------------------------------------------------------------
# paired statistics


def rank_biserial(d: Sequence[float]) -> float:
    """Matched-pairs rank-biserial correlation (Kerby 2014): ``(R+ - R-) / (R+ + R-)`` over the
    average ranks of the non-zero ``|d|``; NaN when every difference is zero."""
    from scipy.stats import rankdata

    d = np.asarray([x for x in d if not math.isnan(x)], dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return math.nan
    ranks = rankdata(np.abs(d))
    rp, rm = ranks[d > 0].sum(), ranks[d < 0].sum()
    return float((rp - rm) / (rp + rm))


def cohens_dz(d: Sequence[float]) -> float:
    """Cohen's d_z of paired differences: ``mean(d) / SD(d)`` (``ddof=1``); NaN for fewer than two
    differences or a zero SD."""
    d = np.asarray([x for x in d if not math.isnan(x)], dtype=float)
    if d.size < 2:
        return math.nan
    sd = float(d.std(ddof=1))
    return float(d.mean() / sd) if sd > 0 else math.nan


def paired_stats(off: Sequence[float], on: Sequence[float]) -> dict:
    """Statistics of the pairs ``(off[i], on[i])`` without a NaN: see the module docstring."""
    from scipy.stats import wilcoxon

    pairs = [(a, b) for a, b in zip(off, on) if not (math.isnan(a) or math.isnan(b))]
    n = len(pairs)
    out = {"n": n, "off_mean": math.nan, "off_sd": math.nan, "on_mean": math.nan, "on_sd": math.nan,
           "diff_mean": math.nan, "diff_sd": math.nan, "change_pct": math.nan, "wilcoxon_w": math.nan,
           "p_value": math.nan, "rank_biserial": math.nan, "cohens_dz": math.nan, "note": ""}
    if n == 0:
        out["note"] = "no pairs"
        return out
    a = np.array([p[0] for p in pairs], dtype=float)
    b = np.array([p[1] for p in pairs], dtype=float)
    d = b - a
    sd = lambda x: float(x.std(ddof=1)) if x.size > 1 else math.nan  # noqa: E731
    rel = [di / ai for di, ai in zip(d, a) if ai != 0]
    out.update(off_mean=float(a.mean()), off_sd=sd(a), on_mean=float(b.mean()), on_sd=sd(b), diff_mean=float(d.mean()),
               diff_sd=sd(d), change_pct=100.0 * float(np.mean(rel)) if rel else math.nan,
               rank_biserial=rank_biserial(d), cohens_dz=cohens_dz(d))
    nz = int((d != 0).sum())
    if nz == 0:
        out.update(wilcoxon_w=0.0, p_value=1.0, note="all differences zero")
    else:
        res = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
        out.update(wilcoxon_w=float(res.statistic), p_value=float(res.pvalue))
        if nz < n:
            out["note"] = f"{n - nz} zero difference{'s' if n - nz > 1 else ''} dropped"
    return out


# ---------------------------------------------------------------------------------------------
# the report


def study_report(runs: Sequence[dict], kind: str | None = None) -> dict:
    """The study's numbers: kind, participants, per-metric paired statistics, per-participant rows."""
    kind = kind or study_kind(runs)
    if kind not in THESIS:
        raise ValueError(f"unknown study kind {kind!r}; expected one of {sorted(THESIS)}")
    pairs, missing = pair_participants(runs)
    if not pairs:
        raise ValueError("no participant has runs in both conditions (assisted and unassisted)")
    metrics = {}
    for key, *_ in METRICS:
        metrics[key] = paired_stats([p[f"{key}_off"] for p in pairs], [p[f"{key}_on"] for p in pairs])
    sites = sorted({r["site"] for r in runs})
    return {"kind": kind, "section": THESIS[kind]["section"], "participants": len(pairs), "missing": missing,
            "runs": len(runs), "sites": sites, "interfaces": sorted({r["interface"] for r in runs}),
            "models": sorted({str(r["model"]) for r in runs if r.get("model")}),
            "courses": sorted({str(r["course"]) for r in runs if r.get("course")}),
            "completed": {"off": float(np.mean([p["completed_off"] for p in pairs])),
                          "on": float(np.mean([p["completed_on"] for p in pairs]))},
            "metrics": metrics, "pairs": pairs}


def _ms(m: float, s: float, digits: int) -> str:
    if m is None or (isinstance(m, float) and math.isnan(m)):
        return "-"
    return f"{m:.{digits}f}" + ("" if s is None or math.isnan(s) else f" ({s:.{digits}f})")


def _num(x: float, digits: int = 3) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.{digits}f}"


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:+.1f} %"


def _p(p: float) -> str:
    if math.isnan(p):
        return "-"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def markdown(rep: dict, header: str | None = None) -> str:
    th = THESIS[rep["kind"]]
    lines = [f"# {rep['section']} study: assisted against unassisted", ""]
    if header:
        lines += [header, ""]
    lines += [f"{rep['participants']} participants with both conditions ({rep['runs']} runs; site {', '.join(rep['sites'])}; "
              f"input {', '.join(rep['interfaces'])}; course {', '.join(rep['courses']) or '-'}; "
              f"model {', '.join(Path(m).parent.name or m for m in rep['models']) or '-'})."
              + (f" Left out (one condition only): participants {rep['missing']}." if rep["missing"] else ""),
              f"Completed runs: {100 * rep['completed']['off']:.0f} % unassisted, {100 * rep['completed']['on']:.0f} % assisted.",
              "", "Mean (SD) over participants; difference = assisted - unassisted, per participant; change = its mean "
              "in % of the unassisted value; Wilcoxon signed-rank (two-sided, zeros dropped); r = matched-pairs "
              "rank-biserial correlation; d_z = mean / SD of the differences; thesis = the real-chair study.", "",
              "| metric | unassisted | assisted | thesis unassisted | thesis assisted | difference | change | Wilcoxon W | p | r | d_z | n |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, label, _, dg in METRICS:
        m = rep["metrics"][key]
        t_off, t_on = th.get(key, ((None, None), (None, None)))
        lines.append(f"| {label} | {_ms(m['off_mean'], m['off_sd'], dg)} | {_ms(m['on_mean'], m['on_sd'], dg)} | "
                     f"{_ms(t_off[0], t_off[1], dg)} | {_ms(t_on[0], t_on[1], dg)} | {_ms(m['diff_mean'], m['diff_sd'], dg)} | "
                     f"{_pct(m['change_pct'])} | {_num(m['wilcoxon_w'], 1)} | "
                     f"{_p(m['p_value'])} | {_num(m['rank_biserial'], 2)} | {_num(m['cohens_dz'], 2)} | {m['n']} |")
    notes = [f"{label}: {rep['metrics'][key]['note']}" for key, label, *_ in METRICS if rep["metrics"][key]["note"]]
    if notes:
        lines += ["", "Notes: " + "; ".join(notes) + "."]
    lines += ["", "Per participant (unassisted / assisted):", "",
              "| participant | order | collisions | completion time s | change % | clearance cm | agreeability | progress |",
              "|---|---|---|---|---|---|---|---|"]
    for p in rep["pairs"]:
        ch = ((p["time_s_on"] - p["time_s_off"]) / p["time_s_off"] * 100
              if not (math.isnan(p["time_s_on"]) or math.isnan(p["time_s_off"])) and p["time_s_off"] else math.nan)
        lines.append(f"| {p['participant']} | {p['order']} | {p['collisions_off']:.0f} / {p['collisions_on']:.0f} | "
                     f"{_num(p['time_s_off'], 1)} / {_num(p['time_s_on'], 1)} | {_num(ch, 1)} | "
                     f"{p['clearance_cm_off']:.1f} / {p['clearance_cm_on']:.1f} | {p['agreeability_off']:.2f} / "
                     f"{p['agreeability_on']:.2f} | {p['progress_off']:.2f} / {p['progress_on']:.2f} |")
    lines += ["", "Order: A = assisted, B = unassisted, in the order driven (wcrl.deploy.trial.assistance_order)."]
    return "\n".join(lines) + "\n"


def _plot(rep: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = rep["pairs"]
    x = np.arange(len(pairs))
    labels = [str(p["participant"]) for p in pairs]
    timed = any(not (math.isnan(p["time_s_off"]) or math.isnan(p["time_s_on"])) for p in pairs)
    mid = ("time_s", "completion time s") if timed else ("progress", "progress (subgoals reached)")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, (key, title) in zip(axes, [("collisions", "collisions per run"), mid, ("clearance_cm", "clearance cm")]):
        ax.bar(x - 0.2, [p[f"{key}_off"] for p in pairs], 0.4, label="unassisted", color="#999999")
        ax.bar(x + 0.2, [p[f"{key}_on"] for p in pairs], 0.4, label="assisted", color="#1f5fbf")
        ax.set_xticks(x, labels)
        ax.set_xlabel("participant")
        ax.set_title(title)
    axes[0].legend()
    fig.suptitle(f"{rep['section']}: {rep['participants']} participants")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(rep: dict, out: str | Path, header: str | None = None) -> Path:
    """``study.md``, ``study.json``, ``study_participants.csv`` and ``study.png`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.md").write_text(markdown(rep, header))
    clean = json.loads(json.dumps(rep, default=float))
    (out / "study.json").write_text(json.dumps(clean, indent=2, allow_nan=True))
    cols = list(rep["pairs"][0])
    with open(out / "study_participants.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rep["pairs"])
    _plot(rep, out / "study.png")
    return out / "study.md"


# ---------------------------------------------------------------------------------------------
# a simulated cohort


def simulate_cohort(runs_dir: str | Path, *, study: str = "head", user: str | None = None, participants: int = 13,
                    assist: str | None = None, world: str | None = None, scenario: str | None = None,
                    runs: int | None = None, max_time_s: float | None = None, seed: int = 0, start_jitter: float = 0.1,
                    yaw_jitter_deg: float = 5.0) -> dict:
    """Run the study's protocol with simulated participants and record every run (trial format).

    Participant ``p`` is a simulated user (``user``: a ``conf/user`` name; default ``head_control``
    for the head study, ``laggy`` for the joystick one) with its own seed ``derive_seed(seed, p)``:
    its start (``start_jitter`` m, ``yaw_jitter_deg``) and its random streams (the autonomous user's
    sampling, the noise) are the same in both of its runs (common random numbers: the runs differ
    by the assistance only). The runs follow :func:`wcrl.deploy.trial.assistance_order`; the
    assistance is the study's model (``assist``), executed deterministically as in
    :mod:`wcrl.evaluate_shared`, the unassisted runs execute the user's command on the same env. A
    run ends at the finish or after ``max_time_s`` (default the study's); a collision does not end
    it. Returns the cohort's description (also written to ``runs_dir/cohort.json``).
    """
    import time

    from wcrl.config import compose
    from wcrl.deploy.trial import assistance_order, record_sim_run
    from wcrl.envs.shared_control import derive_seed
    from wcrl.evaluate_shared import build
    from wcrl.interfaces.assisted import policy_assist, resolve_assist
    from wcrl.interfaces.teleop import run_teleop
    from wcrl.sim.world import load_world

    st = compose("teleop", [f"study={study}"]).study
    user = user or ("head_control" if st.interface == "head" else "laggy")
    world = world or str(st.world)
    scenario = scenario or (str(st.scenario) if st.scenario else load_world(world).scenarios[0].name)
    runs = int(runs or st.runs)
    max_time_s = float(max_time_s or st.max_time_s)
    ckpt = resolve_assist(assist or st.assist)
    if ckpt in ("none", "dlaff_sonar", "dlaff_lidar"):
        raise ValueError(f"a study needs a learned assistive model, got {ckpt!r}")
    if participants < 1:
        raise ValueError(f"participants must be >= 1, got {participants}")
    cfg = compose("evaluate_shared", [f"assist={ckpt}", f"world={world}", f"eval.scenario={scenario}",
                                      f"eval.start_jitter={start_jitter}", f"eval.yaw_jitter_deg={yaw_jitter_deg}"])
    env, policy, name = build(cfg, user, None, int(seed))
    out = Path(runs_dir)
    t0 = time.perf_counter()
    steps_total = 0
    try:
        base = env.base_env
        dt = base.sim.physics.control_period
        v_max, w_max = float(base.sim.robot.max_linear_speed), float(base.sim.robot.max_angular_speed)
        assist_fn = policy_assist(policy)
        max_steps = int(round(max_time_s / dt))
        for p in range(1, participants + 1):
            s_p = derive_seed(int(seed), p) % (2 ** 31)
            for k, on in enumerate(assistance_order(p, runs)):
                env.set_seed(s_p)
                row, steps = run_teleop(env, scenario, None, assist=assist_fn if on else None, max_steps=max_steps,
                                        continue_after_collision=True)
                steps_total += len(steps)
                record_sim_run(out, p, k, on, row, steps, v_max=v_max, w_max=w_max, course=scenario, site=f"sim:{world}",
                               extra={"study": str(st.name), "interface": f"simulated {user}", "participant_kind": "simulated",
                                      "user": user, "seed": s_p, "model": ckpt, "algo": name})
    finally:
        env.close()
    info = {"study": str(st.name), "user": user, "participants": participants, "runs_per_participant": runs,
            "world": world, "scenario": scenario, "max_time_s": max_time_s, "model": ckpt, "algo": name, "seed": int(seed),
            "start_jitter_m": start_jitter, "yaw_jitter_deg": yaw_jitter_deg, "steps": steps_total,
            "wall_s": round(time.perf_counter() - t0, 1)}
    (out / "cohort.json").write_text(json.dumps(info, indent=2))
    return info


def _cohort_header(folder: Path) -> str | None:
    f = _runs_folder(folder) / "cohort.json"
    if not f.is_file():
        return None
    c = json.loads(f.read_text())
    model = Path(c["model"]).parent.name or c["model"]
    text = (f"A simulated cohort, not people: N = {c['participants']} simulated `{c['user']}` users (seeds derived from "
            f"{c['seed']}, one per participant, the same in both of its runs), {c['runs_per_participant']} runs each on "
            f"{c['world']}/{c['scenario']}, each run at most {c['max_time_s']:g} s of simulated time (a collision does "
            f"not end a run), assisted by `{model}` ({c['algo']}, deterministic); {c['steps']} control steps in all, "
            f"{c['wall_s']:g} s of wall time.")
    if c.get("command"):
        text += f"\n\nMade by `{c['command']}`."
    return text


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wcrl.study", description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default=None, help="a trial folder (holding runs/pNNN_runK.json) or its runs/ folder")
    ap.add_argument("--out", default=None, help="where the report goes (default: the trial folder)")
    ap.add_argument("--kind", choices=sorted(THESIS), default=None, help="joystick (Sec. 4.6.3) or head (Sec. 5.5); "
                                                                        "default: from the runs")
    ap.add_argument("--simulate", action="store_true", help="first run a simulated cohort into --runs-dir")
    ap.add_argument("--study", default="head", help="--simulate: the protocol, conf/study/<name>.yaml (joystick, head)")
    ap.add_argument("--user", default=None, help="--simulate: the simulated user (conf/user; default by study)")
    ap.add_argument("--participants", type=int, default=13)
    ap.add_argument("--assist", default=None, help="--simulate: the assistive model (default: the study's)")
    ap.add_argument("--world", default=None)
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--max-time-s", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs-dir", default=None, help="--simulate: the trial folder to write (default outputs/study/sim_<study>)")
    args = ap.parse_args(argv)
    try:
        if args.simulate:
            runs = Path(args.runs_dir or args.runs or f"outputs/study/sim_{args.study}")
            if (runs / "runs").is_dir() and any((runs / "runs").glob("*.json")):
                raise ValueError(f"{runs}/runs already holds runs: give a fresh --runs-dir")
            info = simulate_cohort(runs, study=args.study, user=args.user, participants=args.participants, assist=args.assist,
                                   world=args.world, scenario=args.scenario, max_time_s=args.max_time_s, seed=args.seed)
            info["command"] = "python -m wcrl.study " + " ".join(argv if argv is not None else sys.argv[1:])
            (runs / "cohort.json").write_text(json.dumps(info, indent=2))
            print(json.dumps(info), flush=True)
        elif args.runs is None:
            ap.error("give --runs <trial folder> (or --simulate)")
        else:
            runs = Path(args.runs)
        recs = load_study(runs)
        rep = study_report(recs, args.kind)
        path = write_report(rep, Path(args.out) if args.out else _runs_folder(runs), _cohort_header(runs))
    except (ValueError, FileNotFoundError) as exc:
        print(f"wcrl study: {exc}", file=sys.stderr)
        return 2
    print(path.read_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
