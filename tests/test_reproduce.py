"""python -m wcrl.reproduce: the table entry points (run in-process, tiny budgets), the Wilson intervals,
the empty hall, and --from (a folder of training runs -> variants, one seed chosen on wst_train)."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import yaml

from wcrl.reproduce import table_3_4, table_3_5, wilson
from wcrl.reproduce.__main__ import all_argvs, main, parser
from wcrl.reproduce.runs import ablation, choose, discover, group, recipe_variant, selection_score
from wcrl.reproduce.stats import frac_ci, mean_std, pct_spread, rate_ci

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def fast_eval(monkeypatch):
    """Evaluations as the tables run them, less the parts no assertion reads: 10 latency samples (not 1000)
    and no trajectory picture."""
    from wcrl.reproduce import chapter3, common

    def fast(*a, overrides=None, **k):
        return common.eval_config(*a, **k, overrides=["eval.latency_samples=10", *(overrides or [])])

    monkeypatch.setattr(chapter3, "eval_config", fast)
    monkeypatch.setattr("wcrl.render.save_world_png", lambda *a, **k: None)


# --- statistics -----------------------------------------------------------------------------------


def test_wilson_known_values():
    assert wilson(8, 10) == pytest.approx((0.4902, 0.9433), abs=5e-4)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=5e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=5e-4)
    assert wilson(88, 100) == pytest.approx((0.8020, 0.9303), abs=5e-4)
    assert wilson(1, 2, z=1.0) == pytest.approx((0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6), abs=1e-12)  # by hand
    assert wilson(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        wilson(11, 10)
    assert rate_ci(88, 100) == "88.0 % [80.2, 93.0]"
    assert frac_ci(12, 100) == "0.12 [0.07, 0.20]"
    assert rate_ci(0, 0) == "-"
    m, s, n = mean_std([0.8, 0.9, 1.0])
    assert (m, n) == (pytest.approx(0.9), 3) and s == pytest.approx(0.1)
    assert pct_spread([0.8, 0.9, 1.0]) == "90.0 ± 10.0 % (n=3)"
    assert pct_spread([0.5]) == "50.0 ± - % (n=1)"


def test_table_builders_show_wilson_intervals(tmp_path):
    row = {"scenario": "sc1", "episodes": 10, "full_success": 0.8, "goal_success": 0.75, "collisions_per_episode": 0.2,
           "time_s": 60.0, "steps": 1200.0, "reward": 10.0}
    t4 = table_3_4({("wst_train", "RL"): [row]}, tmp_path / "t4.md")
    assert "| Sc.1 | RL | 80.0 % [49.0, 94.3] (88.0 %) | 0.20 [0.06, 0.51] (0.12) |" in t4 and "not run" in t4
    assert (tmp_path / "t4.md").read_text() == t4 and "10 episodes per scenario" in t4 and "Wilson" in t4
    t5 = table_3_5({"baseline": [row]}, tmp_path / "t5.md")
    # goal success over the goals: sc1 of wst_train has n subgoals, 10 episodes -> 10 n goals
    from wcrl.sim.world import load_world

    n = 10 * len(load_world("wst_train").scenario("sc1").subgoals)
    assert f"| 75.0 % [{100 * wilson(round(0.75 * n), n)[0]:.1f}, " in t5 and "(93.3 %)" in t5
    # exact counts (from eval_episodes.csv) win over the world file
    exact = table_3_5({"baseline": [row | {"goals_reached": 3, "goals_total": 4}]})
    assert "75.0 % [30.1, 95.4] (93.3 %)" in exact
    assert "over the goals" in t5  # the note says what the interval is over


# --- Chapter 3 tables, in-process -------------------------------------------------------------------


@pytest.mark.slow
def test_table3_4_cli_runs_the_rl_rows_and_reads_the_shipped_dwa_rows(tiny_checkpoint, tmp_path, fast_eval):
    """table3_4 --dwa-from-shipped: the RL and RL(safe) rows evaluated from the checkpoint (one folder per world
    and variant), the DWA rows the stored planner runs of docs/results/planners."""
    text = main(["table3_4", "--checkpoint", str(tiny_checkpoint), "--episodes", "1", "--max-steps", "10",
                 "--dwa-from-shipped", "--out", str(tmp_path)])
    for world in ("wst_train", "wst_unseen"):
        for v in ("rl", "safe"):
            s = json.loads((tmp_path / "table3_4" / f"{world}_{v}" / "eval_summary.json").read_text())["summary"]
            assert [r["episodes"] for r in s] == [1, 1]
        assert not (tmp_path / "table3_4" / f"{world}_dwa").exists()  # not run
    assert (tmp_path / "table3_4.md").read_text() == text
    dwa = json.loads((ROOT / "docs" / "results" / "planners" / "dwa_wst_unseen" / "eval_summary.json").read_text())["summary"]
    row = next(line for line in text.splitlines() if line.startswith("| Sc.1 | DWA |"))
    assert row.split("|")[6].strip().startswith(f"{100 * dwa[0]['full_success']:.1f} % [")
    assert "| Sc.1 | RL | 0.0 % [0.0, 79.3] (88.0 %)" in text  # 10 steps: no episode finishes; 0 of 1


def test_table3_5_cli_from_shipped(tmp_path):
    """table3_5 --from-shipped: the stored evaluations beside the manifest's checkpoints, nothing is run."""
    text = main(["table3_5", "--from-shipped", "--only", "baseline", "dqn", "--out", str(tmp_path)])
    assert (tmp_path / "table3_5.md").read_text() == text
    base = next(line for line in text.splitlines() if line.startswith("| Sc.1 | baseline |"))
    assert base.count("[") == 3  # full success, goal success, collisions
    assert "| Sc.1 | LiDAR | not run" in text


