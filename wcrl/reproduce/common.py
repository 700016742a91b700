"""What every table of :mod:`wcrl.reproduce` shares: the repository paths, the policy manifest,
the evaluation config of a table run and the episode counts behind a summary's rates."""
from __future__ import annotations

import csv
from pathlib import Path

from omegaconf import OmegaConf

from .stats import count

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = ROOT / "policies" / "manifest.yaml"
RESULTS = ROOT / "docs" / "results"


def repo_relative(path: str | Path) -> str | None:
    """``path`` (resolved) relative to the repository root, as a POSIX string; None when it lies outside."""
    p = Path(path).resolve()
    return p.relative_to(ROOT).as_posix() if p.is_relative_to(ROOT) and p != ROOT else None


def load_manifest(path: str | Path = MANIFEST) -> dict:
    """``policies/manifest.yaml``: variant name -> checkpoint path (relative to the repo root)."""
    return OmegaConf.to_container(OmegaConf.load(path), resolve=True)


def manifest_checkpoint(key: str, manifest: dict | None = None) -> str:
    """The absolute path of the manifest entry ``key`` (a clear error when there is none)."""
    manifest = load_manifest() if manifest is None else manifest
    if key not in manifest:
        raise ValueError(f"policies/manifest.yaml has no entry {key!r}; entries: {sorted(manifest)}")
    return str(ROOT / manifest[key])


def eval_config(checkpoint: str, world: str, episodes: int, safety: bool, seed: int = 0, max_steps=None, scenarios=None,
                overrides: list[str] | None = None):
    """The ``evaluate`` config of a table run: ``episodes`` per scenario of ``world`` (its training
    scenarios, or ``scenarios``), the start jitter of ``conf/evaluate.yaml``; ``overrides``: more
    Hydra overrides of the ``evaluate`` config."""
    from ..config import compose

    args = [f"world={world}", f"checkpoint={checkpoint}", f"eval.episodes={episodes}", f"eval.safety={str(safety).lower()}",
            f"seed={seed}"]
    if max_steps:
        args.append(f"eval.max_steps={max_steps}")
    if scenarios:
        args.append("eval.scenarios=[" + ",".join(scenarios) + "]")
    return compose("evaluate", args + list(overrides or []))


def attach_counts(summary: list[dict], folder: str | Path) -> list[dict]:
    """Add the exact counts behind each row's rates from ``folder/eval_episodes.csv`` (when there is
    one): ``goals_reached`` / ``goals_total`` (pooled over the episodes) and ``crash_episodes``."""
    path = Path(folder) / "eval_episodes.csv"
    if not path.is_file():
        return summary
    with open(path, newline="") as fh:
        eps = list(csv.DictReader(fh))
    for row in summary:
        mine = [e for e in eps if e.get("scenario") == row.get("scenario")]
        if len(mine) != int(row.get("episodes", -1)) or not all("goals_reached" in e and "n_goals" in e for e in mine):
            continue
        row["goals_reached"] = sum(int(e["goals_reached"]) for e in mine)
        row["goals_total"] = sum(int(e["n_goals"]) for e in mine)
        row["crash_episodes"] = sum(int(e["collisions"]) > 0 for e in mine)
    return summary


def _n_goals(world: str, scenario: str) -> int | None:
    from ..sim.world import WorldFileError, load_world

    try:
        return len(load_world(world).scenario(scenario).subgoals)
    except (WorldFileError, KeyError, ValueError):
        return None


def goal_counts(row: dict, world: str | None = None) -> tuple[int, int]:
    """(goals reached, goals) behind a row's ``goal_success``: the exact counts when known
    (:func:`attach_counts`), else the scenario's subgoals in the world file x episodes."""
    if "goals_total" in row:
        return int(row["goals_reached"]), int(row["goals_total"])
    n_eps = int(row["episodes"]) if "episodes" in row else 0
    per = _n_goals(row.get("world") or world, row["scenario"]) if (row.get("world") or world) else None
    if not per or not n_eps:
        return count(row["goal_success"], n_eps), n_eps  # per episode: the best that can be said
    return count(row["goal_success"], n_eps * per), n_eps * per


def crash_count(row: dict) -> int | None:
    """Episodes that ended in a collision (a collision ends an episode, so collisions per episode is
    the crash rate); None when the row counts more than one collision per episode."""
    if "crash_episodes" in row:
        return int(row["crash_episodes"])
    c = row.get("collisions_per_episode")
    if c is None or c != c or c > 1:
        return None
    return count(c, int(row["episodes"]))
