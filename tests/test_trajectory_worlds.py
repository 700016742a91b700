"""Trajectory figures over the world each episode ran in (wcrl.render.save_trajectories_png): wcrl.drive,
wcrl.evaluate_shared and the showcase, as wcrl.evaluate (tests/test_evaluate.py). A generated building or
an arena layout is its own world, and its episodes are drawn with their own start pose and goals."""
from __future__ import annotations

import pytest

from wcrl.config import compose


def _spy(monkeypatch) -> list:
    """Record every save_world_png call (world, path, keyword arguments) and still write the PNG."""
    import wcrl.render

    drawn, save = [], wcrl.render.save_world_png
    monkeypatch.setattr("wcrl.render.save_world_png",
                        lambda world, path, **kw: drawn.append((world, path, kw)) or save(world, path, **kw))
    return drawn


def test_a_world_file_loaded_twice_is_one_figure_and_an_own_route_hides_the_placeholder(tmp_path, monkeypatch):
    """wcrl.evaluate_shared builds one env per user, the showcase one per variant: their episodes of one world
    file share a figure, as before; rows read back without a scene are drawn over cfg.world. An episode with
    its own start and goals is drawn with them, not with its world's scenarios."""
    from types import SimpleNamespace

    from wcrl.evaluate_shared import draw_trajectories
    from wcrl.render import scene_groups
    from wcrl.sim.world import load_world

    drawn = []
    monkeypatch.setattr("wcrl.render.save_world_png", lambda world, path, **kw: drawn.append((world, path, kw)) or path)
    a, b = load_world("wst_train"), load_world("wst_train")
    assert a is not b

    def row(assist, scene=None, route=None):
        return {"assist": assist, "user": "laggy", "goals_reached": 1, "n_goals": 11, "xy": [[0.0, 0.0]], "crash_xy": [],
                "scene": scene, "route": route}

    cfg = compose("evaluate_shared")  # world=wst_train
    rows = [row("unassisted", (a, None)), row("assisted", (b, None)), row("cached")]  # the last from a JSON cell
    paths = draw_trajectories(cfg, rows, tmp_path / "trajectories.png", "laggy")
    assert paths == [tmp_path / "trajectories.png"] and len(drawn) == 1
    world, _, kw = drawn[0]
    assert world == a and len(kw["trajectories"]) == 3 and kw["show_paths"] and kw["title"] == "laggy"
    assert "start" not in kw["trajectories"][0]  # a world file's scenario: drawn with the world, unchanged

    building, layout = SimpleNamespace(name="procedural", description="building"), object()
    route = {"start": (1.0, 2.0, 0.5), "goals": ((3.0, 4.0), (5.0, 6.0))}
    assert [len(m) for *_, m in scene_groups([row("x", (building, layout)), row("y", (building, object()))])] == [1, 1]
    import numpy as np

    from wcrl.sim.procedural import ArenaLayout
    from wcrl.sim.world import Cylinder

    def arena(x):  # two envs of one seed sample equal layouts: one figure
        return ArenaLayout([], [Cylinder((x, 1.0), 0.3, 1.0)], np.array([[x, 1.0, 0.3]]))

    same = scene_groups([row("x", (a, arena(1.0))), row("y", (b, arena(1.0))), row("z", (a, arena(2.0)))])
    assert [[r["assist"] for r in m] for *_, m in same] == [["x", "y"], ["z"]]
    drawn.clear()
    draw_trajectories(cfg, [row("x", (building, layout), route)], tmp_path / "t.png", "x")
    (world, path, kw), = drawn
    assert world is building and kw["arena"] is layout and path == tmp_path / "t.png"
    assert not kw["show_paths"] and kw["trajectories"][0]["start"] == route["start"] and kw["trajectories"][0]["goals"] == route["goals"]


