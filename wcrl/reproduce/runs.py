"""``--from <folder>``: the training runs under a folder, grouped by variant, one seed chosen per variant.

    python -m wcrl.train -m seed=0,1,2 sensors=sonar,no_imu,lidar,history2      # multirun/train/sac/<date>/<job>/
    python -m wcrl.reproduce table3_5 --from multirun/train/sac/<date>

A *run* is any folder under ``--from`` (the folder itself included: a single run works too) that
holds ``.hydra/config.yaml`` and ``checkpoints/``; its checkpoint is ``checkpoints/best.pt``, else
``checkpoints/last.pt``. The variant of a run is read from its config (``.hydra/overrides.yaml``
names the ``sensors`` / ``algo`` choice when given on the command line):

* Table 3.5 (:func:`ablation`): ``dqn`` by ``algo.name``; ``lidar`` (a ``lidar`` range sensor),
  ``history2`` (``sensors.history`` > 1), ``no_imu`` (no ``imu`` entry in the observation) by the
  sensor suite; ``baseline`` = sonars, SAC, history 1. Shared-control runs are not Chapter 3 runs.
* Table 3.4 and the hall (:func:`recipe_variant`): the recipe, ``train.worlds`` null = ``baseline``,
  set = ``generalist`` (an ablation other than the baseline's is added: ``baseline, lidar``).
* Chapter 4, Tables 4.1-4.3 and Fig. 4.7 (:func:`shared_control_variant`): the
  ``policies/manifest.yaml`` name of a shared-control run (``uc_sac_laggy``, ``uc_sac_laggy_norisk``,
  ...); every seed is evaluated and pooled there, none is chosen (:mod:`wcrl.reproduce.chapter4`).

Every seed of a variant is evaluated; the row the table shows is the seed chosen by a fixed rule
on the training worlds only (:func:`choose`): highest full success on ``wst_train`` (the mean over
Sc.1 and Sc.2), then the highest mean episode return, then the first in path order. The unseen
world never enters the choice. The spread over seeds (mean ± std of full success, the number of
seeds) is reported beside it.
"""
from __future__ import annotations

import math

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..safe_yaml import YAMLInputError, read_regular_file, safe_load

CHECKPOINT_NAMES = ("best.pt", "last.pt")
ABLATIONS = ("baseline", "history2", "no_imu", "lidar", "dqn")


@dataclass
class Run:
    path: Path                 # the run dir
    name: str                  # its path below the runs' deepest common folder, "/" -> "__" (e.g. 0_seed0)
    config: dict               # .hydra/config.yaml, as plain (unresolved) data
    overrides: list[str] = field(default_factory=list)
    checkpoint: Path | None = None

    @property
    def seed(self):
        return self.config.get("seed")

    def choice(self, group: str) -> str | None:
        """The ``group=<option>`` given on the training command line, if any."""
        for o in self.overrides:
            key, _, val = str(o).lstrip("+~").partition("=")
            if key == group and val:
                return val
        return None


def _select(d: dict, dotted: str, default=None):
    node = d
    for k in dotted.split("."):
        if not isinstance(node, dict) or k not in node:
            return default
        node = node[k]
    return node


