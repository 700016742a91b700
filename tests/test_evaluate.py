"""Evaluation: the Sec. 3.5.2 safety mechanism, the metrics tables (the Chapter 3 table builders: tests/test_reproduce.py)."""
from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict

from wcrl.config import compose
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


def _filtered_at(ranges: dict, action):
    f = SafetyFilter(LAYOUT, 0.67, 1.3, threshold=0.25)
    sonar = torch.full((11,), 3.0)
    for i, r in ranges.items():
        sonar[i] = r
    td = f(TensorDict({"sonar": sonar, "action": torch.tensor(action)}, []))
    return td["action"], bool(td["safety_stop"])


def test_safety_lets_the_chair_back_away_or_turn_in_place():
    action, stop = _filtered(0, [-0.5, 0.0])
    assert not stop and torch.equal(action, torch.tensor([-0.5, 0.0]))
    # turning in place 0.2 m from a front obstacle: the front corners (0.86 m from the axle) stay 0.14 m off it
    assert not _filtered_at({0: 0.2}, [0.0, 1.0])[1]
    # at 0.1 m they would sweep to 0.04 m of it: the footprint rule stops that
    assert _filtered_at({0: 0.1}, [0.0, 1.0])[1]


def test_safety_drives_straight_through_a_90cm_door():
    """The deadlock of the first rule: in a 90 cm door every side sonar reads ~0.13 m (below s_min), and
    driving straight on keeps the footprint's clearance, so it is not stopped (the mount-point rule
    stopped it: the front-corner mounts move toward their axes)."""
    sides = {i: 0.13 for i in range(5, 11)}
    sides |= {3: 0.2, 4: 0.2}  # the +-60 degree front sonars see the jambs
    action, stop = _filtered_at(sides, [0.6, 0.0])
    assert not stop and torch.equal(action, torch.tensor([0.6, 0.0]))
    assert _filtered_at(sides, [0.3, 1.0])[1]  # swinging into the jamb is stopped


def test_safety_samples_again_while_stopped():
    """With the policy given, an unsafe draw is replaced by the first safe one (Fig. 3.10 samples)."""
    from tensordict.nn import TensorDictModuleBase

    class Draws(TensorDictModuleBase):
        in_keys, out_keys = ["sonar"], ["action"]

        def __init__(self, actions):
            super().__init__()
            self.actions, self.i = actions, 0

        def forward(self, td):
            td.set("action", torch.tensor(self.actions[min(self.i, len(self.actions) - 1)]))
            self.i += 1
            return td

    sonar = torch.full((11,), 3.0)
    sonar[0] = 0.1
    f = SafetyFilter(LAYOUT, 0.67, 1.3, threshold=0.25, policy=Draws([[0.8, 0.0], [0.7, 0.1], [-0.4, 0.2]]), resamples=5)
    td = f(TensorDict({"sonar": sonar}, []))
    assert not bool(td["safety_stop"]) and torch.equal(td["action"], torch.tensor([-0.4, 0.2]))
    f = SafetyFilter(LAYOUT, 0.67, 1.3, threshold=0.25, policy=Draws([[0.8, 0.0]]), resamples=3)
    td = f(TensorDict({"sonar": sonar}, []))
    assert bool(td["safety_stop"]) and torch.equal(td["action"], torch.zeros(2))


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


@pytest.mark.slow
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


