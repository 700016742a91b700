"""Evaluation: the Sec. 3.5.2 safety mechanism, the metrics tables, the Chapter 3 table builders."""
from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict

from wcrl.config import compose
from wcrl.reproduce import table_3_4, table_3_5
from wcrl.safety import SafetyFilter
from wcrl.sim.robot import RobotParams
from wcrl.sim.sensors import RangeSensorConfig, build_layout

LAYOUT = build_layout("sonar", RangeSensorConfig(), RobotParams())
# default layout: 0 front (0 deg), 1/2 front +-30, 3/4 front +-60, then pairs of side sonars (+90 left, -90 right)


def _filtered(sonar_idx_close: int, action):
    f = SafetyFilter(LAYOUT, 0.67, 1.3, threshold=0.25)
    sonar = torch.full((11,), 3.0)
    sonar[sonar_idx_close] = 0.1
    td = f(TensorDict({"sonar": sonar, "action": torch.tensor(action)}, []))
    return td["action"], bool(td["safety_stop"])


def test_safety_stops_forward_motion_into_a_front_obstacle():
    action, stop = _filtered(0, [0.8, 0.0])
    assert stop and torch.equal(action, torch.zeros(2))


def test_safety_lets_the_chair_back_away_or_turn_in_place():
    action, stop = _filtered(0, [-0.5, 0.0])
    assert not stop and torch.equal(action, torch.tensor([-0.5, 0.0]))
    action, stop = _filtered(0, [0.0, 1.0])  # the front mount moves sideways, not toward the wall
    assert not stop


def test_safety_side_sonar_blocks_turning_into_the_wall_only():
    left = 5  # first side pair: +90 deg (left)
    assert LAYOUT.mounts[left][2] == pytest.approx(torch.pi / 2)
    assert not _filtered(left, [0.6, 0.0])[1]  # driving straight past a wall is fine
    assert _filtered(left, [0.0, 1.0])[1]  # turning left swings the front-left mount into it
    assert not _filtered(left, [0.0, -1.0])[1]


def test_safety_batched():
    f = SafetyFilter(LAYOUT, 0.67, 1.3, threshold=0.25)
    sonar = torch.full((3, 11), 3.0)
    sonar[1, 0] = 0.1
    td = f(TensorDict({"sonar": sonar, "action": torch.tensor([[0.5, 0.0]] * 3)}, [3]))
    assert td["safety_stop"].squeeze(-1).tolist() == [False, True, False]


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from wcrl.train import train

    run = tmp_path_factory.mktemp("run")
    cfg = compose("train", ["train.total_steps=200", "train.init_random_steps=100", "train.batch_size=32", "train.buffer_size=1000",
                            "train.num_envs=2", "train.frames_per_batch=20", "train.eval_every=200", "train.eval_episodes=1",
                            "train.checkpoint_every=200", "world.max_steps=50", "train.progress_bar=false"])
    train(cfg, run)
    return run / "checkpoints" / "best.pt"


@pytest.mark.parametrize("safety", [False, True])
def test_evaluate_writes_tables(tiny_checkpoint, tmp_path, safety):
    from wcrl.evaluate import evaluate

    cfg = compose("evaluate", [f"checkpoint={tiny_checkpoint}", "eval.episodes=2", "eval.max_steps=40", "eval.latency_samples=50",
                               f"eval.safety={str(safety).lower()}", "world=wst_unseen"])
    out = evaluate(cfg, tmp_path)
    assert [r["scenario"] for r in out["summary"]] == ["path1", "path2"]
    assert all(r["episodes"] == 2 and 0 <= r["goal_success"] <= 1 for r in out["summary"])
    assert out["summary"][0]["policy"] == ("sac(safe)" if safety else "sac")
    assert out["latency"]["p99_ms"] >= out["latency"]["p50_ms"] > 0
    saved = json.loads((tmp_path / "eval_summary.json").read_text())
    assert saved["summary"] == json.loads(json.dumps(out["summary"]))
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    assert len((tmp_path / "eval_episodes.csv").read_text().splitlines()) == 1 + 4


def test_table_builders(tmp_path):
    row = {"scenario": "sc1", "full_success": 0.5, "goal_success": 0.75, "collisions_per_episode": 0.25, "time_s": 60.0,
           "steps": 1200.0, "reward": 10.0}
    t4 = table_3_4({("wst_train", "RL"): [row]}, tmp_path / "t4.md")
    assert "50.0% (88.0%)" in t4 and "not run" in t4
    t5 = table_3_5({"baseline": [row]}, tmp_path / "t5.md")
    assert "75.0% (93.3%)" in t5 and (tmp_path / "t5.md").exists()


