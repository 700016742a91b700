"""A person in the loop (issue 21): the learned assistance behind teleop, the person's command in the
simulated user's place, recorded key / stick / head-video inputs, blind counterbalanced trial runs,
and the real window under Xvfb."""
from __future__ import annotations

import csv
import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from wcrl.interfaces.teleop import ScriptedStickSource, TeleopConfig, TeleopDriver, load_script, main

ROOT = Path(__file__).resolve().parents[1]
MODEL = "uc_sac_laggy_footprint"  # a shipped assistive model (policies/manifest.yaml)


def _steps(folder: Path) -> list[dict]:
    with open(folder / "teleop_steps.csv") as fh:
        return list(csv.DictReader(fh))


def test_stick_schedule_and_load_script(tmp_path):
    src = ScriptedStickSource([(0, 0.5, 0.0), (3, 1.0, -0.4)], end_step=5)
    got = [src.poll(k)["axes"] for k in range(5)]
    assert got == [(0.5, 0.0)] * 3 + [(1.0, -0.4)] * 2 and not src.quit and src.poll(5)["quit"]
    drv = TeleopDriver(ScriptedStickSource([(0, 0.05, 1.0)]), TeleopConfig(joystick_deadzone=0.1, ramp_up=100.0))
    assert drv.act() == pytest.approx([0.0, 1.0]) and drv.axes == (0.05, 1.0)  # dead zone on v; the raw axes kept
    with pytest.raises(ValueError, match="in \\[-1, 1\\]"):
        ScriptedStickSource([(0, 2.0, 0.0)])
    (tmp_path / "s.json").write_text(json.dumps({"axes": [[0, 0.3, 0.1]], "end_step": 4}))
    (tmp_path / "k.json").write_text(json.dumps({"events": [[0, "down", "up"]], "end_step": 4}))
    assert load_script(tmp_path / "s.json").kind == "joystick" and load_script(tmp_path / "k.json").kind == "keyboard"


@pytest.mark.slow
def test_person_env_gives_the_model_its_training_observation():
    """The shared-control env with a simulated user vs the person env fed the same commands: the
    same observation (sonars, v, w, user_action, risk) and prior, step by step."""
    from wcrl.config import compose
    from wcrl.evaluate_shared import build
    from wcrl.interfaces.assisted import load_assistive_model, person_env, policy_assist, resolve_assist

    ckpt = resolve_assist(MODEL)
    cfg = compose("evaluate_shared", [f"assist={ckpt}", "world=wst_train", "eval.scenario=sc1", "eval.start_jitter=0",
                                      "eval.yaw_jitter_deg=0"])
    sim, policy, _ = build(cfg, "laggy", None, 5)
    act = policy_assist(policy)
    users, actions, obs, priors = [], [], [], []
    try:
        td = sim.reset()
        for _ in range(25):
            users.append(td["user_action"].clone())
            obs.append(td["observation"].clone())
            priors.append(td["user_prior_scale"].clone())
            a = act(None, td)
            actions.append(a)
            td.set("action", torch.as_tensor(a, dtype=torch.float32))
            td = sim.step(td)["next"]
    finally:
        sim.close()
    model = load_assistive_model(ckpt, cfg.world, "sc1")
    feed = iter(users)
    env = person_env(model.cfg, lambda td: next(feed), 5)
    try:
        td = env.reset()
        for k in range(25):
            assert torch.equal(td["user_action"], users[k])
            assert torch.allclose(td["observation"], obs[k], atol=1e-6), k
            assert torch.allclose(td["user_prior_scale"], priors[k])
            assert np.allclose(act(None, td), actions[k], atol=1e-6)
            if k == 24:
                break
            td.set("action", torch.as_tensor(actions[k], dtype=torch.float32))
            td = env.step(td)["next"]
    finally:
        env.close()
    assert len({tuple(u.tolist()) for u in users}) > 1  # the commands did change