def _yaml(path: Path):
    try:
        return safe_load(read_regular_file(path, what="run config"), str(path))
    except (YAMLInputError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable run config ({exc})") from None


def is_run_dir(p: Path) -> bool:
    return (p / ".hydra" / "config.yaml").is_file() and (p / "checkpoints").is_dir()


def load_run(path: Path, root: Path) -> Run:
    cfg = _yaml(path / ".hydra" / "config.yaml")
    if not isinstance(cfg, dict):
        raise ValueError(f"{path / '.hydra' / 'config.yaml'}: expected a mapping")
    from ..config import lift_task_keys

    cfg = lift_task_keys(cfg)  # a run of the older task.task.* layout reads as the current one
    ov_path = path / ".hydra" / "overrides.yaml"
    overrides = _yaml(ov_path) if ov_path.is_file() else []
    rel = path.relative_to(root).as_posix()
    name = (path.name if rel == "." else rel).replace("/", "__")
    ckpt = next((path / "checkpoints" / n for n in CHECKPOINT_NAMES if (path / "checkpoints" / n).is_file()), None)
    return Run(path, name, cfg, [str(o) for o in (overrides or [])], ckpt)


def discover(folder: str | Path) -> list[Run]:
    """The runs under ``folder`` (recursively; ``folder`` itself may be one), in path order."""
    root = Path(folder)
    if not root.is_dir():
        raise FileNotFoundError(f"--from {str(folder)!r}: no such folder")
    if is_run_dir(root):
        return [load_run(root, root)]
    found = []
    for cfg in sorted(root.rglob(".hydra/config.yaml")):
        run = cfg.parent.parent
        if is_run_dir(run) and not any(p in found for p in run.parents):
            found.append(run)
    if not found:
        raise FileNotFoundError(f"--from {str(folder)!r}: no training run under it (a run dir holds .hydra/config.yaml "
                                "and checkpoints/, as python -m wcrl.train writes them)")
    common = Path(os.path.commonpath([str(p) for p in found])) if len(found) > 1 else found[0].parent
    return [load_run(p, common) for p in found]


def ablation(run: Run) -> str | None:
    """The Table 3.5 row of a run (``ABLATIONS``), another algo's name, or None (a shared-control run)."""
    cfg = run.config
    if _select(cfg, "task.reward.mode") == "shared_control":
        return None
    algo = run.choice("algo") or _select(cfg, "algo.name", "sac")
    if algo == "dqn":
        return "dqn"
    sensors = run.choice("sensors")
    if sensors in ("sonar", "no_imu", "lidar", "history2"):
        return "baseline" if sensors == "sonar" else sensors
    if sensors is None:
        ranges = _select(cfg, "sensors.range_sensors", {}) or {}
        obs = _select(cfg, "sensors.observation", []) or []
        keys = {o.get("key") for o in obs if isinstance(o, dict)}
        if "lidar" in ranges:
            sensors = "lidar"
        elif int(_select(cfg, "sensors.history", 1) or 1) > 1:
            sensors = "history2"
        elif keys and "imu" not in keys:
            sensors = "no_imu"
        else:
            sensors = "baseline"
    return sensors if algo == "sac" else f"{algo}, {sensors}"


def recipe(run: Run) -> str:
    """``baseline`` (trained on the world it is configured with) or ``generalist`` (``train.worlds`` set)."""
    return "baseline" if _select(run.config, "train.worlds") is None else "generalist"


def recipe_variant(run: Run) -> str | None:
    """The Table 3.4 / hall variant: the recipe, plus the ablation when it is not the baseline's."""
    a = ablation(run)
    if a is None:
        return None
    return recipe(run) if a == "baseline" else f"{recipe(run)}, {a}"


def _off(cfg: dict, dotted: str) -> bool:
    """The switch ``dotted`` is set and false (absent: on)."""
    v = _select(cfg, dotted, True)
    return v is not None and not bool(v)


def _positive(v) -> bool:
    try:
        return float(v) > 0
    except (TypeError, ValueError):
        return False


def randomized(cfg: dict) -> bool:
    """Domain randomisation on (Sec. 4.6.2, ``randomization=sim2real``): a chassis mass range, a
    control-period jitter or a range sensor's noise."""
    ranges = _select(cfg, "sensors.range_sensors", {}) or {}
    return (_select(cfg, "randomization.mass_range") is not None
            or _positive(_select(cfg, "randomization.period_jitter_mean"))
            or any(_positive(s.get("noise_std")) for s in ranges.values() if isinstance(s, dict)))


#: the world ``+experiment=assist`` trains in (``conf/experiment/assist.yaml``; docs/decisions.md, "Where
#: the assistive agents train"): a run there is the plain variant (``uc_sac_laggy``)
ASSIST_WORLD = "procedural"


def shared_control_variant(run: Run) -> str | None:
    """The Chapter 4 variant of a run, as ``policies/manifest.yaml`` names it, or None (not a
    shared-control run): ``<algo>_<user>`` (``algo.name``: uc_sac | sac_agreeability; ``user.name``),
    then ``_norisk`` (``algo.loss.risk_discount`` false: the Fig. 4.7 ablation) or ``_riskoff``
    (``task.risk.enabled`` false: risk 0 in the observation as well, a variant of no table), ``_<mode>``
    for a ``task.risk.mode`` other than ``literal`` (``_footprint``, then :func:`risk_parameters`' suffix for
    parameters changed from the defaults: ``_footprint_h0.25_m0.05``), ``_dr``
    (:func:`randomized`) and the training world: none for :data:`ASSIST_WORLD` (the world
    ``+experiment=assist`` trains in), ``_wst`` for wst_train, ``_<world>`` for any other (``_arena``:
    the thesis's arena, the world of the shipped ``policies/uc_sac_*`` models without a suffix, so
    with ``--shipped-fallback`` a missing ``uc_sac_laggy`` is filled by an arena-trained model)."""
    cfg = run.config
    if _select(cfg, "task.reward.mode") != "shared_control":
        return None
    algo = run.choice("algo") or _select(cfg, "algo.name", "uc_sac")
    name = f"{algo}_{_select(cfg, 'user.name') or run.choice('user') or 'user'}"
    if _off(cfg, "task.risk.enabled"):
        name += "_riskoff"
    elif _off(cfg, "algo.loss.risk_discount"):
        name += "_norisk"
    mode = _select(cfg, "task.risk.mode") or "literal"
    if mode != "literal" and not _off(cfg, "task.risk.enabled"):
        name += f"_{mode}" + risk_parameters(cfg)
    if randomized(cfg):
        name += "_dr"
    world = _select(cfg, "world.name") or run.choice("world") or ASSIST_WORLD
    return name + ("" if world == ASSIST_WORLD else "_wst" if world == "wst_train" else f"_{world}")


#: the footprint risk's parameters, with the letter that names a changed one in a variant
#: (``uc_sac_laggy_footprint_h0.25_m0.05``)
RISK_PARAMETERS = (("horizon", "h"), ("min_safety_range", "m"), ("scale", "s"), ("reach", "r"))


def risk_parameters(cfg: dict) -> str:
    """The suffix that names the ``task.risk`` parameters of a footprint-risk run that differ from
    :class:`wcrl.envs.risk.Risk`'s defaults (:data:`RISK_PARAMETERS`; ``min_safety_range`` against
    ``task.reward.min_safety_range`` when the run has one), ``""`` when none does: runs with different risks
    are different variants."""
    import inspect

    from ..envs.risk import Risk

    defaults = inspect.signature(Risk).parameters
    out = ""
    for key, letter in RISK_PARAMETERS:
        default = defaults[key].default
        if key == "min_safety_range":
            default = _select(cfg, "task.reward.min_safety_range", default)
        value = _select(cfg, f"task.risk.{key}")
        if isinstance(value, str) and value.startswith("${"):  # an unresolved .hydra/config.yaml: the interpolated default
            continue
        if value is not None and not math.isclose(float(value), float(default)):
            out += f"_{letter}{float(value):g}"
    return out


def cache_key(run: Run, root: str | Path) -> Path:
    """A relative folder that names ``run`` by where it lies in the ``--from`` folder ``root``: the name
    of ``root`` and the run's path below it (``ch4_u4650k/uc_sac_laggy_s0``), so that the same runs read
    from another copy (``outputs/ch4_u4650k`` as trained, ``policies/ch4_u4650k`` as committed) share
    their cached evaluations; a cell records its checkpoint's SHA-256, and a different checkpoint under
    the same key is evaluated again (:func:`wcrl.reproduce.chapter4.run_cell`)."""
    base = Path(root).resolve()
    p = run.path.resolve()
    try:
        rel = p.relative_to(base)
    except ValueError as e:
        raise ValueError(f"run {p} is not below the --from folder {base}") from e
    return Path(base.name) / rel


def group(runs: list[Run], key: Callable[[Run], str | None],
          other: str = "a shared-control run (Chapter 4)") -> tuple[dict[str, list[Run]], list[str]]:
    """``({variant: runs}, skipped)``: runs by ``key``; runs with no variant (``other``: why) or no
    checkpoint are skipped (named)."""
    out: dict[str, list[Run]] = {}
    skipped = []
    for r in runs:
        v = key(r)
        if r.checkpoint is None:
            skipped.append(f"{r.name}: no checkpoints/best.pt or last.pt")
        elif v is None:
            skipped.append(f"{r.name}: {other}")
        else:
            out.setdefault(v, []).append(r)
    return out, skipped


def selection_score(train_summary: list[dict]) -> tuple[float, float]:
    """(mean full success, mean episode return) over the ``wst_train`` scenarios sc1 and sc2."""
    rows = [r for r in train_summary if r["scenario"] in ("sc1", "sc2")] or list(train_summary)
    if not rows:
        return float("-inf"), float("-inf")
    return (sum(float(r["full_success"]) for r in rows) / len(rows), sum(float(r["reward"]) for r in rows) / len(rows))


def choose(train_summaries: dict[str, list[dict]]) -> str:
    """The name of the chosen run among ``{run name: its wst_train summary}`` (in path order): the
    highest :func:`selection_score`; ties go to the first. Only training-world numbers enter."""
    best, best_score = None, None
    for name, summary in train_summaries.items():
        s = selection_score(summary)
        if best_score is None or s > best_score:
            best, best_score = name, s
    if best is None:
        raise ValueError("no run to choose from")
    return best
