"""The empty-hall goal-reaching check: does a policy drive to a goal, or only along the WST track?

    python -m wcrl.reproduce hall [--checkpoint P] [--episodes 20] [--out docs/results]
    python -m wcrl.reproduce hall --from multirun/train/sac/<date>

``wcrl/worlds/empty_hall.yaml``: a walled 14 x 14 m hall with nothing in it, the chair at its centre
facing east; 8 scenarios ``bearing_000`` ... ``bearing_315``, each one subgoal 4 m away at that
bearing from the start heading. ``--episodes`` episodes per bearing, started with the tables' start
jitter (``conf/evaluate.yaml``: 0.1 m / 5 deg). Writes ``<out>/hall.md`` (success per bearing and
overall, each with its 95 % Wilson score interval; the target is >= 90 % overall) and the evaluation
folder ``<out>/hall/``. With ``--from``, every run under the folder is evaluated, the row shown per
variant is the seed chosen on ``wst_train`` (:mod:`wcrl.reproduce.runs`), with the spread of the
overall hall success over the seeds.
"""
from __future__ import annotations

from pathlib import Path

from .chapter3 import _evaluate, _seed_label, _slug, _write
from .common import ROOT, crash_count, load_manifest, repo_relative
from .stats import frac_ci, pct, pct_spread, rate_ci

WORLD = "empty_hall"
TARGET = 0.90


def _shown(path) -> str:
    return repo_relative(path) or str(path)


def overall(summary: list[dict]) -> tuple[int, int]:
    """(successful episodes, episodes) over all bearings."""
    k = sum(round(float(r["full_success"]) * int(r["episodes"])) for r in summary)
    return int(k), int(sum(int(r["episodes"]) for r in summary))


def hall_table(summary: list[dict], target: float = TARGET) -> str:
    """Success per bearing and overall (95 % Wilson intervals), and whether the overall success meets ``target``."""
    lines = ["| bearing | success [95 % CI] | collisions per episode [95 % CI] | time s (successful) | episodes |",
             "|---|---|---|---|---|"]
    crashes, n_all = 0, 0
    for r in summary:
        n = int(r["episodes"])
        c = crash_count(r)
        crashes += c or 0
        n_all += n
        deg = r["scenario"].removeprefix("bearing_")
        t = r["time_s"]
        lines.append(f"| {deg} deg | {rate_ci(round(float(r['full_success']) * n), n)} | "
                     f"{frac_ci(c, n) if c is not None else '-'} | {'-' if t != t else f'{t:.1f}'} | {n} |")
    k, n = overall(summary)
    lines.append(f"| **overall** | **{rate_ci(k, n)}** | {frac_ci(crashes, n_all) if n_all else '-'} | | {n} |")
    verdict = "meets" if n and k / n >= target else "misses"
    return "\n".join(lines) + f"\n\nOverall success {pct(k / n if n else None)}: {verdict} the >= {100 * target:.0f} % target.\n"


def _note(episodes: int, seed: int, max_steps: int | None = None) -> str:
    from ..evaluate import eval_task_overrides

    j = eval_task_overrides()  # conf/evaluate.yaml's start jitter, as the tables start their episodes
    return (f"Empty hall (wcrl/worlds/empty_hall.yaml): one goal 4 m from the centre at each of 8 bearings from the start "
            f"heading (0 = straight ahead, 90 = left), {episodes} episodes per bearing, start jitter as the tables' "
            f"({j['eval_start_jitter']:g} m / {j['eval_yaw_jitter_deg']:g} deg), "
            f"{f'at most {max_steps} steps, ' if max_steps else ''}seed {seed}. Success = the goal reached "
            "without a collision; 95 % Wilson score intervals over the episodes in square brackets.")


def run_hall(args) -> str:
    if args.from_:
        return run_hall_from(args)
    ckpt = args.checkpoint or str(ROOT / load_manifest(ROOT / "policies" / "manifest.yaml")["baseline"])
    out = Path(args.out)
    summary = _evaluate(ckpt, WORLD, args, False, out / "hall")
    text = f"{_note(args.episodes, args.seed, args.max_steps)} Checkpoint `{_shown(ckpt)}`.\n\n" + hall_table(summary)
    _write(text, out / "hall.md")
    print(text)
    return text


def run_hall_from(args) -> str:
    from .chapter3 import _from_note, evaluate_runs, recipe_groups
    from .runs import choose

    groups, skipped = recipe_groups(args)
    out = Path(args.out)
    sections, spread = [], ["| variant | seeds | chosen (by wst_train) | hall success, mean ± std over seeds |", "|---|---|---|---|"]
    for variant, runs in groups.items():
        evals = evaluate_runs(runs, ["wst_train", WORLD], args, out / "hall" / "runs" / _slug(variant))
        name = choose({n: e["wst_train"] for n, e in evals.items()})
        run = next(r for r in runs if r.name == name)
        sections.append(f"### {variant}: {_seed_label(run)}, chosen of {len(runs)}\n\n" + hall_table(evals[name][WORLD]))
        rates = [k / n if n else float("nan") for k, n in (overall(evals[r.name][WORLD]) for r in runs)]
        per = ", ".join(pct(v, 0).replace(" %", "") for v in rates)
        spread.append(f"| {variant} | {len(runs)} | {_seed_label(run)} | {pct_spread(rates)}; per seed: {per} |")
    text = (f"{_note(args.episodes, args.seed, args.max_steps)} {_from_note(args.from_, skipped)}\n\n" + "\n".join(sections)
            + "\n### Spread over seeds\n\n" + "\n".join(spread) + "\n")
    _write(text, out / "hall.md")
    print(text)
    return text
