"""Ship a trained policy: copy its checkpoint into policies/<name>/ with a provenance file.

    python scripts/ship_policy.py --run outputs/train/sac_wst_seed0 --name sac_wst --episodes 20 \
        --command "python -m wcrl.train seed=0 ..." [--which best.pt]

Writes ``policies/<name>/policy.pt`` (the checkpoint, loadable with ``weights_only=True``) and
``policies/<name>/provenance.json``: the training command, the commit the run started from, seed,
env steps, gradient updates, wall-clock, machine, the training config, the learning-curve data
and an evaluation (wcrl.evaluate) on the training and unseen environments (``--worlds`` with no
name: none; shared-control models are evaluated by ``python -m wcrl.reproduce table4``, which adds its results to
the provenance file). Also copies the learning curve. Registers the policy in ``policies/manifest.yaml`` under ``--variant``.
Everything is written into ``policies/.<name>.staging/`` first and moved into ``policies/<name>/``
only when the evaluation has succeeded: a failure leaves an already shipped policy as it was.

    python scripts/ship_policy.py --reevaluate policies/sac_history2_wst --episodes 100 [--worlds wst_train] [--num-envs 10]

re-runs the stored evaluation of an already shipped policy (``eval_<world>/`` beside it, read by
``python -m wcrl.reproduce table3_4`` / ``table3_5 --from-shipped``) with more episodes and updates the
``evaluation`` entry of its provenance file; nothing else in the provenance changes.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
from pathlib import Path

import torch
from omegaconf import OmegaConf

from wcrl.checkpoint import load_checkpoint, replace_dir_atomic, save_checkpoint, write_text_atomic
from wcrl.config import lift_task_keys
from wcrl.safe_config import config_from_text
from wcrl.evaluate import evaluate
from wcrl.reproduce import eval_config
from wcrl.train import plot_history

ROOT = Path(__file__).resolve().parents[1]


def evaluate_shipped(dest: Path, worlds: list[str], episodes: int, max_steps: int | None = None,
                     num_envs: int | None = None) -> dict:
    """Evaluate ``dest/policy.pt`` on each world into ``dest/eval_<world>/``; the provenance entry."""
    evals = {}
    for world in worlds:
        res = evaluate(eval_config(str(dest / "policy.pt"), world, episodes, False, max_steps=max_steps,
                                   overrides=[f"eval.num_envs={num_envs}"] if num_envs else None), dest / f"eval_{world}")
        evals[world] = {"episodes": episodes, "summary": res["summary"], "latency": res["latency"]}
        if max_steps:
            evals[world]["max_steps"] = max_steps
    return evals


def reevaluate(dest: Path, worlds: list[str], episodes: int, max_steps: int | None = None,
               num_envs: int | None = None) -> dict:
    """Re-run a shipped policy's evaluation and update its provenance's ``evaluation`` (other worlds kept)."""
    prov_path = dest / "provenance.json"
    if not (dest / "policy.pt").exists() or not prov_path.exists():
        raise FileNotFoundError(f"{dest} is not a shipped policy (policy.pt and provenance.json expected)")
    prov = json.loads(prov_path.read_text())
    evals = evaluate_shipped(dest, worlds, episodes, max_steps, num_envs)
    prov.setdefault("evaluation", {}).update(evals)
    write_text_atomic(json.dumps(prov, indent=2), prov_path)  # the old provenance stays whole until the new one is complete
    print(json.dumps({"name": prov.get("name"), "reevaluated": worlds, "episodes": episodes}))
    return prov


def _write_shipment(dest: Path, args, ckpt: dict, last: dict) -> dict:
    """policy.pt, learning curve, evaluation, provenance and config of a shipment, written into ``dest``."""
    # ship the weights and what rebuilds the policy; not the optimizer state (smaller file)
    shipped = {k: ckpt[k] for k in ("format", "step", "updates", "best", "loss", "algo", "config", "history")}
    save_checkpoint(shipped, dest / "policy.pt")  # sealed: a SHA-256 of the payload, checked on every load
    cfg0 = lift_task_keys(config_from_text(ckpt["config"], "checkpoint"))  # the current layout (task.*)
    # the learning curve from the run's full history (the run may have been stopped before its end)
    plot_history(last["history"], dest / "learning_curve.png", f"{args.name}: {last['algo']} on {cfg0.world.name} (seed {cfg0.seed})",
                 int(cfg0.train.eval_episodes))
    evals = evaluate_shipped(dest, args.worlds, args.episodes, args.max_steps, getattr(args, "num_envs", None))
    cfg = cfg0
    shared = OmegaConf.select(cfg, "task.reward.mode") == "shared_control"
    prov = {
        "name": args.name,
        "command": args.command,
        "commit": args.commit,
        "seed": int(cfg.seed),
        "algo": ckpt["algo"],
        "sensors": OmegaConf.to_container(cfg.task.observation if shared else cfg.sensors.observation, resolve=False),
        "task": str(OmegaConf.select(cfg, "task.reward.mode")),
        "world": str(cfg.world.name),
        "user": OmegaConf.to_container(cfg.user, resolve=True) if shared else None,
        "randomization": OmegaConf.to_container(cfg.randomization, resolve=True),
        "checkpoint": args.which,
        "checkpoint_env_steps": int(ckpt["step"]),
        "checkpoint_updates": int(ckpt["updates"]),
        "run_env_steps": int(last["step"]),
        "run_updates": int(last["updates"]),
        "wall_clock_s": args.wall_clock_s,
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count(),
                    "torch": torch.__version__, "torch_threads": int(cfg.train.torch_threads),
                    "matmul_precision": str(OmegaConf.select(cfg, "train.matmul_precision", default="highest"))},
        "best_eval_return": float(ckpt["best"]),
        "eval_history": last["history"]["eval"],
        "evaluation": evals,
    }
    write_text_atomic(json.dumps(prov, indent=2), dest / "provenance.json")
    write_text_atomic(ckpt["config"], dest / "config.yaml")
    return prov


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reevaluate", default=None, metavar="POLICY_DIR",
                    help="re-run the evaluation of a shipped policy (policies/<name>) with --episodes, --worlds")
    ap.add_argument("--run")
    ap.add_argument("--name")
    ap.add_argument("--variant", default=None, help="manifest key (baseline, history2, no_imu, lidar, dqn)")
    ap.add_argument("--which", default="best.pt")
    ap.add_argument("--command", help="the exact training command")
    ap.add_argument("--commit", help="the commit the training run started from")
    ap.add_argument("--wall-clock-s", type=float)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--worlds", nargs="*", default=["wst_train", "wst_unseen"])
    ap.add_argument("--max-steps", type=int, default=None, help="episode step limit (default: the world's)")
    ap.add_argument("--num-envs", type=int, default=None, help="chairs run side by side in the evaluations")
    ap.add_argument("--policies-dir", default=str(ROOT / "policies"), help="where policies/<name> and manifest.yaml live")
    args = ap.parse_args(argv)
    if args.reevaluate:
        return reevaluate(Path(args.reevaluate), args.worlds, args.episodes, args.max_steps, args.num_envs)
    missing = [f"--{k.replace('_', '-')}" for k in ("run", "name", "command", "commit", "wall_clock_s") if getattr(args, k) is None]
    if missing:
        ap.error(f"shipping a policy needs {' '.join(missing)}")
    run = Path(args.run)
    src = run / "checkpoints" / args.which
    ckpt = load_checkpoint(src)
    last = load_checkpoint(run / "checkpoints" / "last.pt")
    root = Path(args.policies_dir)
    dest = root / args.name
    stage = root / f".{args.name}.staging"  # moved into dest only once everything below has succeeded
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        prov = _write_shipment(stage, args, ckpt, last)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    dest.mkdir(parents=True, exist_ok=True)
    for item in sorted(stage.iterdir()):
        if item.is_dir():
            replace_dir_atomic(item, dest / item.name)
        else:
            os.replace(item, dest / item.name)
    stage.rmdir()
    if args.variant:
        man = root / "manifest.yaml"
        entries = OmegaConf.to_container(OmegaConf.load(man)) if man.exists() else {}
        path = (dest / "policy.pt").resolve()
        entries[args.variant] = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
        write_text_atomic(OmegaConf.to_yaml(OmegaConf.create(entries)), man)
    print(json.dumps({k: prov[k] for k in ("name", "checkpoint_env_steps", "wall_clock_s")}))
    return prov


if __name__ == "__main__":
    main()
