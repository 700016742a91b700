"""Thesis reference numbers (docs/thesis_notes.md §3) and the tables of Chapter 3 built from evaluations.

Used by ``scripts/table3_4.py`` and ``scripts/table3_5.py``; every wcrl number in a generated
table comes from :func:`wcrl.evaluate.evaluate` runs made by those scripts.
"""
from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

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


def fmt(v, pct=False, digits=2) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return "-"
    if pct:
        return f"{100 * v:.1f}%"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def eval_config(checkpoint: str, world: str, episodes: int, safety: bool, seed: int = 0, max_steps=None):
    from .config import compose

    overrides = [f"world={world}", f"checkpoint={checkpoint}", f"eval.episodes={episodes}", f"eval.safety={str(safety).lower()}",
                 f"seed={seed}"]
    if max_steps:
        overrides.append(f"eval.max_steps={max_steps}")
    return compose("evaluate", overrides)


def table_3_4(results: dict, out: Path) -> str:
    """``results[(world, variant)]`` = the ``summary`` list of an evaluate run."""
    lines = ["| Scenario | Method | train: success (thesis) | train: collisions (thesis) | train: time s (thesis) "
             "| unseen: success (thesis) | unseen: collisions (thesis) | unseen: time s (thesis) |",
             "|---|---|---|---|---|---|---|---|"]
    for sc in ("sc1", "sc2"):
        for variant in ("RL", "RL(safe)", "DWA", "TEB"):
            cells = [sc.replace("sc", "Sc."), variant]
            for world in ("wst_train", "wst_unseen"):
                name = sc if world == "wst_train" else UNSEEN_NAMES[sc]
                rows = {r["scenario"]: r for r in results.get((world, variant), [])}
                r = rows.get(name)
                ref = TABLE_3_4[(sc, variant)][world]
                if variant in NOT_IMPLEMENTED:
                    cells += [f"{NOT_IMPLEMENTED[variant]} ({fmt(ref[0], True)})", f"- ({fmt(ref[1])})",
                              f"- ({fmt(ref[2], digits=1)})"]
                elif r is None:
                    cells += ["not run"] * 3
                else:
                    cells += [f"{fmt(r['full_success'], True)} ({fmt(ref[0], True)})",
                              f"{fmt(r['collisions_per_episode'])} ({fmt(ref[1])})",
                              f"{fmt(r['time_s'], digits=1)} ({fmt(ref[2], digits=1)})"]
            lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


def table_3_5(results: dict, out: Path) -> str:
    """``results[variant]`` = the ``summary`` list of an evaluate run on wst_train."""
    lines = ["| Scenario | Model | full success (thesis) | goal success (thesis) | collisions (thesis) | steps (thesis) | reward (thesis) |",
             "|---|---|---|---|---|---|---|"]
    for sc in ("sc1", "sc2"):
        for variant in ("baseline", "+2 past", "no IMU", "LiDAR", "DQN"):
            ref = TABLE_3_5[(sc, variant)]
            rows = {r["scenario"]: r for r in results.get(variant, [])}
            r = rows.get(sc)
            if r is None:
                got = ["not run"] * 5
            else:
                got = [fmt(r["full_success"], True), fmt(r["goal_success"], True), fmt(r["collisions_per_episode"]),
                       fmt(r["steps"], digits=0), fmt(r["reward"], digits=1)]
            refs = [fmt(ref[0], True), fmt(ref[1], True), fmt(ref[2]), fmt(ref[3]), fmt(ref[4])]
            lines.append("| " + " | ".join([sc.replace("sc", "Sc."), variant] + [f"{g} ({t})" for g, t in zip(got, refs)]) + " |")
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


def load_manifest(path: str | Path) -> dict:
    """``policies/manifest.yaml``: variant name -> checkpoint path (relative to the repo root)."""
    return OmegaConf.to_container(OmegaConf.load(path), resolve=True)