@pytest.mark.slow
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
    calls, evaluate_shipped = [], ship.evaluate_shipped
    ship.evaluate_shipped = lambda *a: calls.append(a) or evaluate_shipped(*a)
    prov = ship.main(["--reevaluate", str(dest), "--worlds", "wst_train", "--episodes", "2", "--max-steps", "30",
                      "--num-envs", "2"])
    assert calls[0][1:] == (["wst_train"], 2, 30, 2)  # --num-envs reaches the evaluation
    saved = json.loads((dest / "provenance.json").read_text())
    assert json.dumps(saved) == json.dumps(prov) and saved["command"] == old["command"]
    assert saved["evaluation"]["wst_unseen"] == old["evaluation"]["wst_unseen"]  # other worlds kept
    new = saved["evaluation"]["wst_train"]
    assert new["episodes"] == 2 and new["max_steps"] == 30 and [r["scenario"] for r in new["summary"]] == ["sc1", "sc2"]
    assert json.dumps(json.loads((dest / "eval_wst_train" / "eval_summary.json").read_text())["summary"]) == json.dumps(new["summary"])
    with pytest.raises(FileNotFoundError, match="not a shipped policy"):
        ship.main(["--reevaluate", str(tmp_path / "nothing"), "--episodes", "1"])


def _nested_layout(cfg):
    """``cfg`` (current layout) as checkpoints before 2027-01 stored it: the task options under
    ``task.task``, the sensor configs' interpolations naming ``task.task.overturn_deg``."""
    from omegaconf import OmegaConf

    from wcrl.config import TASK_SUBNODES

    data = OmegaConf.to_container(cfg, resolve=False)
    task = data["task"]
    data["task"] = {"task": {k: v for k, v in task.items() if k not in TASK_SUBNODES},
                    **{k: v for k, v in task.items() if k in TASK_SUBNODES}}
    text = OmegaConf.to_yaml(OmegaConf.create(data)).replace("${task.overturn_deg}", "${task.task.overturn_deg}")
    assert "${task.task.overturn_deg}" in text
    return OmegaConf.create(text)


@pytest.mark.slow
def test_old_checkpoint_with_removed_start_settings_evaluates_on_any_world(tiny_checkpoint, tmp_path):
    """A checkpoint written before the start-distribution settings were removed (it stores
    train_scenario_weights / handover_start_p / start_sampling ...) and before the task options moved from
    ``task.task.*`` to ``task.*`` loads on the unseen world by name and by world.file=<path>: its
    config is lifted to the current layout (wcrl.config.lift_task_keys) and the removed keys are
    dropped (wcrl.tasks.navigation.REMOVED_TASK_KEYS)."""
    from omegaconf import OmegaConf

    from wcrl.checkpoint import load_checkpoint, save_checkpoint
    from wcrl.evaluate import load_policy

    ckpt = load_checkpoint(tiny_checkpoint)
    cfg = _nested_layout(OmegaConf.create(ckpt["config"]))
    cfg.task.task.train_scenario_weights = {"sc1": 1, "sc2": 2}
    cfg.task.task.train_subgoal_weights = {"sc2": [4, 1, 1, 3, 1]}
    cfg.task.task.handover_start_p = 0.5
    cfg.task.task.start_sampling = "failure"  # removed 2026-12-24 with start_priority_mix / _window
    cfg.task.task.start_priority_mix = 0.5
    ckpt["config"] = OmegaConf.to_yaml(cfg)
    path = tmp_path / "weighted.pt"
    save_checkpoint(ckpt, path)
    from wcrl.sim.world import load_world

    for world in (compose("evaluate", ["checkpoint=x", "world=wst_unseen"]).world,
                  compose("evaluate", ["checkpoint=x", f"world.file={load_world('wst_unseen').source}"]).world):
        env, policy, pcfg = load_policy(path, world, {"reset_mode": "eval"})
        try:
            assert "train_scenario_weights" in pcfg.task and "task" not in pcfg.task  # lifted; stored, ignored by the task
            assert pcfg.task.crash_range == 0.05 and pcfg.task.reward.mode == "autonomous"
            env.base_env.set_scenario("path1")
            td = env.reset()
            assert policy(td)["action"].shape[-1] == 2
        finally:
            env.close()


@pytest.mark.slow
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
    from wcrl.checkpoint import save_checkpoint

    save_checkpoint(other, run / "checkpoints" / "other.pt")  # sealed again (a changed payload fails its SHA-256)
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