def test_ship_policy_reevaluate_updates_only_the_evaluation(tiny_checkpoint, tmp_path):
    """scripts/ship_policy.py --reevaluate: the stored evaluation is re-run with more episodes; the
    rest of the provenance is kept, and a folder that is not a shipped policy is a clear error."""
    import importlib.util
    import shutil
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("ship_policy", Path(__file__).resolve().parents[1] / "scripts" / "ship_policy.py")
    ship = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship)
    dest = tmp_path / "tiny"
    dest.mkdir()
    shutil.copy(tiny_checkpoint, dest / "policy.pt")
    old = {"name": "tiny", "command": "python -m wcrl.train ...", "evaluation": {"wst_unseen": {"episodes": 1, "summary": []}}}
    (dest / "provenance.json").write_text(json.dumps(old))
    prov = ship.main(["--reevaluate", str(dest), "--worlds", "wst_train", "--episodes", "2", "--max-steps", "30"])
    saved = json.loads((dest / "provenance.json").read_text())
    assert json.dumps(saved) == json.dumps(prov) and saved["command"] == old["command"]
    assert saved["evaluation"]["wst_unseen"] == old["evaluation"]["wst_unseen"]  # other worlds kept
    new = saved["evaluation"]["wst_train"]
    assert new["episodes"] == 2 and new["max_steps"] == 30 and [r["scenario"] for r in new["summary"]] == ["sc1", "sc2"]
    assert json.dumps(json.loads((dest / "eval_wst_train" / "eval_summary.json").read_text())["summary"]) == json.dumps(new["summary"])
    with pytest.raises(FileNotFoundError, match="not a shipped policy"):
        ship.main(["--reevaluate", str(tmp_path / "nothing"), "--episodes", "1"])


def test_segment_success_script(tiny_checkpoint, tmp_path):
    """scripts/segment_success.py: one row per subgoal of the scenario, rates that add up to 1, the
    training starts forced to that subgoal; a scenario without training starts is refused."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("segment_success", Path(__file__).resolve().parents[1] / "scripts" / "segment_success.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.main([str(tiny_checkpoint), "--scenario", "sc2", "--episodes", "2", "--max-steps", "15", "--draw", str(tmp_path / "d")])
    assert [r["subgoal"] for r in rows] == [0, 1, 2, 3, 4] and [r["task"] for r in rows] == [7, 8, 9, 10, 11]
    assert sorted(p.name for p in (tmp_path / "d").glob("*.png")) == [f"segment_{k}.png" for k in range(5)]
    for r in rows:
        assert abs(r["reached"] + r["crash"] + r["other"] - 1.0) < 1e-9 and r["episodes"] == 2
    with pytest.raises(SystemExit, match="not a training scenario"):
        mod.main([str(tiny_checkpoint), "--scenario", "combined", "--episodes", "1"])


def test_handover_states_script(tiny_checkpoint, capsys):
    """scripts/handover_states.py: whole-scenario runs list one hand-over per subgoal reached (none after the
    last), and episodes started from given hand-over poses start there: a pose inside subgoal k's circle
    reaches it at once, from the pool, every time; the scripted driver from given poses."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("handover_states", Path(__file__).resolve().parents[1] / "scripts" / "handover_states.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    runs, n_goals = mod.whole_runs(str(tiny_checkpoint), "sc2", 2, seed=3)
    assert n_goals == 5 and len(runs) == 2
    for r in runs:
        assert r["outcome"] in ("success", "crash", "stopped") and 0 <= r["goals"] <= n_goals
        assert len(r["handovers"]) == min(r["goals"], n_goals - 1)
    at_goal = (10.45, 5.8, -1.5708)  # subgoal 1 of sc2 (corridor 2, heading south)
    row = mod.from_handover(str(tiny_checkpoint), "sc2", n_goals, 1, [at_goal], episodes=2, max_steps=5, seed=0)
    assert row["reached"] == 1.0 and row["from_pool"] == 2
    far = (8.85, 5.5, 1.5708)  # corridor 1, 2.3 m from subgoal 1 behind the block: not in 5 steps
    row = mod.from_handover(str(tiny_checkpoint), "sc2", n_goals, 1, [far], episodes=1, max_steps=5, seed=0)
    assert row["reached"] == 0.0 and row["from_pool"] == 1
    # --from-pose: the same from the command line (yaw in degrees), no whole runs
    out = mod.main([str(tiny_checkpoint), "--from-pose", "10.45,5.8,-90", "--subgoal", "1", "--from-handover", "2",
                    "--max-steps", "5"])
    assert out["from_pose"]["reached"] == 1.0 and out["from_pose"]["episodes"] == 2
    # --scripted: the privileged path follower leaves the lift from its turn point, not from where the
    # policies hand over to subgoal 11 (on the door's axis, 0.44 m short of it: no turn fits there)
    out = mod.main([str(tiny_checkpoint), "--from-pose", "14.88,2.74,-10", "--from-pose", "14.44,2.97,5", "--subgoal", "4",
                    "--from-handover", "2", "--max-steps", "400", "--scripted"])
    assert out["from_pose"]["reached"] == 0.5 and out["from_pose"]["crash"] == 0.5
    for bad, why in ((["--from-pose", "10.45,5.8", "--subgoal", "1"], "takes X,Y,YAW_DEG"),
                     (["--from-pose", "10.45,5.8,0", "--subgoal", "5"], "needs --subgoal K with 0 < K < 5")):
        with pytest.raises(SystemExit):
            mod.main([str(tiny_checkpoint), *bad])
        assert why in capsys.readouterr().err