# --- the empty hall ----------------------------------------------------------------------------------


def test_empty_hall_world():
    from wcrl.config import compose
    from wcrl.sim.world import load_world

    w = load_world("empty_hall")
    assert [s.name for s in w.scenarios] == [f"bearing_{b:03d}" for b in range(0, 360, 45)]
    assert w.max_steps == 600 and w.bounds[2] - w.bounds[0] >= 14
    for s in w.scenarios:
        assert (s.start.x, s.start.y, s.start.yaw) == (7.0, 7.0, 0.0)
        (gx, gy), = s.subgoals
        assert math.dist((gx, gy), (7, 7)) == pytest.approx(4.0, abs=1e-3)
        bearing = math.degrees(math.atan2(gy - 7, gx - 7)) % 360
        assert bearing == pytest.approx(int(s.name[-3:]), abs=1e-2)
        assert list(s.path) == [(7.0, 7.0), (gx, gy)]
    assert compose("evaluate", ["world=empty_hall", "checkpoint=x"]).world.name == "empty_hall"


@pytest.mark.slow
def test_hall_cli(tiny_checkpoint, tmp_path, fast_eval):
    text = main(["hall", "--checkpoint", str(tiny_checkpoint), "--episodes", "1", "--max-steps", "10", "--out", str(tmp_path)])
    assert (tmp_path / "hall.md").read_text() == text
    rows = [line for line in text.splitlines() if line.startswith("| ") and " deg |" in line]
    assert [r.split("|")[1].strip() for r in rows] == [f"{b:03d} deg" for b in range(0, 360, 45)]
    assert "| **overall** | **0.0 % [0.0, 32.4]** |" in text and "misses the >= 90 % target" in text
    s = json.loads((tmp_path / "hall" / "eval_summary.json").read_text())["summary"]
    assert len(s) == 8 and {r["world"] for r in s} == {"empty_hall"}


# --- --from: a folder of training runs ---------------------------------------------------------------


def _config_of(checkpoint) -> dict:
    import torch

    return yaml.safe_load(torch.load(checkpoint, weights_only=False, map_location="cpu")["config"])


def _fake_run(root: Path, rel: str, cfg: dict, checkpoint: Path | None, name="best.pt", overrides=()) -> Path:
    run = root / rel
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(list(overrides)))
    (run / "checkpoints").mkdir()
    if checkpoint is not None:
        shutil.copy(checkpoint, run / "checkpoints" / name)
    return run