@pytest.mark.slow
def test_turn_window_script():
    """wcrl.sim.turn_window on wst_train_tight: the lift's 180-degree turn fits around its turn point and not where the
    policy hands over to subgoal 11 (0.44 m short of it), the clockwise turn on the mirror spot; bad
    arguments are refused."""
    import importlib.util
    from pathlib import Path

    from wcrl.sim import turn_window as tw

    class mod:  # the tight lift (the pre-2026-12-17 wst_train) these spots belong to
        @staticmethod
        def main(argv):
            return tw.main(["--world", "wst_train_tight", *argv])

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


@pytest.mark.slow
def test_evaluate_runs_chairs_side_by_side(tiny_checkpoint, tmp_path):
    """eval.num_envs: the episodes of a scenario run on a natively batched env (seeded per chair)."""
    from wcrl.evaluate import evaluate

    cfg = compose("evaluate", [f"checkpoint={tiny_checkpoint}", "eval.episodes=3", "eval.num_envs=2", "eval.max_steps=20",
                               "eval.latency_samples=5", "eval.scenarios=[sc1]"])
    res = evaluate(cfg, tmp_path)
    assert res["summary"][0]["episodes"] == 3
    assert len((tmp_path / "eval_episodes.csv").read_text().strip().splitlines()) == 4


def test_trajectories_are_drawn_over_the_world_each_episode_ran_in(tmp_path, monkeypatch):
    """One figure per world the drawn episodes ran in (procedural buildings, arena layouts), each with
    only its own episodes and its arena layout; one world: trajectories.png alone, as always."""
    from types import SimpleNamespace

    from wcrl.evaluate import draw_trajectories

    drawn = []
    monkeypatch.setattr("wcrl.render.save_world_png", lambda world, path, **kw: drawn.append((world, path, kw)) or path)
    a, b = (SimpleNamespace(name="procedural", description=f"building {k}") for k in "ab")
    layout = object()

    def row(ep, scene):
        return {"scenario": "procedural", "episode": ep, "goals_reached": 0, "n_goals": 3, "xy": [[0.0, 0.0]],
                "crash_xy": [], "scene": scene}

    rows = [row(0, (a, None)), row(1, (b, None)), row(2, (a, None)), row(3, (a, layout))]
    paths = draw_trajectories(rows, tmp_path, "sac")
    assert paths == [tmp_path / "trajectories.png", tmp_path / "trajectories_2.png", tmp_path / "trajectories_3.png"]
    assert [(w, kw["arena"], [t["label"].split()[1] for t in kw["trajectories"]]) for w, _, kw in drawn] == [
        (a, None, ["#0", "#2"]), (b, None, ["#1"]), (a, layout, ["#3"])]
    assert drawn[1][2]["title"] == "sac on procedural (world 2 of 3: building b)"
    drawn.clear()
    assert draw_trajectories(rows[:1], tmp_path, "sac") == [tmp_path / "trajectories.png"]
    assert drawn[0][2]["title"] == "sac on procedural"


@pytest.mark.slow
def test_evaluate_draws_each_chair_over_its_own_building(tiny_checkpoint, tmp_path, monkeypatch):
    """world=procedural with two chairs: each chair's first episode runs in its own generated building,
    and each is drawn over that building (two figures), not both over the env's world at the end."""
    import wcrl.render
    from wcrl.evaluate import evaluate

    drawn = []
    save = wcrl.render.save_world_png
    monkeypatch.setattr("wcrl.render.save_world_png",
                        lambda world, path, **kw: drawn.append((world, kw)) or save(world, path, **kw))
    cfg = compose("evaluate", [f"checkpoint={tiny_checkpoint}", "world=procedural", "eval.num_envs=2", "eval.episodes=2",
                               "eval.max_steps=20", "eval.draw_episodes=2", "eval.latency_samples=5"])
    evaluate(cfg, tmp_path)
    assert len(drawn) == 2 and drawn[0][0] is not drawn[1][0]
    assert [len(kw["trajectories"]) for _, kw in drawn] == [1, 1]
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000 and (tmp_path / "trajectories_2.png").exists()