def test_scan_checkpoints_script(tiny_checkpoint, tmp_path, monkeypatch):
    """scripts/scan_checkpoints.py: every step_<N>.pt in step order, the same start poses for each (same
    weights -> same figures), results cached so a re-run evaluates nothing new; no snapshots is refused."""
    import importlib.util
    import shutil
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("scan_checkpoints", Path(__file__).resolve().parents[1] / "scripts" / "scan_checkpoints.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ck = tmp_path / "run" / "checkpoints"
    ck.mkdir(parents=True)
    for n in (1000, 200):
        shutil.copy(tiny_checkpoint, ck / f"step_{n}.pt")
    rows = mod.main([str(tmp_path / "run"), "--scenarios", "sc1", "sc2", "--episodes", "2"])
    assert [r["file"] for r in rows] == ["step_200.pt", "step_1000.pt"]  # numeric, not lexical, order
    assert rows[0]["results"] == rows[1]["results"]
    for r in rows:
        assert set(r["results"]) == {"sc1", "sc2"}
        for v in r["results"].values():
            assert 0.0 <= v["full_success"] <= v["goal_success"] <= 1.0 and v["collisions"] >= 0
    assert (ck / "scan.json").is_file()

    def boom(*a, **k):
        raise AssertionError("cached results were evaluated again")

    monkeypatch.setattr(mod, "scan_one", boom)
    assert mod.main([str(tmp_path / "run"), "--episodes", "2"]) == rows
    with pytest.raises(SystemExit, match="no step_<N>.pt checkpoints"):
        mod.main([str(tmp_path), "--episodes", "1"])


def test_policy_trained_with_reset_weights_evaluates_on_another_world(tiny_checkpoint, tmp_path):
    """A checkpoint trained with train_scenario_weights / train_subgoal_weights (names of the training
    world's scenarios) loads on the unseen world: those training-only weights are dropped there, kept
    on the training world."""
    from omegaconf import OmegaConf

    from wcrl.evaluate import load_policy, policy_config

    ckpt = torch.load(tiny_checkpoint, weights_only=True)
    cfg = OmegaConf.create(ckpt["config"])
    cfg.task.task.train_scenario_weights = {"sc1": 1, "sc2": 2}
    cfg.task.task.train_subgoal_weights = {"sc2": [4, 1, 1, 3, 1]}
    ckpt["config"] = OmegaConf.to_yaml(cfg)
    path = tmp_path / "weighted.pt"
    torch.save(ckpt, path)
    unseen = compose("evaluate", ["checkpoint=x", "world=wst_unseen"]).world
    env, policy, pcfg = load_policy(path, unseen, {"reset_mode": "eval"})
    try:
        assert pcfg.task.task.train_scenario_weights is None and pcfg.task.task.train_subgoal_weights is None
        env.base_env.set_scenario("path1")
        td = env.reset()
        assert policy(td)["action"].shape[-1] == 2
    finally:
        env.close()
    same = policy_config(ckpt, compose("evaluate", ["checkpoint=x", "world=wst_train"]).world)
    assert dict(same.task.task.train_scenario_weights) == {"sc1": 1, "sc2": 2}


def test_ship_policy_writes_nothing_until_the_evaluation_succeeds(tiny_checkpoint, tmp_path, monkeypatch):
    """scripts/ship_policy.py: a shipment lands in <policies>/<name>/ with provenance and manifest entry;
    a second one whose evaluation fails leaves the first exactly as it was (no staging folder left)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("ship_policy", Path(__file__).resolve().parents[1] / "scripts" / "ship_policy.py")
    ship = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship)
    import shutil

    pol = tmp_path / "policies"
    run = tmp_path / "run"
    shutil.copytree(tiny_checkpoint.parent, run / "checkpoints")
    other = torch.load(tiny_checkpoint, weights_only=True)
    other["step"] = 999  # a different checkpoint: its policy.pt would differ from the first shipment's
    torch.save(other, run / "checkpoints" / "other.pt")
    args = ["--run", str(run), "--name", "tiny", "--variant", "tiny", "--command", "python -m wcrl.train ...", "--commit", "abc",
            "--wall-clock-s", "1", "--worlds", "wst_train", "--episodes", "1", "--max-steps", "20", "--policies-dir", str(pol)]
    prov = ship.main(args)
    dest = pol / "tiny"
    assert prov["name"] == "tiny" and (dest / "eval_wst_train" / "eval_summary.md").is_file()
    assert json.loads((dest / "provenance.json").read_text())["commit"] == "abc"
    assert "tiny:" in (pol / "manifest.yaml").read_text()
    before = {p.relative_to(dest): p.read_bytes() for p in dest.rglob("*") if p.is_file()}

    def fail(*a, **k):
        raise RuntimeError("evaluation failed")

    monkeypatch.setattr(ship, "evaluate_shipped", fail)
    with pytest.raises(RuntimeError, match="evaluation failed"):
        ship.main([*args[:9], "def", *args[10:], "--which", "other.pt"])
    assert {p.relative_to(dest): p.read_bytes() for p in dest.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in pol.iterdir()) == ["manifest.yaml", "tiny"]


def test_turn_window_script():
    """scripts/turn_window.py: the lift's 180-degree turn fits around its turn point and not where the
    policy hands over to subgoal 11 (0.44 m short of it), the clockwise turn on the mirror spot; bad
    arguments are refused."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("turn_window", Path(__file__).resolve().parents[1] / "scripts" / "turn_window.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--at", "14.8,2.75", "--half", "0.02", "--from", "-10", "--to", "184", "--step", "8"])
    assert out["feasible"] == out["cells"] == 9
    out = mod.main(["--at", "14.44,2.97", "--half", "0.02", "--from", "-10", "--to", "184", "--step", "8"])
    assert out["feasible"] == 0 and "x" not in out
    with pytest.raises(SystemExit):
        mod.main(["--at", "14.8", "--from", "0", "--to", "90"])
    # the clockwise turn fits on the mirror spot north of the door's centre line, not on the CCW one;
    # the spot is bound by contact: contact alone (--crash-range 0) gives the same cells here
    cw = ["--half", "0.02", "--from", "10", "--to", "-184", "--step", "8"]
    assert mod.main(["--at", "14.8,3.15"] + cw)["feasible"] == 9
    assert mod.main(["--at", "14.8,2.75"] + cw)["feasible"] == 0
    assert mod.main(["--at", "14.8,3.15", "--crash-range", "0"] + cw)["feasible"] == 9
    with pytest.raises(SystemExit):
        mod.main(["--at", "14.8,2.75", "--from", "0", "--to", "90", "--crash-range", "-1"])


def test_table3_4_script_runs_the_rl_rows_and_reads_the_shipped_dwa_rows(tiny_checkpoint, tmp_path):
    """scripts/table3_4.py --dwa-from-shipped: the RL and RL(safe) rows evaluated from the checkpoint (one
    folder per world and variant), the DWA rows the stored planner runs of docs/results/planners."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("table3_4", root / "scripts" / "table3_4.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = mod.main(["--checkpoint", str(tiny_checkpoint), "--episodes", "1", "--max-steps", "10",
                     "--dwa-from-shipped", "--out", str(tmp_path)])
    for world in ("wst_train", "wst_unseen"):
        for v in ("rl", "safe"):
            s = json.loads((tmp_path / "table3_4" / f"{world}_{v}" / "eval_summary.json").read_text())["summary"]
            assert [r["episodes"] for r in s] == [1, 1]
        assert not (tmp_path / "table3_4" / f"{world}_dwa").exists()  # not run
    dwa = json.loads((root / "docs" / "results" / "planners" / "dwa_wst_unseen" / "eval_summary.json").read_text())["summary"]
    row = next(line for line in text.splitlines() if line.startswith("| Sc.1 | DWA |"))
    assert f"{100 * dwa[0]['full_success']:.1f}%" in row.split("|")[6]
    assert "| Sc.1 | RL | 0.0% (88.0%)" in text  # 10 steps: no episode finishes
