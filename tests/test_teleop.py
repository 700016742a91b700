"""Teleoperation (issue 5, HUM rows): headless key events -> command, deadman, a recorded episode."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from wcrl.interfaces.teleop import (KeyEventSource, ScriptedKeySource, TeleopConfig, TeleopDriver, has_display,
                                    main, run_teleop, write_teleop)


def driver(**kw) -> tuple[KeyEventSource, TeleopDriver]:
    src = KeyEventSource()
    return src, TeleopDriver(src, TeleopConfig(**kw), dt=0.05)


def test_keys_ramp_up_and_deadman_stop():
    src, drv = driver(forward=0.7, ramp_up=2.0)
    assert np.array_equal(drv.act(), [0.0, 0.0])  # nothing held
    src.press("up")
    v = [drv.act()[0] for _ in range(10)]
    assert v[0] == pytest.approx(0.1) and v[1] == pytest.approx(0.2)  # 2 per s x 0.05 s
    assert v[-1] == pytest.approx(0.7) and max(v) == pytest.approx(0.7)  # capped at the forward speed
    src.release("up")
    assert np.array_equal(drv.act(), [0.0, 0.0])  # deadman: released -> stop at once


def test_turn_reverse_stop_and_combinations():
    src, drv = driver(forward=0.7, reverse=0.3, turn=0.6, ramp_up=100.0)
    src.press("left")
    assert drv.act() == pytest.approx([0.0, 0.6])
    src.press("right")
    assert drv.act() == pytest.approx([0.0, 0.0])  # left + right cancel
    src.release_all()
    src.press("d")
    assert drv.act() == pytest.approx([0.0, -0.6])
    src.press("w")
    assert drv.act() == pytest.approx([0.7, -0.6])  # forward and turning together
    src.press("space")
    assert drv.act() == pytest.approx([0.0, 0.0])  # space overrides everything
    src.release_all()
    src.press("down")
    assert drv.act() == pytest.approx([-0.3, 0.0])


def test_direction_change_goes_through_zero_and_ramp_down():
    src, drv = driver(forward=0.8, reverse=0.4, ramp_up=2.0, ramp_down=4.0, deadman_stop=False)
    src.press("up")
    for _ in range(20):
        drv.act()
    assert drv.command[0] == pytest.approx(0.8)
    src.release("up")
    assert drv.act()[0] == pytest.approx(0.6)  # no deadman: ramps down at 4 per s
    src.press("down")
    assert drv.act()[0] == pytest.approx(-0.1)  # through zero at once, then ramp up in reverse


def test_joystick_axes_with_dead_zone():
    class Stick:
        kind = "joystick"

        def __init__(self):
            self.axes = (0.0, 0.0)

        def poll(self, step=None):
            return {"axes": self.axes, "quit": False}

    stick = Stick()
    drv = TeleopDriver(stick, TeleopConfig(joystick_deadzone=0.1, ramp_up=100.0), dt=0.05)
    stick.axes = (0.05, -0.08)
    assert np.array_equal(drv.act(), [0.0, 0.0])  # inside the dead zone: deadman stop
    stick.axes = (1.0, -0.55)
    assert drv.act() == pytest.approx([1.0, -0.5])


def test_scripted_source_and_bad_keys():
    src = ScriptedKeySource([(2, "down", "up"), (4, "up", "up"), (4, "down", "left")], end_step=6)
    held = [src.poll(k)["keys"] for k in range(6)]
    assert held == [set(), set(), {"up"}, {"up"}, {"left"}, {"left"}]
    assert not src.quit and src.poll(6)["quit"]
    with pytest.raises(ValueError, match="unknown key"):
        KeyEventSource().press("f13")
    with pytest.raises(ValueError, match="scripted key event"):
        ScriptedKeySource([(0, "press", "up")])
    with pytest.raises(ValueError, match="normalised"):
        TeleopConfig.from_mapping({"forward": 1.5})


@pytest.fixture(scope="module")
def env():
    from wcrl.config import compose
    from wcrl.envs import make_env

    e = make_env(compose("config", ["task.reset_mode=eval"]))
    yield e
    e.close()


@pytest.mark.slow
def test_recorded_episode_from_scripted_input(env, tmp_path):
    """A scripted teleoperation episode, recorded in the evaluation's format."""
    # forward 3 s along the 1.5 m corridor of Sc.1, a short left turn, then stop and quit
    src = ScriptedKeySource([(0, "down", "up"), (60, "down", "left"), (66, "up", "left"), (70, "up", "up")], end_step=80)
    drv = TeleopDriver(src, TeleopConfig(), dt=0.05)
    row, steps = run_teleop(env, "sc1", drv)
    assert row["end"] == "quit" and row["steps"] == 80 and row["collisions"] == 0
    xy = row["xy"]
    assert xy[-1][0] - xy[0][0] > 1.0  # drove east
    assert steps[10]["keys"] == "up" and steps[10]["cmd_v"] == pytest.approx(0.7)
    assert steps[62]["keys"] == "left+up" and steps[62]["cmd_w"] > 0
    assert steps[75]["cmd_v"] == 0.0 and steps[75]["cmd_w"] == 0.0  # released: stopped
    out = write_teleop(row, steps, tmp_path, env.base_env.world)
    for f in ("eval_summary.csv", "eval_summary.md", "eval_summary.json", "eval_episodes.csv", "teleop_steps.csv", "trajectories.png"):
        assert (out / f).exists(), f
    with open(out / "eval_episodes.csv") as fh:
        ep = list(csv.DictReader(fh))
    assert len(ep) == 1 and ep[0]["scenario"] == "sc1" and ep[0]["collisions"] == "0"
    from wcrl.evaluate import SUMMARY_COLUMNS

    with open(out / "eval_summary.csv") as fh:
        summ = list(csv.DictReader(fh))
    assert list(summ[0]) == SUMMARY_COLUMNS and summ[0]["policy"] == "HUM"
    with open(out / "teleop_steps.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 80


def test_assist_hook_sees_user_command(env):
    seen = []

    def assist(user, td):
        seen.append(np.asarray(user).copy())
        return np.asarray(user) * 0.5

    src = ScriptedKeySource([(0, "down", "up")], end_step=20)
    row, steps = run_teleop(env, "sc1", TeleopDriver(src, TeleopConfig(ramp_up=100.0)), assist=assist)
    assert len(seen) == 20 and steps[5]["user_v"] == pytest.approx(0.7) and steps[5]["cmd_v"] == pytest.approx(0.35)


@pytest.mark.slow
def test_entry_point_without_display_and_headless_view(monkeypatch, tmp_path, capsys):
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(k, raising=False)
    if has_display():  # not Linux: the message path does not apply
        pytest.skip("platform always has a display")
    assert main([]) == 2
    assert "no display" in capsys.readouterr().err
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    script = tmp_path / "keys.json"
    script.write_text(json.dumps({"events": [[0, "down", "up"], [20, "up", "up"]], "end_step": 25}))
    out = tmp_path / "run"
    assert main(["--script", str(script), "--out", str(out), "--scenario", "sc1"]) == 0
    assert (out / "last_frame.png").stat().st_size > 1000 and (out / "teleop_steps.csv").exists()