@pytest.mark.slow
def test_variants_from_run_configs(tmp_path):
    from omegaconf import OmegaConf

    from wcrl.config import compose

    def cfg(*ov):
        return yaml.safe_load(OmegaConf.to_yaml(compose("train", list(ov))))

    base = cfg()
    runs = {
        "a": _fake_run(tmp_path, "a", base, None),
        "lidar": _fake_run(tmp_path, "lidar", cfg("sensors=lidar"), None),
        "no_imu": _fake_run(tmp_path, "no_imu", cfg("sensors=no_imu"), None),
        "h2": _fake_run(tmp_path, "h2", cfg("sensors=history2"), None),
        "dqn": _fake_run(tmp_path, "dqn", cfg("algo=dqn"), None),
        "ov": _fake_run(tmp_path, "ov", base, None, overrides=["seed=3", "sensors=lidar"]),  # the override names it
        "gen": _fake_run(tmp_path, "gen", base | {"train": base["train"] | {"worlds": {"wst_train": 1, "wst_unseen": 1}}}, None),
        "sc": _fake_run(tmp_path, "sc", cfg("task=shared_control", "algo=uc_sac"), None),
    }
    found = {r.name: r for r in discover(tmp_path)}
    assert sorted(found) == sorted(runs)
    assert {n: ablation(r) for n, r in found.items()} == {"a": "baseline", "lidar": "lidar", "no_imu": "no_imu", "h2": "history2",
                                                         "dqn": "dqn", "ov": "lidar", "gen": "baseline", "sc": None}
    assert recipe_variant(found["gen"]) == "generalist" and recipe_variant(found["a"]) == "baseline"
    assert recipe_variant(found["lidar"]) == "baseline, lidar"
    groups, skipped = group(list(found.values()), ablation)
    assert groups == {} and len(skipped) == len(runs)  # no checkpoints: every run is skipped, each named
    with pytest.raises(FileNotFoundError, match="no training run"):
        discover(tmp_path / "a" / "checkpoints")


def test_the_chosen_seed_is_the_best_on_the_training_world():
    def s(sc1, sc2, reward):
        return [{"scenario": "sc1", "full_success": sc1, "reward": reward}, {"scenario": "sc2", "full_success": sc2, "reward": reward}]

    assert selection_score(s(1.0, 0.5, 3.0)) == (0.75, 3.0)
    assert choose({"s0": s(0.9, 0.1, 100.0), "s1": s(0.6, 0.6, 0.0), "s2": s(0.2, 0.3, 500.0)}) == "s1"
    assert choose({"s0": s(0.5, 0.5, 1.0), "s1": s(0.5, 0.5, 2.0)}) == "s1"  # tie: the higher return
    assert choose({"s0": s(0.5, 0.5, 1.0), "s1": s(0.5, 0.5, 1.0)}) == "s0"  # full tie: the first


@pytest.mark.slow
def test_table3_5_from_a_multirun_folder(tiny_checkpoint, tmp_path, fast_eval):
    """Two seeds of the baseline (best.pt in one, only last.pt in the other) and one LiDAR run (by its
    override) under multirun/train/sac/<date>/, a shared-control run and a run without a checkpoint:
    each seed evaluated, one chosen per variant, the spread over seeds reported."""
    cfg = _config_of(tiny_checkpoint)
    sweep = tmp_path / "multirun" / "train" / "sac" / "2026-01-01_00-00-00"
    _fake_run(sweep, "0_seed0", cfg | {"seed": 0}, tiny_checkpoint, overrides=["seed=0", "sensors=sonar"])
    _fake_run(sweep, "1_seed1", cfg | {"seed": 1}, tiny_checkpoint, name="last.pt", overrides=["seed=1", "sensors=sonar"])
    _fake_run(sweep, "2_seed0", cfg | {"seed": 0}, tiny_checkpoint, overrides=["seed=0", "sensors=lidar"])
    _fake_run(sweep, "3_seed0", cfg | {"task": cfg["task"] | {"reward": {"mode": "shared_control"}}}, tiny_checkpoint)
    _fake_run(sweep, "4_seed0", cfg, None)
    out = tmp_path / "out"
    text = main(["table3_5", "--from", str(tmp_path / "multirun"), "--episodes", "1", "--max-steps", "5", "--out", str(out)])
    assert (out / "table3_5.md").read_text() == text
    for run in ("0_seed0", "1_seed1"):
        assert (out / "table3_5" / "runs" / "baseline" / run / "wst_train" / "eval_summary.json").is_file()
    assert (out / "table3_5" / "runs" / "lidar" / "2_seed0" / "wst_train").is_dir()
    assert "| Sc.1 | baseline | 0.0 % [0.0, 79.3]" in text and "| Sc.1 | LiDAR | 0.0 % [0.0, 79.3]" in text
    assert "| Sc.1 | +2 past | not run" in text
    spread = next(line for line in text.splitlines() if line.startswith("| baseline | 2 |"))
    assert "0.0 ± 0.0 % (n=2); per seed: 0, 0" in spread and "(seed " in spread
    assert "| lidar | 1 |" in text and "shared-control run" in text and "no checkpoints/best.pt or last.pt" in text