@pytest.mark.slow
def test_teleop_with_a_shipped_model_scripted_keys_and_replay(tmp_path, monkeypatch, capsys):
    """Headless (SDL dummy) teleop assisted by the shipped UC-SAC model, a scripted key schedule;
    the run's own inputs.json replays it exactly."""
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    keys = tmp_path / "keys.json"
    keys.write_text(json.dumps({"events": [[0, "down", "up"], [12, "down", "left"], [18, "up", "left"]], "end_step": 30}))
    out = tmp_path / "run"
    assert main(["--assist", MODEL, "--script", str(keys), "--scenario", "sc1", "--out", str(out)]) == 0
    assert "assisted by uc_sac" in capsys.readouterr().out
    steps = _steps(out)
    assert 1 <= len(steps) <= 30
    assert float(steps[8]["user_v"]) == pytest.approx(0.7)  # the person's command: forward after the ramp
    diff = [abs(float(r["user_v"]) - float(r["cmd_v"])) + abs(float(r["user_w"]) - float(r["cmd_w"])) for r in steps]
    assert max(diff) > 0.05  # the model acted: the command sent is not the person's
    summ = json.loads((out / "eval_summary.json").read_text())
    assert summ["summary"][0]["policy"] == "HUM+uc_sac"
    assert (out / "last_frame.png").stat().st_size > 1000
    inputs = json.loads((out / "inputs.json").read_text())
    assert inputs["events"][0] == [0, "down", "up"]
    again = tmp_path / "replay"
    assert main(["--script", str(out / "inputs.json"), "--scenario", "sc1", "--out", str(again), f"assist={MODEL}"]) == 0
    assert [r["cmd_v"] for r in _steps(again)] == [r["cmd_v"] for r in steps]
    assert main(["--assist", "policies/sac_wst/policy.pt", "--script", str(keys)]) == 2  # not a shared-control model
    assert main(["--assist", "no_such_model", "--script", str(keys)]) == 2
    assert "manifest" in capsys.readouterr().err


@pytest.mark.slow
def test_trial_mode_blind_counterbalanced_and_study_report(tmp_path, monkeypatch, capsys):
    """Participant 2 (even): run 0 unassisted, run 1 assisted; nothing on the console says which;
    both recorded as trial runs on the real circuit; the study report pairs them."""
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    stick = tmp_path / "stick.json"
    stick.write_text(json.dumps({"axes": [[0, 0.8, 0.0], [20, 0.6, 0.5]], "end_step": 30}))
    out = tmp_path / "trial"
    for run in (0, 1):
        assert main(["--study", "joystick", "--participant", "2", "--run", str(run), "--script", str(stick),
                     "--out", str(out), "--assist", MODEL]) == 0
    console = capsys.readouterr().out.lower()
    assert "participant 2, run 0" in console and "assist" not in console and "uc_sac" not in console
    recs = [json.loads((out / "runs" / f"p002_run{k}.json").read_text()) for k in (0, 1)]
    assert [r["row"]["assistance"] for r in recs] == [False, True]
    for r in recs:
        assert r["site"] == "sim:real_circuit" and r["extra"]["interface"] == "joystick" and r["extra"]["study"] == "joystick"
        assert r["extra"]["participant_kind"] == "person" and len(r["steps"]) == 30
    off, on = (r["steps"] for r in recs)
    assert all(s["cmd_v"] == pytest.approx(s["user_v"] * 0.67, abs=1e-6) for s in off)  # unassisted: the person's command
    assert recs[0]["row"]["agreeability"] == pytest.approx(1.0) and recs[1]["row"]["agreeability"] < 1.0
    assert (out / "inputs" / "p002_run0.json").exists() and (out / "eval_summary.md").exists()
    from wcrl.study import main as study_main

    assert study_main(["--runs", str(out)]) == 0
    md = (out / "study.md").read_text()
    assert "Sec. 4.6.3 (joystick)" in md and "| 2 | BA |" in md
    assert main(["--participant", "2", "--run", "5", "--script", str(stick), "--out", str(out)]) == 2
    assert "has runs 0..1" in capsys.readouterr().err