def test_own_start_and_goals_are_drawn(tmp_path):
    """render_world draws a trajectory's own start pose (outline and arrow) and numbered goals."""
    from wcrl.render import render_world
    from wcrl.sim.world import load_world

    world = load_world("arena")
    traj = {"xy": [[6.0, 6.0], [6.5, 6.2]], "label": "arena #0", "start": (6.0, 6.0, 0.3), "goals": ((2.0, 2.0), (9.0, 9.0))}
    fig = render_world(world, trajectories=[traj], show_paths=False)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.texts if t.get_text() in ("1", "2")] == ["1", "2"]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "goal (order)" in labels and "start pose (chair outline)" in labels
    fig.clf()


@pytest.mark.slow
def test_drive_draws_each_generated_building_with_its_episodes(tmp_path, monkeypatch):
    """world=procedural, a new building every episode: one figure per building, each the world its episode ran
    in (not the env's first world nor its last), with the episode's start and goals, not the placeholder."""
    from wcrl.drive import drive

    drawn = _spy(monkeypatch)
    cfg = compose("drive", ["world=procedural", "drive.policy=random", "drive.scenarios=[procedural,procedural]",
                            "world.generator.regenerate_every=1", "world.max_steps=10"])
    rows = drive(cfg, tmp_path)
    assert len(rows) == 2 and len(drawn) == 2 and drawn[0][0] is not drawn[1][0]
    assert [p for _, p, _ in drawn] == [tmp_path / "trajectories.png", tmp_path / "trajectories_2.png"]
    for world, path, kw in drawn:
        (t,) = kw["trajectories"]
        assert world.source == "<generated>" and not kw["show_paths"] and path.stat().st_size > 10_000
        assert tuple(t["xy"][0]) == pytest.approx(t["start"][:2])  # drawn from the episode's own start
        assert len(t["goals"]) == 3 and t["goals"] != world.scenarios[0].subgoals
        (x0, y0, x1, y1) = world.bounds
        assert all(x0 <= x <= x1 and y0 <= y <= y1 for x, y in t["xy"])
    assert "(world 2 of 2: procedural building" in drawn[1][2]["title"]


@pytest.mark.slow
def test_drive_draws_arena_episodes_with_their_layout_start_and_goals(tmp_path, monkeypatch):
    """world=arena: the episodes of one obstacle layout in one figure, drawn with that layout and each with
    its own random start and goals (the arena's scenario start is a placeholder: not drawn)."""
    from wcrl.drive import drive

    drawn = _spy(monkeypatch)
    cfg = compose("drive", ["world=arena", "drive.policy=random", "drive.scenarios=[arena,arena]", "world.max_steps=10"])
    drive(cfg, tmp_path)
    (world, path, kw), = drawn  # respawn_every=20: both episodes in one layout
    assert world.name == "arena" and kw["arena"] is not None and not kw["show_paths"]
    starts = [t["start"] for t in kw["trajectories"]]
    assert len(starts) == 2 and starts[0] != starts[1] and all(len(t["goals"]) == 3 for t in kw["trajectories"])
    assert all(tuple(t["xy"][0]) == pytest.approx(t["start"][:2]) for t in kw["trajectories"])


@pytest.mark.slow
def test_evaluate_shared_draws_each_chair_over_its_own_building(tmp_path, monkeypatch):
    """world=procedural with two chairs (it used to fail: no world file to load): each chair's first episode
    in its own generated building, one figure each, the tables as for a world file."""
    from wcrl.evaluate_shared import evaluate

    drawn = _spy(monkeypatch)
    cfg = compose("evaluate_shared", ["assist=none", "users=[laggy]", "world=procedural", "eval.episodes=2",
                                      "eval.num_envs=2", "eval.max_steps=10", "eval.draw_episodes=2"])
    summary = evaluate(cfg, tmp_path)
    assert summary[0]["episodes"] == 2 and len(drawn) == 2 and drawn[0][0] is not drawn[1][0]
    assert all(w.source == "<generated>" and len(kw["trajectories"]) == 1 and not kw["show_paths"] for w, _, kw in drawn)
    assert (tmp_path / "trajectories_2.png").exists()
    header = (tmp_path / "shared_episodes.csv").read_text().splitlines()[0]
    assert "scene" not in header and "route" not in header