@pytest.mark.slow
def test_table3_4_from_a_single_run_dir(tiny_checkpoint, tmp_path, fast_eval):
    run = _fake_run(tmp_path / "runs", "r", _config_of(tiny_checkpoint), tiny_checkpoint)
    text = main(["table3_4", "--from", str(run), "--episodes", "1", "--max-steps", "5", "--dwa-from-shipped", "--out", str(tmp_path)])
    assert "### baseline: r (seed 0), chosen of 1" in text and "### Spread over seeds" in text
    for w in ("wst_train", "wst_unseen"):
        assert (tmp_path / "table3_4" / "runs" / "baseline" / "r" / w / "eval_summary.json").is_file()
        assert (tmp_path / "table3_4" / "runs" / "baseline" / "r" / f"{w}_safe" / "eval_summary.json").is_file()
    assert "| Sc.1 | RL(safe) | 0.0 % [0.0, 79.3]" in text


@pytest.mark.slow
def test_hall_from_a_run_dir(tiny_checkpoint, tmp_path, fast_eval):
    """hall --from: each run evaluated on wst_train (to choose) and in the hall; the chosen run's bearings and
    the spread of the overall hall success over the seeds."""
    run = _fake_run(tmp_path / "runs", "0_seed0", _config_of(tiny_checkpoint) | {"seed": 0}, tiny_checkpoint)
    text = main(["hall", "--from", str(run), "--episodes", "1", "--max-steps", "5", "--out", str(tmp_path)])
    assert "### baseline: 0_seed0 (seed 0), chosen of 1" in text and "| **overall** | **0.0 % [0.0, 32.4]** |" in text
    assert "| baseline | 1 | 0_seed0 (seed 0) | 0.0 ± - % (n=1); per seed: 0 |" in text
    for w in ("wst_train", "empty_hall"):
        assert (tmp_path / "hall" / "runs" / "baseline" / "0_seed0" / w / "eval_summary.json").is_file()


def test_cli_usage_errors(tmp_path):
    with pytest.raises(SystemExit):
        main(["table3_4", "--from", str(tmp_path), "--checkpoint", "x.pt"])
    with pytest.raises(SystemExit):
        main(["table9"])
    with pytest.raises(FileNotFoundError, match="no training run"):
        main(["table3_5", "--from", str(tmp_path)])
    with pytest.raises(FileNotFoundError, match="no such folder"):
        main(["hall", "--from", str(tmp_path / "nothing")])


def test_all_runs_every_table_with_its_options():
    args = parser().parse_args(["all", "--episodes", "3", "--out", "/tmp/o", "--from-shipped", "--skip", "fig4_3"])
    argvs = {a[0]: a for a in all_argvs(args)}
    assert list(argvs) == ["table3_4", "table3_5", "hall", "table4", "table5_5"]
    assert argvs["table3_4"] == ["table3_4", "--episodes", "3", "--out", "/tmp/o", "--from-shipped"]
    assert argvs["hall"] == ["hall", "--episodes", "3", "--out", "/tmp/o"]
    assert argvs["table4"] == ["table4", "--episodes", "3", "--out", "/tmp/o/ch4/user4650k"]
    assert argvs["table5_5"] == ["table5_5", "--episodes", "3", "--out", "/tmp/o/ch5"]
    for a in argvs.values():
        parser().parse_args(a)  # each is a valid command line