def _video(path: Path) -> Path:
    from wcrl.interfaces.camera import write_head_video

    # calibration (neutral), head raised (forward), turned to the user's left (nose to the image right), face gone
    return write_head_video(path, [(0, 0, 10), (0, -35, 16), (45, -35, 10), (None, None, 4)])


def _camera_ready():
    pytest.importorskip("cv2")
    pytest.importorskip("skimage")
    pytest.importorskip("pygame")
    if importlib.util.find_spec("facenet_pytorch") is None:
        pytest.skip("needs the MTCNN weights of facenet-pytorch (pip install --no-deps facenet-pytorch)")


@pytest.mark.slow
def test_head_video_drives_the_assisted_chair(tmp_path, monkeypatch):
    """A recorded head-movement video as the head camera (MTCNN -> Sec. 5.3.2 controller), with the
    shipped model assisting; the Fig. 5.3 overlay panel beside the map."""
    _camera_ready()
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        video = _video(tmp_path / "head.avi")
        out = tmp_path / "run"
        assert main(["--video", str(video), "--calibrate-frames", "10", "--head-mode", "discrete", "--assist", MODEL,
                     "--scenario", "sc1", "--out", str(out), "head.min_face=30"]) == 0
    finally:
        torch.set_num_threads(n)
    steps = _steps(out)
    v = [float(r["user_v"]) for r in steps]
    w = [float(r["user_w"]) for r in steps]
    assert max(v) == pytest.approx(0.5)  # head raised -> forward at the interface's speed
    assert max(w) == pytest.approx(0.5) and min(w) >= 0.0  # turned to the user's left -> CCW
    assert v[:10] == [0.0] * 10  # the moving-average window fills first (halted)
    summ = json.loads((out / "eval_summary.json").read_text())["summary"][0]
    assert summ["policy"] == "HUM+uc_sac"
    from PIL import Image

    img = np.asarray(Image.open(out / "last_frame.png").convert("RGB"))
    assert img.shape[1] > 1000  # map + the head-camera panel
    panel = img[:, -320:]
    assert (np.abs(panel.astype(int) - (235, 235, 235)).sum(-1) > 60).mean() > 0.1  # the camera image is in the panel


@pytest.mark.slow
def test_real_window_screenshot_under_xvfb(tmp_path):
    """The real X window (Xvfb) with the assisted head-control drive: the view's elements are there."""
    _camera_ready()
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb; scripts/setup.sh installs it as root)")
    spec = importlib.util.spec_from_file_location("teleop_screenshot", ROOT / "scripts" / "teleop_screenshot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    png = tmp_path / "shot.png"
    res = mod.screenshot(png, assist="uc_sac_laggy_dr", step=50, workdir=tmp_path / "work", timeout=400)
    assert res.returncode == 0, res.stderr[-2000:]
    from PIL import Image

    from wcrl.interfaces.teleop import TopDownView

    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w = img.shape[:2]
    assert w == 820 + 320 and 500 < h < 800  # the window: the real_circuit map and the head panel

    def has(colour, region, tol=30, count=20):
        return int((np.abs(img[region] - np.array(colour)).sum(-1) < tol).sum()) >= count

    map_, bar, panel = np.s_[24:, :820], np.s_[:24, :], np.s_[24:, 820:]
    assert has((50, 50, 50), map_, count=2000)  # walls
    assert has(TopDownView.CHAIR_COLOUR, map_, count=200)  # the chair
    assert has((220, 40, 40), map_, count=50)  # the current subgoal
    assert has(TopDownView.USER_COLOUR, bar) and has(TopDownView.SENT_COLOUR, bar)  # "you ..." and "sent ..." text
    assert has(TopDownView.USER_COLOUR, map_) and has(TopDownView.SENT_COLOUR, map_)  # both arrows on the chair
    assert has((0, 200, 0), panel, tol=60, count=10)  # the Fig. 5.3 neutral-zone box
    assert has((0, 80, 255), panel, tol=60, count=50)  # the continuous mode's yaw-range lines
