"""The showcase (the README's main command): a shipped shared-control model with the laggy user.

    python -m wcrl.showcase [user=laggy] [episodes=5] [assist=policies/uc_sac_laggy_imminent/policy.pt]

No training: the simulated user (the shipped autonomous policy corrupted by the chosen noise model,
Sec. 4.2) drives the combined WST scenario (all 11 subgoals) ``episodes`` times on its own and
``episodes`` times assisted by the shipped user-compliant SAC model (Ch. 4). Writes, in the run
directory, ``comparison.md`` / ``comparison.csv`` (success rate, crash rate, step ratio,
clearance, time, agreeability: see :mod:`wcrl.evaluate_shared`) and ``trajectories.png`` (the
first episode of each on the map; with ``world=procedural`` or ``world=arena`` each over the world it
ran in, a further world in ``trajectories_2.png``: :func:`wcrl.evaluate_shared.draw_trajectories`).
"""
from __future__ import annotations

import csv
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .config import CONFIG_PATH, register_resolvers
from .evaluate_shared import COLUMNS, draw_trajectories, evaluate_user, markdown

register_resolvers()


def showcase(cfg: DictConfig, out_dir: Path) -> list[dict]:
    out_dir.mkdir(parents=True, exist_ok=True)
    base = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    OmegaConf.set_struct(base, False)
    base.eval.episodes = int(cfg.episodes)
    base.eval.draw_episodes = 1
    summary, drawn = [], []
    for label, assist in (("unassisted", "none"), ("assisted", str(cfg.assist))):
        base.assist = assist
        s, rows = evaluate_user(base, str(cfg.user))
        s["assist"] = label if assist == "none" else f"{label} ({s['assist']})"
        summary.append(s)
        for r in rows[:1]:
            r["assist"] = label
            drawn.append(r)
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in s.items()), flush=True)
    with open(out_dir / "comparison.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(summary)
    text = (f"{cfg.user} user on {cfg.world.name} ({cfg.eval.scenario}), {cfg.episodes} episodes each, seed {cfg.seed}\n\n"
            + markdown(summary))
    (out_dir / "comparison.md").write_text(text)
    draw_trajectories(cfg, drawn, out_dir / "trajectories.png", f"{cfg.user} user: unassisted vs assisted")
    print(text)
    print(f"wrote {out_dir / 'comparison.md'} and {out_dir / 'trajectories.png'}")
    return summary


@hydra.main(config_path=CONFIG_PATH, config_name="showcase", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .cli import one_line_errors
    from .validation import validate

    with one_line_errors():
        validate("showcase", cfg)
        showcase(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    from .cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