# --- Chapter 4 tables ----------------------------------------------------------------------------------


def _shared_rows():
    from wcrl.evaluate_shared import _fresh, _row

    a = _fresh() | {"steps": 10, "psi": 5.0, "clear": 10 * 0.5, "reward": 3.0}
    b = _fresh() | {"steps": 30, "psi": 30.0, "clear": 30 * 0.1, "reward": -1.0}
    return [_row(0, a, 11, 11, False, 100, 0.05), _row(1, b, 3, 11, True, 100, 0.05)]


def test_chapter4_tables_from_cells(tmp_path):
    from wcrl.evaluate_shared import summarise
    from wcrl.reproduce.chapter4 import TABLE_4_1, cell_path, table_4_1, table_4_2, table_4_3, table_risk

    cells = tmp_path / "cells"
    cells.mkdir()
    rows = _shared_rows()
    s = summarise(rows, "none", "laggy")
    eps = [{k: v for k, v in r.items() if k not in ("xy", "crash_xy")} for r in rows]
    cell_path(cells, "none", "laggy").write_text(json.dumps({"summary": s, "episodes": eps}))
    sr, cr = rate_ci(14, 22), rate_ci(1, 2)  # 14 of 22 goals; 1 of 2 episodes crashed
    t1 = table_4_1(cells, {"none": "none", "laggy": "uc_sac_laggy"})
    none_row = next(line for line in t1.splitlines() if line.startswith("| none"))
    assert f"{sr} ({100 * TABLE_4_1['none'][2]:.0f} %)" in none_row
    assert "not run (93 %)" in none_row  # optimal was not evaluated
    t2 = table_4_2(cells, {"no assistance": "none"})
    assert f"{sr} / {cr} / {s['step_ratio']:.2f} (23 % / 100 % / 0.24)" in t2
    assert f"| laggy | risk-aware | {sr} | {cr} |" in table_risk(cells, "none", "other")
    t3 = table_4_3(cells, {"DLAFF (sonar)": "none"})
    assert f"{sr} / {cr} (20 % / 100 %)" in t3
    # a cell without its episodes: the interval over 11 goals per episode (the combined scenario)
    cell_path(cells, "none", "shaky").write_text(json.dumps({"summary": s}))
    assert rate_ci(round(s["success_rate"] * 22), 22) in table_4_1(cells, {"none": "none"})


def test_table4_cli_from_cached_cells(tmp_path, monkeypatch):
    """table4 --only table4_3 with every cell cached: the table is written, nothing is evaluated, and the
    provenance of the (here: stand-in) shipped model gets the summary."""
    from wcrl.evaluate_shared import summarise
    from wcrl.reproduce import chapter4

    pol = tmp_path / "pol"
    pol.mkdir()
    (pol / "provenance.json").write_text("{}")
    shipped = ("uc_sac_laggy", "uc_sac_laggy_footprint", "uc_sac_laggy_norisk", chapter4.IMMINENT.format(user="laggy"))
    monkeypatch.setattr(chapter4, "load_manifest", lambda path: {v: str(pol / "policy.pt") for v in shipped})
    out = tmp_path / "ch4"
    s = summarise(_shared_rows(), "x", "u")
    for v in ("none", *shipped, "dlaff_sonar", "dlaff_lidar"):
        for u in chapter4.USERS:
            chapter4.cell_path(out / "cells", v, u).parent.mkdir(parents=True, exist_ok=True)
            chapter4.cell_path(out / "cells", v, u).write_text(json.dumps({"summary": s, "episodes": []}))
    texts = main(["table4", "--only", "table4_3", "--out", str(out), "--from", "manifest"])
    assert set(texts) == {"table4_3"} and (out / "table4_3.md").read_text().endswith(texts["table4_3"])
    assert "Wilson" in (out / "table4_3.md").read_text()
    shared = json.loads((pol / "provenance.json").read_text())["evaluation_shared"]
    assert shared["command"] == "python -m wcrl.reproduce table4"
    assert shared["user_model"] is None  # cells of before the settings were recorded: no user model known


