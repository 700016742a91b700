"""Copy a training run folder into git as a *run folder* that ``python -m wcrl.reproduce <table> --from`` reads.

    python scripts/package_run.py outputs/ch4_u4650k/uc_sac_laggy_footprint_s2 policies/ch4_u4650k/uc_sac_laggy_footprint_s2 \
        --commit 1327f26 --note "beside one other training" [--checkpoints best.pt]

Writes ``<dest>/.hydra/config.yaml`` and ``overrides.yaml`` (the run's config; ``hydra.yaml``, which holds
this machine's paths, is left out), ``<dest>/checkpoints/<name>`` for each ``--checkpoints`` name (default
``best.pt``; the replay buffers stay out of git) and ``<dest>/checkpoints/provenance.json``: the training
command (``python -m wcrl.train`` with the run's overrides), the commit (``--commit``, the one the run
started from), seed, algo, env steps and gradient updates of each checkpoint, wall-clock (from the run's
config file to its ``last.pt``), machine, and the learning curve (``history.json``'s in-training evaluations:
env step, mean return, success, crash rate). Everything is written into ``<dest>.staging`` first and moved
into place only when complete, so that an existing ``<dest>`` is never left half-written.

Unlike ``scripts/ship_policy.py`` this registers nothing in ``policies/manifest.yaml`` and evaluates nothing:
the tables evaluate run folders themselves (wcrl.reproduce.runs).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

from wcrl.checkpoint import CheckpointError, load_checkpoint, replace_dir_atomic
from wcrl.machine import cpu_name
from wcrl.reproduce.runs import load_run


def checkpoint_facts(path: Path) -> dict:
    """Env steps, updates, algo and the selection score of a sealed training checkpoint (digest checked)."""
    try:
        ckpt = load_checkpoint(path, required=("step", "updates", "algo"))
    except CheckpointError as exc:
        raise ValueError(f"{path}: not a wcrl.train checkpoint ({exc})") from None
    return {"env_steps": int(ckpt["step"]), "updates": int(ckpt["updates"]), "algo": ckpt["algo"],
            "best_metric": ckpt.get("best_metric"), "best_score": ckpt.get("best_score")}


def learning_curve(run: Path) -> dict | None:
    path = run / "history.json"
    if not path.is_file():
        return None
    hist = json.loads(path.read_text())
    points = [[int(p[0])] + [round(float(v), 3) for v in p[1:]] for p in hist.get("eval", [])]
    return {"what": "in-training evaluation (train.eval_every, train.eval_episodes): "
                    "[env step, mean return, success, crash rate]", "points": points}


def provenance(run: Path, name: str, checkpoints: list[str], commit: str, note: str | None) -> dict:
    info = load_run(run, run.parent)  # the run's config and command-line overrides, as reproduce --from reads them
    command = " ".join(["python -m wcrl.train", *info.overrides, f"hydra.run.dir={run.as_posix()}"])
    facts = {c: checkpoint_facts(run / "checkpoints" / c) for c in checkpoints}
    out = {"name": name, "checkpoints": facts, "command": command, "commit": commit, "seed": info.seed,
           "algo": next(iter(facts.values()))["algo"] if facts else None}
    last = run / "checkpoints" / "last.pt"
    start = run / ".hydra" / "config.yaml"
    if last.is_file():
        out["wall_clock_s"] = round(last.stat().st_mtime - start.stat().st_mtime)
        out["wall_clock_note"] = ("from the run's .hydra/config.yaml to its checkpoints/last.pt (a resumed run "
                                  "counts its pause)" + (f"; {note}" if note else ""))
    elif note:
        out["wall_clock_note"] = note
    out["machine"] = f"{cpu_name()}, {os.cpu_count()} cores"
    curve = learning_curve(run)
    if curve:
        out["learning_curve"] = curve
    return out


def package(run: Path, dest: Path, checkpoints: list[str], commit: str, note: str | None = None) -> dict:
    run, dest = Path(run), Path(dest)
    for need in (run / ".hydra" / "config.yaml", run / ".hydra" / "overrides.yaml",
                 *(run / "checkpoints" / c for c in checkpoints)):
        if not need.is_file():
            raise FileNotFoundError(f"{need}: missing; {run} is not a finished wcrl.train run folder")
    name = dest.as_posix().split("policies/", 1)[-1]
    prov = provenance(run, name, checkpoints, commit, note)
    dest.parent.mkdir(parents=True, exist_ok=True)
    staging = dest.with_name(dest.name + ".staging")
    shutil.rmtree(staging, ignore_errors=True)
    (staging / ".hydra").mkdir(parents=True)
    (staging / "checkpoints").mkdir()
    for f in ("config.yaml", "overrides.yaml"):
        shutil.copy2(run / ".hydra" / f, staging / ".hydra" / f)
    for c in checkpoints:
        shutil.copy2(run / "checkpoints" / c, staging / "checkpoints" / c)
    (staging / "checkpoints" / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")
    replace_dir_atomic(staging, dest)
    return prov


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path, help="the training run folder (hydra.run.dir)")
    ap.add_argument("dest", type=Path, help="where the run folder goes, e.g. policies/ch4_u4650k/<name>")
    ap.add_argument("--checkpoints", default="best.pt", help="comma-separated names under checkpoints/")
    ap.add_argument("--commit", required=True, help="the commit the run started from")
    ap.add_argument("--note", default=None, help="what else ran beside it, pauses, ...")
    args = ap.parse_args(argv)
    prov = package(args.run, args.dest, [c for c in args.checkpoints.split(",") if c], args.commit, args.note)
    print(json.dumps({k: v for k, v in prov.items() if k != "learning_curve"}, indent=1))
    return prov


if __name__ == "__main__":
    main()
