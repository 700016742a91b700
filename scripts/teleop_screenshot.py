"""The picture of the teleoperation interface (docs/teleop_assist.png): the real window under Xvfb.

    python scripts/teleop_screenshot.py [--out docs/teleop_assist.png] [--assist uc_sac_laggy_dr] [--step 70]

Writes a recorded head-movement video (:func:`wcrl.interfaces.camera.write_head_video`: a neutral
pose for calibration, the head raised to drive forward, turned to the user's right, then left),
starts its own Xvfb server (apt: xvfb) on a free display, drives ``python -m wcrl.interfaces.teleop``
on real_circuit with that video as the head camera and the assistive model, and saves a screenshot
of the X server's window (``--screenshot``: Pillow's ImageGrab over XCB, not pygame's surface) after
``--step`` frames. tests/test_teleop_assist.py runs the same function and checks the picture.
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the head movement: (dx, dy, frames) of the nose from the frame centre, pixels (10 fps)
HEAD_SEGMENTS = [(0, 0, 12), (0, -35, 40), (-45, -35, 8), (0, -35, 40), (45, -35, 6), (0, -35, 60)]


def free_display() -> int:
    for n in range(90, 200):
        if not Path(f"/tmp/.X{n}-lock").exists() and not Path(f"/tmp/.X11-unix/X{n}").exists():
            return n
    raise RuntimeError("no free X display number in :90-:199")


def start_xvfb(width: int = 1280, height: int = 800) -> tuple[subprocess.Popen, str]:
    """An Xvfb server of its own (its own session: stopped by its process group)."""
    exe = shutil.which("Xvfb")
    if exe is None:
        raise FileNotFoundError("Xvfb is not installed (apt-get install xvfb; scripts/setup.sh does it as root)")
    n = free_display()
    proc = subprocess.Popen([exe, f":{n}", "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp", "-br"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists():
            break
        if proc.poll() is not None:
            raise RuntimeError(f"Xvfb :{n} exited with {proc.returncode}")
        time.sleep(0.05)
    time.sleep(0.2)
    return proc, f":{n}"


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def screenshot(out: str | Path, assist: str = "uc_sac_laggy_dr", step: int = 70, world: str = "real_circuit",
               timeout: float = 300.0, workdir: str | Path | None = None) -> subprocess.CompletedProcess:
    """Drive teleop under a fresh Xvfb with the head video and ``assist``; the screenshot -> ``out``."""
    from wcrl.interfaces.camera import write_head_video

    tmp = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix="wcrl_shot_"))
    tmp.mkdir(parents=True, exist_ok=True)
    video = write_head_video(tmp / "head.avi", HEAD_SEGMENTS)
    xvfb, display = start_xvfb()
    try:
        env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER", "WAYLAND_DISPLAY")}
        env["DISPLAY"] = display
        cmd = [sys.executable, "-m", "wcrl.interfaces.teleop", "--video", str(video), "--calibrate-frames", "12",
               "--head-mode", "continuous", "--assist", assist, "--screenshot", str(out), "--screenshot-step", str(step),
               "--max-steps", str(step + 1), "--out", str(tmp / "run"), f"world={world}"]
        return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    finally:
        stop(xvfb)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "teleop_assist.png"))
    ap.add_argument("--assist", default="uc_sac_laggy_dr")
    ap.add_argument("--step", type=int, default=70)
    ap.add_argument("--world", default="real_circuit")
    args = ap.parse_args(argv)
    res = screenshot(args.out, args.assist, args.step, args.world)
    sys.stdout.write(res.stdout[-2000:])
    sys.stderr.write(res.stderr[-2000:])
    if res.returncode == 0:
        print(f"wrote {args.out}")
    return res.returncode


if __name__ == "__main__":
    sys.exit(main())