def test_fig4_3_and_table5_5_tables():
    from wcrl.reproduce.chapter4 import counts, fig4_3_table
    from wcrl.reproduce.chapter5 import table_5_5

    s = {"episodes": 2, "success_rate": 0.5, "crash_rate": 0.5, "steps": 20.0, "reward": 1.0} | counts(_shared_rows())
    text = fig4_3_table({"laggy": [(0.55, s)]}, 2, 0)
    assert f"| laggy | p=0.55 | {rate_ci(14, 22)} | {rate_ci(1, 2)} | 20 | 1.0 |" in text
    row = s | {"assist": "unassisted", "time_s": 1.0, "episode_time_s": 1.0, "clearance_m": 0.3, "agreeability": 1.0}
    t = table_5_5([row], 2, 0)
    assert f"| unassisted | {frac_ci(1, 2)} (4.77) |" in t and rate_ci(14, 22) in t


def test_old_module_names_still_import():
    import wcrl.reproduce_shared as rs
    from wcrl.reproduce import TABLE_3_4, TABLE_3_5, eval_config, fmt, load_manifest  # noqa: F401

    assert rs.TABLE_4_1["none"][0] == 0.93 and callable(rs.table_4_2)
    assert not (ROOT / "scripts" / "table3_4.py").exists() and not (ROOT / "scripts" / "table4.py").exists()


@pytest.mark.slow
def test_select_chooses_a_checkpoint_on_the_training_world(tiny_checkpoint, tmp_path):
    """python -m wcrl.reproduce select: every candidate of a run is scored on wst_train only."""
    import shutil

    from wcrl.reproduce.__main__ import main

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for name in ("best.pt", "last.pt", "step_100.pt"):
        shutil.copy(tiny_checkpoint, run / "checkpoints" / name)
    out = main(["select", "--run", str(run), "--episodes", "1", "--max-steps", "20"])
    assert [r["checkpoint"].rsplit("/", 1)[1] for r in out["rows"]] == ["best.pt", "last.pt", "step_100.pt"]
    assert out["chosen"].endswith("best.pt")  # equal scores: the first
    assert "| best.pt |" in (run / "select.md").read_text()
    assert all("wst_unseen" not in p.name for p in (run / "select").iterdir())


def test_select_window_and_reuse_of_scored_candidates(tmp_path, monkeypatch):
    """--from-step leaves out the step files before the window (best.pt and last.pt stay); a second
    selection reuses each candidate's evaluation and scores again only a file that changed."""
    import wcrl.evaluate
    from wcrl.reproduce.__main__ import main

    calls = []

    def fake(cfg, out_dir):
        calls.append(Path(cfg.checkpoint).name)
        full = 1.0 if Path(cfg.checkpoint).name == "step_200.pt" else 0.0
        summary = [{"scenario": sc, "full_success": full, "goal_success": full, "reward": 1.0} for sc in ("sc1", "sc2")]
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "eval_summary.json").write_text(json.dumps({"summary": summary, "latency": {}}))
        return {"summary": summary, "latency": {}}

    monkeypatch.setattr(wcrl.evaluate, "evaluate", fake)
    ck = tmp_path / "run" / "checkpoints"
    ck.mkdir(parents=True)
    for name in ("best.pt", "last.pt", "step_50.pt", "step_100.pt", "step_200.pt"):
        (ck / name).write_bytes(name.encode())
    args = ["select", "--run", str(tmp_path / "run"), "--episodes", "3", "--from-step", "100"]
    out = main(args)
    assert calls == ["best.pt", "last.pt", "step_100.pt", "step_200.pt"]
    assert out["chosen"].endswith("step_200.pt") and out["from_step"] == 100
    assert "step files from 100" in (tmp_path / "run" / "select.md").read_text()
    (ck / "last.pt").write_bytes(b"a newer last state")
    calls.clear()
    assert main(args)["chosen"].endswith("step_200.pt")
    assert calls == ["last.pt"]  # the others were scored on the same files with the same settings
    calls.clear()
    main([*args[:4], "4", *args[5:]])  # other settings: all again
    assert len(calls) == 4


