"""Regenerate the thesis's tables: ``python -m wcrl.reproduce <table> [options]``.

    python -m wcrl.reproduce table3_4 [--checkpoint P] [--episodes 100] [--from-shipped | --dwa-from-shipped]
    python -m wcrl.reproduce table3_5 [--episodes 100] [--only baseline lidar] [--from-shipped]
    python -m wcrl.reproduce table3_4|table3_5|hall --from multirun/train/sac/<date>   # every seed, one chosen
    python -m wcrl.reproduce hall [--checkpoint P] [--episodes 20]          # empty-hall goal reaching
    python -m wcrl.reproduce table4 [--episodes 100] [--only table4_1,fig4_7]   # Tables 4.1-4.3, Fig. 4.7 (policies/ch4_u4650k)
    python -m wcrl.reproduce table4 --only fig4_7 --from multirun/train/uc_sac/<date> [--shipped-fallback]
    python -m wcrl.reproduce table4 --from manifest                          # the policies/manifest.yaml checkpoints
    python -m wcrl.reproduce fig4_3 [--episodes 20]                          # Fig. 4.3 noise sweep
    python -m wcrl.reproduce table5_5 [--episodes 10]                        # Sec. 5.5 head control, simulated
    python -m wcrl.reproduce all [--episodes N] [--from-shipped]             # every one of them
    python -m wcrl.reproduce study --runs <folder> [--kind joystick|head]   # Sec. 4.6.3 / 5.5 from recorded runs
    python -m wcrl.reproduce select --run outputs/train/<run> [--episodes 10]  # the checkpoint to ship (wst_train only)
    python -m wcrl.reproduce risk_scale [--steps 3000]                       # the Eq. 4.10-4.11 risk per world, unassisted
    python -m wcrl.reproduce risk_calibration [--steps 16000]                # how well each risk setting foresees a crash
    python -m wcrl.reproduce braking --checkpoint P [--user twitchy]         # where an assistive model stops its user
    python -m wcrl.reproduce training_starts [--starts 20]                   # Sec. 3.5.1 starts the scripted driver recovers from
    python -m wcrl.reproduce curves --runs outputs/train/a outputs/train/b  # in-training eval curves side by side
    python -m wcrl.reproduce coverage [--worlds procedural wst_train] [--set k=v]  # training starts that see open space
    python -m wcrl.reproduce value_map --checkpoint P --scenario sc2_from4 --region X0 X1 Y0 Y1  # the critic over poses
    python -m wcrl.reproduce approach --checkpoint P --scenario sc2 --subgoal 4 --arcs -0.4 0 0.6  # a segment from path poses

Outputs (``--out`` changes the folder): ``docs/results/table3_4.md``, ``table3_5.md``, ``hall.md``
(with the evaluation folders ``table3_4/``, ``table3_5/``, ``hall/``), ``docs/results/ch4/``
(``user4650k/``, the current user: ``table4_*.md``, ``fig4_7*.md|png``, ``fig4_3.md|png``, the cached cells of
the committed runs and the sweep's levels; ``risk_scale.md|json``) and ``docs/results/ch5/table5_5.md``. Rates
carry their 95 % Wilson score interval
(:mod:`wcrl.reproduce.stats`); ``--from`` is described in :mod:`wcrl.reproduce.runs` (Chapter 4:
:mod:`wcrl.reproduce.chapter4`).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from .common import RESULTS

#: Chapter 4's committed assistive runs (the default ``table4 --from``) and where their tables go, below ``--out``'s ch4/
CH4_RUNS = "policies/ch4_u4650k"
CH4_OUT = "user4650k"

TABLE_NAMES = ("table3_4", "table3_5", "hall", "table4", "fig4_3", "table5_5")


def _ch3_common(p: argparse.ArgumentParser, episodes: int, out: Path) -> None:
    p.add_argument("--episodes", type=int, default=episodes, help=f"episodes per scenario (default {episodes})")
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit (default: the world's max_steps)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(out), help=f"output folder (default {out})")
    p.add_argument("--num-envs", type=int, default=None,
                   help="chairs run side by side per evaluation (a batched env, seeded per chair; default: one)")
    p.add_argument("--from", dest="from_", default=None, metavar="DIR",
                   help="a folder of training runs (python -m wcrl.train -m ... writes multirun/train/<algo>/<date>/) or one "
                        "run dir: every seed of every variant is evaluated, the seed chosen on wst_train is shown")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m wcrl.reproduce", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="table", required=True, metavar="<table>")

    p = sub.add_parser("table3_4", help="Table 3.4: RL, RL(safe), DWA on the training and the unseen env")
    _ch3_common(p, 100, RESULTS)
    p.add_argument("--checkpoint", default=None, help="default: the 'baseline' entry of policies/manifest.yaml")
    p.add_argument("--planner-episodes", type=int, default=5, help="DWA episodes per scenario (deterministic but for the start jitter)")
    p.add_argument("--from-shipped", action="store_true",
                   help="RL rows from the evaluations ship_policy.py stored beside the checkpoint, RL(safe) rows from an "
                        "earlier run's folders under --out, DWA rows from docs/results/planners: nothing is run")
    p.add_argument("--dwa-from-shipped", action="store_true", help="only the DWA rows from docs/results/planners (the RL rows are run)")
    p.add_argument("--rl-from-shipped", action="store_true",
                   help="the RL rows from the evaluation ship_policy.py stored beside the checkpoint (RL(safe) is run)")

    p = sub.add_parser("table3_5", help="Table 3.5: the ablations on the training env")
    _ch3_common(p, 100, RESULTS)
    p.add_argument("--only", nargs="*", default=None, help="variants: baseline history2 no_imu lidar dqn")
    p.add_argument("--from-shipped", action="store_true",
                   help="the evaluations ship_policy.py stored beside each checkpoint (eval_wst_train/) instead of re-running")

    p = sub.add_parser("hall", help="empty-hall goal reaching: 8 bearings, 4 m")
    _ch3_common(p, 20, RESULTS)
    p.add_argument("--checkpoint", default=None, help="default: the 'baseline' entry of policies/manifest.yaml")

    p = sub.add_parser("table4", help="Tables 4.1-4.3 and Fig. 4.7 (shared control)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RESULTS / "ch4" / CH4_OUT))
    p.add_argument("--only", default=None, help="comma-separated: table4_1,table4_2,table4_3,fig4_7,fig4_7_imminent,fig4_7_literal (default: all)")
    p.add_argument("--force", action="store_true", help="rerun cached cells")
    p.add_argument("--variants", default=None, help="comma-separated: evaluate only these variants' cells, write no table")
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit (default: the world's max_steps)")
    p.add_argument("--from", dest="from_", default=CH4_RUNS, metavar="DIR",
                   help="a folder of assistive training runs (python -m wcrl.train -m +experiment=assist ... writes "
                        "multirun/train/<algo>/<date>/) or one run dir: every seed of every variant is evaluated, the "
                        f"rates pooled over the seeds with their spread (default: the committed runs, {CH4_RUNS}); "
                        "'manifest': the policies/manifest.yaml checkpoints, one per variant")
    p.add_argument("--users", default=None,
                   help="with --from: evaluate only these users' cells of the runs, comma-separated, e.g. laggy or optimal,shaky (default: all four; the "
                        "others show 'not run' unless cached)")
    p.add_argument("--shipped-fallback", action="store_true",
                   help="with a --from folder: a variant the folder lacks is evaluated from its policies/manifest.yaml checkpoint "
                        "(default: its rows are marked missing)")

    p = sub.add_parser("fig4_3", help="Fig. 4.3: the noise sweep, unassisted")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RESULTS / "ch4" / CH4_OUT))
    p.add_argument("--force", action="store_true", help="rerun cached levels")

    p = sub.add_parser("table5_5", help="Sec. 5.5: head control with and without assistance, simulated")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--assist", default="uc_sac_laggy_dr")
    p.add_argument("--out", default=str(RESULTS / "ch5"))

    from .braking import add_parser as _add_braking
    from .coverage import add_parser as _add_coverage
    from .curves import add_parser as _add_curves
    from .risk_calibration import add_parser as _add_risk_calibration
    from .risk_scale import add_parser as _add_risk_scale
    from .select import add_parser as _add_select
    from .training_starts import add_parser as _add_training_starts
    from .value_map import add_parser as _add_value_map
    from .approach import add_parser as _add_approach
    _add_select(sub)
    _add_risk_scale(sub)
    _add_risk_calibration(sub)
    _add_braking(sub)
    _add_training_starts(sub)
    _add_curves(sub)
    _add_coverage(sub)
    _add_value_map(sub)
    _add_approach(sub)
    p = sub.add_parser("study", help="Sec. 4.6.3 / 5.5 study tables from recorded runs (wcrl.study: --runs DIR ...)",
                       add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)

    p = sub.add_parser("all", help="every table above, each with its defaults unless given here")
    p.add_argument("--episodes", type=int, default=None, help="for every table (default: each table's own)")
    p.add_argument("--max-steps", type=int, default=None, help="Chapter 3 tables and the hall")
    p.add_argument("--num-envs", type=int, default=None, help="Chapter 4 and 5 tables")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--out", default=str(RESULTS), help="Chapter 3 and the hall here, Chapter 4 in <out>/ch4, 5 in <out>/ch5")
    p.add_argument("--from-shipped", action="store_true", help="table3_4 and table3_5 from the stored evaluations")
    p.add_argument("--force", action="store_true", help="rerun the cached Chapter 4 cells and sweep levels")
    p.add_argument("--skip", nargs="*", default=[], choices=TABLE_NAMES, help="tables not to run")
    return ap


def all_argvs(args) -> list[list[str]]:
    """The command line of each table that ``all`` runs."""
    out = Path(args.out)
    argvs = []
    for t in TABLE_NAMES:
        if t in args.skip:
            continue
        a = [t]
        if args.episodes is not None:
            a += ["--episodes", str(args.episodes)]
        if args.seed is not None:
            a += ["--seed", str(args.seed)]
        if t in ("table3_4", "table3_5", "hall"):
            a += ["--out", str(out)]
            if args.max_steps:
                a += ["--max-steps", str(args.max_steps)]
            if args.from_shipped and t != "hall":
                a.append("--from-shipped")
        else:
            a += ["--out", str(out / "ch5" if t == "table5_5" else out / "ch4" / CH4_OUT)]
            if args.num_envs is not None:
                a += ["--num-envs", str(args.num_envs)]
            if args.force and t != "table5_5":
                a.append("--force")
        argvs.append(a)
    return argvs


def main(argv: list[str] | None = None):
    """Run one table (or ``all``); returns what the table's runner returns (its text, or for
    ``table4`` / ``fig4_3`` / ``all`` a dict)."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["study"]:  # its own options (wcrl.study)
        from ..study import main as run_study
        return run_study(argv[1:])
    ap = parser()
    args = ap.parse_args(argv)
    if args.table == "table4" and args.from_ == CH4_RUNS and not Path(CH4_RUNS).is_dir():
        from .common import ROOT
        args.from_ = str(ROOT / CH4_RUNS)  # the default, from any working directory
    if args.table == "table4" and args.from_ == "manifest":
        args.from_ = None
        if args.shipped_fallback:
            ap.error("--shipped-fallback goes with a --from folder, not --from manifest")
    if getattr(args, "from_", None):
        clash = [o for o, on in (("--checkpoint", getattr(args, "checkpoint", None)),
                                 ("--from-shipped", getattr(args, "from_shipped", False))) if on]
        if clash:
            ap.error(f"--from evaluates the runs it finds: it does not go with {', '.join(clash)}")
    elif getattr(args, "shipped_fallback", False):
        ap.error("--shipped-fallback goes with --from")
    if args.table == "table3_4":
        from .chapter3 import run_table3_4
        return run_table3_4(args)
    if args.table == "table3_5":
        from .chapter3 import run_table3_5
        return run_table3_5(args)
    if args.table == "hall":
        from .hall import run_hall
        return run_hall(args)
    if args.table == "table4":
        from .chapter4 import TABLES, run_table4
        if args.only is None:
            args.only = ",".join(TABLES)
        return run_table4(args)
    if args.table == "fig4_3":
        from .chapter4 import run_fig4_3
        return run_fig4_3(args)
    if args.table == "table5_5":
        from .chapter5 import run_table5_5
        return run_table5_5(args)
    if args.table == "select":
        from .select import main as run_select
        return run_select(args)
    if args.table == "risk_scale":
        from .risk_scale import run_risk_scale
        return run_risk_scale(args)
    if args.table == "risk_calibration":
        from .risk_calibration import run_risk_calibration
        return run_risk_calibration(args)
    if args.table == "braking":
        from .braking import run_braking
        return run_braking(args)
    if args.table == "training_starts":
        from .training_starts import run_training_starts
        return run_training_starts(args)
    if args.table == "curves":
        from .curves import run_curves
        return run_curves(args)
    if args.table == "coverage":
        from .coverage import run_coverage
        return run_coverage(args)
    if args.table == "value_map":
        from .value_map import run_value_map
        return run_value_map(args)
    if args.table == "approach":
        from .approach import run_approach
        return run_approach(args)
    return {a[0]: main(a) for a in all_argvs(args)}


if __name__ == "__main__":
    from ..cli import one_line_errors

    with one_line_errors():
        main()
