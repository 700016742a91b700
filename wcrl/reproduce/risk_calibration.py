"""How well the risk of Eq. 4.10-4.11 (or the footprint variant) foresees a crash, in the worlds the
assistive agents train in (issue 17; docs/decisions.md "A risk that flags what crashes").

    python -m wcrl.reproduce risk_calibration [--steps 16000] [--num-envs 4] [--seed 0]
                                              [--users optimal,shaky,laggy,twitchy] [--max-false-alarm 0.05]

Eq. 4.12 discounts the UC-SAC loss's KL to the user by the risk of the user's command, so a risk above 0.5
hands the step to the agent, which has no goal (Sec. 4.4). A risk that flags a command that would have been
safe (a false alarm) is a step where the agent overrides a user who was right; one that misses a crash leaves
the KL where the user drives into an obstacle. This measures both for each risk setting of :data:`GRID`:

* the simulated user of ``+experiment=assist`` (``task.user_model`` with each user's noise) drives alone
  (:func:`wcrl.envs.shared_control.user_passthrough_policy`) in the procedural buildings, the assistive
  training world (``world.generator.regenerate_every=1``: a new building every episode), ``--steps`` steps
  over ``--num-envs`` chairs, seeded; the sonar readings, the user's command and how each episode ended are kept;
* each step is labelled (:func:`crash_labels`): **before a crash** when the episode ends in a crash within
  :data:`POSITIVE_S` seconds, **safe** when no crash ends it within :data:`NEGATIVE_S` seconds (and that much
  of its future was recorded); the steps in between are neither;
* for every setting the risk of the recorded command is recomputed offline (:class:`wcrl.envs.risk.Risk`,
  the transform the agent trains with) and a step counts as flagged when the larger of [r_v, r_w] is above
  0.5 (:data:`THRESHOLD`): the **hit rate** is the flagged share of the steps before a crash, the **false-alarm
  rate** that of the safe steps.

The chosen setting (:func:`choose`) is the one with the highest mean hit rate over the users among those
whose false-alarm rate stays at or below ``--max-false-alarm`` for every user. Only the training world enters:
the track the tables are measured on (wst_train's combined scenario) never does. Writes
``<out>/risk_calibration.md`` and ``.json`` (default ``docs/results/ch4/risk_calibration/``).
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

import numpy as np

from .common import RESULTS

__all__ = ["GRID", "POSITIVE_S", "NEGATIVE_S", "THRESHOLD", "USERS", "Setting", "crash_labels", "collect", "score",
           "choose", "calibration_table", "run_risk_calibration", "add_parser"]

#: a step is "before a crash" when a crash ends its episode within this many seconds
POSITIVE_S = 1.0
#: a step is "safe" when no crash ends its episode within this many seconds
NEGATIVE_S = 3.0
THRESHOLD = 0.5
USERS = ("optimal", "shaky", "laggy", "twitchy")


class Setting(tuple):
    """``(mode, horizon, min_safety_range, scale)``: the ``task.risk`` keys of one risk (horizon and scale
    are None for the literal Eq. 4.10-4.11)."""

    def __new__(cls, mode: str, horizon: float | None, min_safety_range: float, scale: float | None):
        return super().__new__(cls, (mode, horizon, min_safety_range, scale))

    @property
    def name(self) -> str:
        mode, h, m, s = self
        if mode == "literal":
            return f"literal, minSafetyRange {m:g} m"
        return f"footprint, horizon {h:g} s, minSafetyRange {m:g} m, scale {s:g} m"

    def overrides(self) -> list[str]:
        """The Hydra overrides that train with this risk."""
        mode, h, m, s = self
        out = [f"task.risk.mode={mode}", f"task.risk.min_safety_range={m:g}"]
        if mode != "literal":
            out += [f"task.risk.horizon={h:g}", f"task.risk.scale={s:g}"]
        return out


#: the literal form and the footprint variant over its prediction horizon (s), the clearance where the risk
#: reaches 1 (minSafetyRange: the crash range 0.05 m, or the reward's 0.10 m) and its length scale (m)
GRID = (Setting("literal", None, 0.10, None),) + tuple(
    Setting("footprint", h, m, s) for h, m, s in itertools.product((0.25, 0.5, 1.0), (0.05, 0.10), (0.02, 0.05)))


def crash_labels(crash: np.ndarray, done: np.ndarray, positive: int, negative: int) -> tuple[np.ndarray, np.ndarray]:
    """``(before_crash, safe)`` boolean masks of a rollout's steps ``[envs, T]`` (``crash``, ``done``: the step
    ends its episode, in a crash). ``before_crash``: the episode ends in a crash at most ``positive - 1`` steps
    later (the crash step itself included); ``safe``: no crash ends it within ``negative`` steps, and either
    the episode ends in the recording or ``negative`` steps of its future were recorded."""
    crash, done = np.asarray(crash, bool), np.asarray(done, bool)
    if crash.shape != done.shape or crash.ndim != 2:
        raise ValueError(f"crash and done must both be [envs, T], got {crash.shape} and {done.shape}")
    if positive < 1 or negative < positive:
        raise ValueError(f"need 1 <= positive <= negative steps, got {positive}, {negative}")
    envs, T = crash.shape
    before, safe = np.zeros((envs, T), bool), np.zeros((envs, T), bool)
    for e in range(envs):
        end, crashed = None, False
        for t in range(T - 1, -1, -1):
            if done[e, t]:
                end, crashed = t, bool(crash[e, t])
            if end is not None and crashed and end - t < positive:
                before[e, t] = True
            elif not (end is not None and crashed and end - t < negative) and (end is not None or T - t > negative):
                safe[e, t] = True
    return before, safe


def collect(user: str, steps: int, seed: int = 0, num_envs: int = 4, overrides=()) -> dict:
    """The simulated ``user`` alone in the procedural buildings for about ``steps`` steps: ``{"sonar" [E, T, n],
    "user_action" [E, T, 2], "crash" [E, T], "done" [E, T], "before", "safe" (:func:`crash_labels` [E, T]),
    "layout", "robot"}``."""
    from ..envs.factory import make_env
    from ..envs.shared_control import user_passthrough_policy
    from .risk_scale import world_config

    if steps < 1 or num_envs < 1:
        raise ValueError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    cfg = world_config("procedural", user, overrides)
    env = make_env(cfg, seed=seed, num_envs=num_envs)
    try:
        base = env.base_env
        layout, robot, dt = base.sim.layouts["sonar"], base.sim.robot, float(base.sim.physics.control_period)
        td = env.rollout(math.ceil(steps / num_envs), user_passthrough_policy(), break_when_any_done=False)
    finally:
        env.close()
    shape = td.shape
    crash, done = td["next", "crash"].reshape(shape).numpy(), td["next", "done"].reshape(shape).numpy()
    before, safe = crash_labels(crash, done, round(POSITIVE_S / dt), round(NEGATIVE_S / dt))
    return {"sonar": td["sonar"].numpy(), "user_action": td["user_action"].numpy(), "crash": crash, "done": done,
            "before": before, "safe": safe, "layout": layout, "robot": robot}


def score(setting: Setting, data: dict) -> dict:
    """``{"hit", "false_alarm", "flagged", "n_before", "n_safe"}`` of ``setting`` on one user's :func:`collect`
    (the risk transform built as the env builds it: :func:`wcrl.envs.shared_control.make_risk`)."""
    import torch

    from ..envs.shared_control import make_risk

    mode, h, m, s = setting
    risk = {"mode": mode, "min_safety_range": m} | ({} if mode == "literal" else {"horizon": h, "scale": s})
    with torch.no_grad():
        r = make_risk({"risk": risk}, data["layout"], data["robot"]).compute(
            torch.as_tensor(data["sonar"]), torch.as_tensor(data["user_action"])).numpy()
    flagged = r.max(-1) > THRESHOLD
    before, safe = data["before"], data["safe"]
    rate = lambda mask: float(flagged[mask].mean()) if mask.any() else math.nan  # noqa: E731
    return {"hit": rate(before), "false_alarm": rate(safe), "flagged": float(flagged.mean()),
            "n_before": int(before.sum()), "n_safe": int(safe.sum())}


def _nanmean(values) -> float:
    """The mean of the values that are not NaN (NaN when none is)."""
    vals = [float(v) for v in values if v == v]
    return float(np.mean(vals)) if vals else math.nan


def choose(results: dict, max_false_alarm: float) -> Setting | None:
    """The setting of ``results`` ({Setting: {user: score}}) with the highest mean hit rate over the users among
    those whose false-alarm rate is at most ``max_false_alarm`` for every user (None: no setting qualifies)."""
    ok = [s for s, by_user in results.items()
          if all(v["false_alarm"] == v["false_alarm"] and v["false_alarm"] <= max_false_alarm for v in by_user.values())]
    return max(ok, key=lambda s: _nanmean(v["hit"] for v in results[s].values()), default=None)  # ties: the first


def calibration_table(results: dict, episodes: dict, chosen: Setting | None, args) -> str:
    users = list(next(iter(results.values())))
    head = (f"The simulated user alone (`task.user_model` with each user's noise, unassisted) in the procedural buildings "
            f"(the assistive training world, a new building every episode), {args.steps} steps per user over "
            f"{args.num_envs} chairs, seed {args.seed}. A step is flagged when max(r_v, r_w) > {THRESHOLD}; **hit** = the "
            f"flagged share of the steps at most {POSITIVE_S:g} s before a crash, **false alarm** = that of the steps "
            f"with no crash in the next {NEGATIVE_S:g} s; `flagged` = of all steps. `python -m wcrl.reproduce "
            "risk_calibration` ([module](../../../../wcrl/reproduce/risk_calibration.py)).")
    ep = ["| user | steps | episodes ended | crashes | steps before a crash | safe steps |", "|---|---|---|---|---|---|"]
    first = next(iter(results.values()))
    for u in users:
        e = episodes[u]
        ep.append(f"| {u} | {e['steps']} | {e['episodes']} | {e['crashes']} | {first[u]['n_before']} | {first[u]['n_safe']} |")
    lines = ["| risk | " + " | ".join(f"{u}: hit / false alarm / flagged" for u in users) + " | mean hit | max false alarm |",
             "|---|" + "---|" * (len(users) + 2)]
    for s, by_user in results.items():
        mark = " **(chosen)**" if s == chosen else ""
        cells = [f"{v['hit']:.2f} / {v['false_alarm']:.2f} / {v['flagged']:.2f}" for v in by_user.values()]
        lines.append(f"| {s.name}{mark} | " + " | ".join(cells) + f" | {_nanmean(v['hit'] for v in by_user.values()):.2f} "
                     f"| {max(v['false_alarm'] for v in by_user.values()):.2f} |")
    rule = (f"Chosen: the highest mean hit rate among the settings whose false-alarm rate is at most "
            f"{args.max_false_alarm:g} for every user: "
            + (f"**{chosen.name}** (`{' '.join(chosen.overrides())}`)." if chosen else "none qualifies."))
    if args.override:
        head += " Overrides: " + " ".join(f"`{o}`" for o in args.override) + "."
    return head + "\n\n" + "\n".join(ep) + "\n\n" + "\n".join(lines) + "\n\n" + rule + "\n"


def run_risk_calibration(args: argparse.Namespace) -> dict:
    users = [u for u in str(args.users).split(",") if u]
    if not users or args.steps < 1 or args.num_envs < 1 or not 0 <= args.max_false_alarm <= 1:
        raise SystemExit(f"error: --users {args.users!r}, --steps, --num-envs >= 1 and --max-false-alarm in [0, 1] "
                         f"({args.steps}, {args.num_envs}, {args.max_false_alarm})")
    data = {u: collect(u, args.steps, args.seed, args.num_envs, args.override) for u in users}
    episodes = {u: {"steps": int(d["done"].size), "episodes": int(d["done"].sum()), "crashes": int(d["crash"].sum())}
                for u, d in data.items()}
    for u, e in episodes.items():
        print(f"{u:8s} {e['steps']} steps, {e['episodes']} episodes ended, {e['crashes']} crashes", flush=True)
    results = {s: {u: score(s, d) for u, d in data.items()} for s in GRID}
    chosen = choose(results, args.max_false_alarm)
    text = calibration_table(results, episodes, chosen, args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "risk_calibration.md").write_text(text)
    (out / "risk_calibration.json").write_text(json.dumps(
        {"steps": args.steps, "num_envs": args.num_envs, "seed": args.seed, "overrides": list(args.override),
         "max_false_alarm": args.max_false_alarm, "positive_s": POSITIVE_S, "negative_s": NEGATIVE_S, "episodes": episodes,
         "chosen": None if chosen is None else {"name": chosen.name, "overrides": chosen.overrides()},
         "results": [{"setting": s.name, "overrides": s.overrides(), **{u: v for u, v in by.items()}}
                     for s, by in results.items()]}, indent=1))
    print(text)
    return {"results": results, "chosen": chosen}


def add_parser(sub) -> None:
    p = sub.add_parser("risk_calibration", help="how well each risk setting foresees a crash in the assistive training world (issue 17)")
    p.add_argument("--steps", type=int, default=16000, help="steps per user (default 16000)")
    p.add_argument("--num-envs", type=int, default=4, help="chairs side by side (default 4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--users", default=",".join(USERS), help="comma-separated simulated users (default: all four)")
    p.add_argument("--max-false-alarm", type=float, default=0.05,
                   help="the chosen setting's false-alarm rate is at most this for every user (default 0.05)")
    p.add_argument("--out", default=str(RESULTS / "ch4" / "risk_calibration"),
                   help="where risk_calibration.md and .json go (default docs/results/ch4/risk_calibration)")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="more Hydra overrides of the training config, e.g. task.user_model.checkpoint=<policy>")