def test_table5_5_assist_takes_manifest_names_and_checkpoint_paths(tmp_path):
    from wcrl.reproduce.chapter5 import assist_row
    ckpt = tmp_path / "uc_sac_laggy_footprint_dr_s0" / "checkpoints" / "best.pt"
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"x")
    manifest = {"uc_sac_laggy_dr": "policies/uc_sac_laggy_dr/policy.pt"}
    assert assist_row("none", manifest) == ("none", "none")
    assert assist_row("uc_sac_laggy_dr", manifest)[1].endswith("policies/uc_sac_laggy_dr/policy.pt")
    assert assist_row(str(ckpt), manifest) == ("uc_sac_laggy_footprint_dr_s0", str(ckpt))
    with pytest.raises(SystemExit, match="no_such_model"):
        assist_row("no_such_model", manifest)


def test_fig4_3_levels_cached_with_their_settings(tmp_path, monkeypatch):
    """A cached Fig. 4.3 level is reused only with the same episodes and user model: a level of an older
    sweep (another episode count) is run again, and records what it was run with."""
    from wcrl import evaluate_shared
    from wcrl.reproduce import chapter4

    calls = []

    def fake(cfg, user, label=None):
        calls.append(int(cfg.eval.episodes))
        return {"episodes": int(cfg.eval.episodes), "success_rate": 0.5, "crash_rate": 0.5, "step_ratio": 0.3,
                "steps": 10.0, "reward": 1.0}, _shared_rows()

    monkeypatch.setattr(evaluate_shared, "evaluate_user", fake)
    monkeypatch.setattr(chapter4, "SWEEP", {"laggy": ("p", (0.55,))})
    monkeypatch.setattr(chapter4, "_plot_sweep", lambda *a, **k: None)
    args = ["fig4_3", "--num-envs", "1", "--out", str(tmp_path)]
    main([*args, "--episodes", "2"])
    main([*args, "--episodes", "2"])
    assert calls == [2]  # cached
    level = json.loads((tmp_path / "sweep" / "laggy_p0.55.json").read_text())
    assert level["settings"]["episodes"] == 2 and level["settings"]["user_model"] == "policies/generalist/policy.pt"
    main([*args, "--episodes", "3"])
    assert calls == [2, 3]  # other settings: run again
    assert "| laggy | p=0.55 |" in (tmp_path / "fig4_3.md").read_text()


def test_fig4_3_noise_free_level_evaluated_once(tmp_path, monkeypatch):
    """Level 0 is the same noise-free user for every noise model: the sweep evaluates it once and the
    three curves share it."""
    from wcrl import evaluate_shared
    from wcrl.reproduce import chapter4

    calls = []

    def fake(cfg, user, label=None):
        calls.append(label)
        return {"episodes": int(cfg.eval.episodes), "success_rate": 0.5, "crash_rate": 0.5, "step_ratio": 0.3,
                "steps": 10.0, "reward": 1.0}, _shared_rows()

    monkeypatch.setattr(evaluate_shared, "evaluate_user", fake)
    monkeypatch.setattr(chapter4, "SWEEP", {"laggy": ("p", (0.0, 0.55)), "shaky": ("sigma", (0.0,)),
                                            "twitchy": ("p", (0.0, 0.45))})
    monkeypatch.setattr(chapter4, "_plot_sweep", lambda *a, **k: None)
    main(["fig4_3", "--num-envs", "1", "--out", str(tmp_path), "--episodes", "2"])
    assert calls == ["laggy p=0", "laggy p=0.55", "twitchy p=0.45"]
    text = (tmp_path / "fig4_3.md").read_text()
    assert "| shaky | sigma=0 |" in text and "| twitchy | p=0 |" in text
