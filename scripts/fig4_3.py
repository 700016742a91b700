"""Fig. 4.3: the autonomous agent as a user under a sweep of each noise level, unassisted.

    python scripts/fig4_3.py [--episodes 20] [--num-envs 4] [--out docs/results/ch4] [--force]

For each noise model (laggy p, shaky sigma, twitchy p) and level, the shipped autonomous policy
(``task.user_model``) drives the combined WST scenario with its command corrupted by the noise and
executed directly (``assist=none``). Plots episode reward, episode steps and success rate (reached
goals / all goals) against the level (``fig4_3.png``) and writes ``fig4_3.md``. Runs are cached
in ``<out>/sweep/`` (``--force`` reruns).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

from wcrl.config import compose
from wcrl.evaluate_shared import evaluate_user, load_user_config

ROOT = Path(__file__).resolve().parents[1]
SWEEP = {
    "laggy": ("p", (0.0, 0.2, 0.4, 0.55, 0.7, 0.85)),
    "shaky": ("sigma", (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)),
    "twitchy": ("p", (0.0, 0.15, 0.3, 0.45, 0.6, 0.75)),
}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--num-envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "ch4"))
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    cfg = compose("evaluate_shared", ["assist=none", f"eval.episodes={args.episodes}", f"eval.num_envs={args.num_envs}",
                                      f"seed={args.seed}", "eval.draw_episodes=0"])
    results: dict[str, list] = {}
    for noise, (param, levels) in SWEEP.items():
        results[noise] = []
        for level in levels:
            path = out / "sweep" / f"{noise}_{param}{level:g}.json"
            if path.exists() and not args.force:
                s = json.loads(path.read_text())
            else:
                user = load_user_config(noise)
                OmegaConf.set_struct(user, False)
                user[param] = float(level)
                s, _ = evaluate_user(cfg, user, label=f"{noise} {param}={level:g}")
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(s))
                print(f"{noise:8s} {param}={level:<5g} SR {s['success_rate']:.3f} reward {s['reward']:.1f} "
                      f"steps {s['step_ratio']:.3f} crash {s['crash_rate']:.2f}", flush=True)
            results[noise].append((level, s))
    lines = ["| noise | level | success rate | crash rate | episode steps | episode reward |", "|---|---|---|---|---|---|"]
    for noise, (param, _) in SWEEP.items():
        for level, s in results[noise]:
            lines.append(f"| {noise} | {param}={level:g} | {s['success_rate']:.3f} | {s['crash_rate']:.2f} "
                         f"| {s['steps']:.0f} | {s['reward']:.1f} |")
    text = (f"{args.episodes} episodes per level, combined WST scenario, unassisted, seed {args.seed}. The thesis "
            "shows the same three curves (Fig. 4.3) without a table; its chosen levels (laggy 0.55, shaky 0.6, "
            "twitchy 0.45) are where the success falls off.\n\n" + "\n".join(lines) + "\n")
    (out / "fig4_3.md").write_text(text)
    _plot(results, out / "fig4_3.png")
    print(text)
    return results


def _plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for noise, rows in results.items():
        param = SWEEP[noise][0]
        x = [lv for lv, _ in rows]
        for ax, (key, title, f) in zip(axes, (("reward", "episode reward", 1.0), ("steps", "episode steps", 1.0),
                                              ("success_rate", "success rate", 1.0))):
            ax.plot(x, [s[key] * f for _, s in rows], "o-", label=f"{noise} ({param})")
            ax.set_title(title)
            ax.set_xlabel("noise level")
            ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
