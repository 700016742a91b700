"""Where the assistive agents train (issue 17, docs/decisions.md "Where the assistive agents train"):
``+experiment=assist`` trains in the Chapter 3 procedural buildings (doors down to 0.9 m, corridors down
to 1 m), ``world=arena`` keeps the thesis's arena; and the risk-scale measurement
(``python -m wcrl.reproduce risk_scale``, :mod:`wcrl.reproduce.risk_scale`)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wcrl.config import compose


def test_assist_trains_in_the_procedural_buildings_with_track_sized_gaps():
    from wcrl.envs.factory import _generator_config
    from wcrl.reproduce.runs import ASSIST_WORLD

    cfg = compose("train", ["+experiment=assist", "user=laggy"])
    assert cfg.world.name == "procedural" == ASSIST_WORLD and cfg.task.reward.mode == "shared_control"
    gen = _generator_config(cfg)
    assert gen.door_width == pytest.approx((0.9, 1.0)) and gen.corridor_width == pytest.approx((1.0, 1.5))
    assert gen.n_goals == 3 and gen.room_p == 0.0 and gen.open_hall_p == 0.0  # corridor networks
    assert compose("train", ["+experiment=assist", "user=laggy", "world=arena"]).world.name == "arena"


def test_assist_corridor_networks_generate_episodes_with_reachable_goals():
    """docs/decisions.md "Corridor networks for the assistive agents": with no rooms the episodes start in the
    2 m junction squares (the turn in place fits: ``start_clearance``) and their goals are reachable."""
    from wcrl.envs.factory import _generator_config
    from wcrl.sim.generator import generate_world
    from wcrl.sim.simulator import WheelchairSim

    gen_cfg = _generator_config(compose("train", ["+experiment=assist", "user=laggy"]))
    assert gen_cfg.junction_min / 2 >= gen_cfg.start_clearance
    for seed in (0, 1):
        gen = generate_world(gen_cfg, np.random.default_rng(seed))
        sim = WheelchairSim(gen.world)
        try:
            scenario, pose = gen.episode(np.random.default_rng(seed), sim.pose_is_free)
        finally:
            sim.close()
        assert 1 <= len(scenario.subgoals) <= gen_cfg.n_goals
        assert all(gen.reachable((pose.x, pose.y), g) for g in scenario.subgoals)


def test_passage_width_and_risk_stats():
    from wcrl.envs.risk import passage_width, risk_scale_stats, sensor_groups
    from wcrl.sim.robot import RobotParams
    from wcrl.sim.sensors import default_sonar_layout

    m = np.asarray(default_sonar_layout(RobotParams()), dtype=float)
    groups = sensor_groups(np.radians(m[:, 2]), m[:, 0])
    ranges = np.full((2, 11), 3.0)
    ranges[0, groups["left"]] = [0.3, 0.13, 0.4]
    ranges[0, groups["right"]] = [0.2, 0.5, 0.13]
    w = passage_width(ranges, groups, m[:, 1])
    assert w[0] == pytest.approx(0.13 + 0.13 + 0.64) and w[1] == pytest.approx(6.64)
    s = risk_scale_stats(np.array([[0.0, 1.0], [0.2, 0.6], [0.9, 0.1], [0.4, 0.4]]))
    assert s["steps"] == 4 and s["r_v"]["above"] == 0.25 and s["r_w"]["above"] == 0.5 and s["any_above"] == 0.75
    assert s["r_v"]["p50"] == pytest.approx(0.3)
    empty = risk_scale_stats(np.zeros((0, 2)))
    assert empty["steps"] == 0 and math.isnan(empty["r_w"]["p90"])


def test_reward_stats_and_the_default_reward_in_a_1m_corridor():
    """The reward half of ``risk_scale``, and the rule that set Eq. 4.14's constants: centred in a 1 m
    corridor (0.18 m to each wall) at full speed the step reward is > 0; at a 0.9 m door (0.13 m) at rest
    and at the crash range it is < 0 (docs/decisions.md "The shared-control reward's safety range")."""
    from wcrl.config import compose
    from wcrl.reproduce.risk_scale import reward_stats
    from wcrl.tasks.rewards import RewardConfig, shared_control_reward

    r = reward_stats(np.array([0.2, -0.1, 0.05, -0.3]))
    assert r["reward_mean"] == pytest.approx(-0.0375) and r["reward_below_0"] == 0.5
    assert math.isnan(reward_stats([])["reward_mean"])
    c = compose("train", ["+experiment=assist", "user=laggy"]).task
    cfg = RewardConfig.from_mapping(c.reward)
    assert c.crash_range < cfg.min_safety_range < 0.13 and c.risk.min_safety_range == cfg.min_safety_range
    assert shared_control_reward(0.18, 1.0, False, cfg) > 0
    assert shared_control_reward(0.13, 0.0, False, cfg) < 0 and shared_control_reward(c.crash_range, 1.0, False, cfg) < 0
    # the constants before: the 1 m corridor at full speed cost 0.41 a step
    old = dataclasses.replace(cfg, min_safety_range=0.25, k=5.0)
    assert shared_control_reward(0.18, 1.0, False, old) == pytest.approx(-0.410, abs=1e-3)


@pytest.mark.slow
def test_risk_scale_measures_a_short_rollout(tmp_path):
    from wcrl.reproduce.__main__ import main
    from wcrl.reproduce.risk_scale import SUBSETS

    results = main(["risk_scale", "--steps", "40", "--worlds", "procedural,wst_train", "--users", "laggy",
                    "--out", str(tmp_path)])
    assert set(results) == {"procedural", "wst_train"}
    for world, by_user in results.items():
        m = by_user["laggy"]
        assert m["steps"] == 40 and set(m["subsets"]) == {label for label, _ in SUBSETS}
        everything = m["subsets"]["all"]
        assert everything["steps"] == 40 and everything["share"] == 1.0
        for s in m["subsets"].values():
            assert 0.0 <= s["share"] <= 1.0 and s["steps"] <= 40
            assert s["steps"] == 0 or (-101 < s["reward_mean"] < 1 and 0.0 <= s["reward_below_0"] <= 1.0)
            for k in ("r_v", "r_w"):
                vals = [s[k][q] for q in ("p10", "p50", "p90")]
                assert all(math.isnan(v) for v in vals) if s["steps"] == 0 else all(0.0 <= v <= 1.0 for v in vals)
    text = (tmp_path / "risk_scale.md").read_text()
    assert "| wst_train | laggy | passage < 1.2 m |" in text and (tmp_path / "risk_scale.json").is_file()


def test_the_footprint_risk_is_one_config_choice():
    """``task.risk.mode=footprint`` builds the shared-control env with the footprint risk (the action
    scaling and the chassis from the env's robot), the same 17-value observation."""
    import torch

    from wcrl.envs.factory import make_env
    from wcrl.envs.risk import Risk
    from wcrl.envs.shared_control import _transforms

    cfg = compose("train", ["+experiment=assist", "user=laggy", "task.risk.mode=footprint"])
    env = make_env(cfg, seed=0, num_envs=None)
    try:
        risk = next(t for t in _transforms(env.transform) if isinstance(t, Risk))
        assert risk.mode == "footprint" and risk.footprint.v_max == pytest.approx(cfg.robot.max_linear_speed)
        td = env.rollout(5, break_when_any_done=False)
        r = td["next", "risk"]
        assert r.shape[-1] == 2 and torch.equal(r[..., 0], r[..., 1]) and ((r >= 0) & (r <= 1)).all()
        assert td["next", "observation"].shape[-1] == 17
    finally:
        env.close()
