"""The head-control camera pipeline (Sec. 5.3.1): MTCNN on facenet-pytorch's shipped weights, a real
face image shipped by scikit-image (``skimage.data.astronaut``), no-face frames, and a synthetic
video written with cv2.VideoWriter and read back through the capture path."""
from __future__ import annotations

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("skimage")
if __import__("importlib.util").util.find_spec("facenet_pytorch") is None:
    pytest.skip("needs the MTCNN weights of facenet-pytorch (pip install --no-deps facenet-pytorch)",
                allow_module_level=True)

import torch  # noqa: E402
from skimage import data  # noqa: E402

from wcrl.interfaces.camera import (FaceDetection, HeadCameraPipeline, MTCNNDetector, TwistPublisher,  # noqa: E402
                                    _nms, command_stream, default_calibration, default_yaw_range, draw_overlay, main,
                                    read_frames)
from wcrl.interfaces.head_control import HeadCalibration, HeadControlConfig, PitchState  # noqa: E402

W, H = 320, 240


@pytest.fixture(scope="module")
def detector():
    n = torch.get_num_threads()
    torch.set_num_threads(1)  # the cascade is tiny: one thread is fastest on a busy machine
    yield MTCNNDetector(min_face_size=30)
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def astronaut_bgr():
    return np.ascontiguousarray(data.astronaut()[..., ::-1])  # RGB -> BGR, as OpenCV frames are


@pytest.fixture(scope="module")
def base_shift(detector, astronaut_bgr):
    """Translation that puts the astronaut's nose at the centre of a W x H frame."""
    d = detector.detect(astronaut_bgr)
    return W / 2 - d.nose[0], H / 2 - d.nose[1]


def _frame(img, base, dx=0.0, dy=0.0):
    m = np.float32([[1, 0, base[0] + dx], [0, 1, base[1] + dy]])
    return cv2.warpAffine(img, m, (W, H), borderMode=cv2.BORDER_CONSTANT, borderValue=(128, 128, 128))


def test_astronaut_one_face_nose_inside_box(detector, astronaut_bgr):
    d = detector.detect(astronaut_bgr)
    assert d.found and d.score > 0.95
    boxes, points = detector.detect_all(np.ascontiguousarray(astronaut_bgr[..., ::-1]))
    assert len(boxes) == 1 and points.shape == (1, 5, 2)
    x1, y1, x2, y2 = d.box
    bw, bh = x2 - x1, y2 - y1
    assert 40 < bw < 200 and 40 < bh < 200  # a plausible face size in a 512x512 portrait
    nx, ny = d.nose
    assert x1 < nx < x2 and y1 < ny < y2
    # near the box centre: within a quarter of the box size
    assert abs(nx - (x1 + x2) / 2) < 0.25 * bw and abs(ny - (y1 + y2) / 2) < 0.25 * bh
    # the nose lies between the eyes horizontally and below them, above the mouth corners
    le, re, nose, lm, rm = d.landmarks
    assert le[0] < nx < re[0] and max(le[1], re[1]) < ny < min(lm[1], rm[1])
    xp, yp = d.nose_pct
    assert xp == pytest.approx(100 * nx / 512) and yp == pytest.approx(100 * ny / 512)
    # RGB input with bgr=False gives the same face
    d2 = detector.detect(astronaut_bgr[..., ::-1], bgr=False)
    assert np.allclose(d2.nose, d.nose)


@pytest.mark.parametrize("kind", ["blank", "white", "noise"])
def test_no_face_frames_halt(detector, kind):
    rng = np.random.default_rng(0)
    frame = {"blank": np.zeros((H, W, 3), np.uint8), "white": np.full((H, W, 3), 255, np.uint8),
             "noise": rng.integers(0, 256, (H, W, 3), dtype=np.uint8)}[kind]
    d = detector.detect(frame)
    assert not d.found and d.nose_pct is None and d.box is None
    pipe = HeadCameraPipeline(HeadControlConfig(window=1), detector=detector)
    for t in range(3):
        st = pipe.step(0.1 * t, frame)
        assert st.command.v == 0.0 and st.command.w == 0.0 and st.command.state is PitchState.NO_FACE


def test_nms_pure_torch():
    boxes = torch.tensor([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60], [0, 0, 3, 3.0]])
    scores = torch.tensor([0.9, 0.8, 0.7, 0.95])
    assert _nms(boxes, scores, 0.5).tolist() == [3, 0, 2]  # box 1 overlaps box 0 by IoU ~0.7
    assert _nms(boxes, scores, 0.5, "min").tolist() == [3, 2]  # "min": box 3 lies inside 0 and 1
    assert _nms(torch.zeros(0, 4), torch.zeros(0), 0.5).numel() == 0


def _write_video(path, frames, fps=10.0):
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (W, H))
    assert vw.isOpened()
    for f in frames:
        vw.write(f)
    vw.release()


@pytest.mark.slow
def test_video_commands_turn_expected_way(tmp_path, detector, astronaut_bgr, base_shift):
    """Neutral (calibration) -> head to the user's left (nose to the image right, raw frame) -> to the
    user's right -> raised (nose up) -> face gone; read back from an .avi through read_frames."""
    segs = [("neutral", 0, 0, 10), ("left", 45, 0, 6), ("right", -45, 0, 6), ("up", 0, -35, 6), ("gone", None, None, 3)]
    frames, labels = [], []
    for name, dx, dy, n in segs:
        f = np.zeros((H, W, 3), np.uint8) if dx is None else _frame(astronaut_bgr, base_shift, dx, dy)
        frames += [f] * n
        labels += [name] * n
    path = tmp_path / "clip.avi"
    _write_video(path, frames)
    back = list(read_frames(str(path)))
    assert len(back) == len(frames) and back[0][1].shape == (H, W, 3)
    assert back[1][0] == pytest.approx(0.1)  # t = frame index / fps

    cfg = HeadControlConfig(mode="discrete", window=2, dwell_time=100.0)
    steps = list(command_stream(str(path), cfg, calibrate_frames=10, detector=detector))
    assert len(steps) == len(frames) - 10
    got = {}
    for lab, st in zip(labels[10:], steps):
        got.setdefault(lab, []).append(st)
    settled = {k: v[2:] for k, v in got.items()}  # after the 2-frame window has caught up
    assert all(s.detection.found for k in ("left", "right", "up") for s in got[k])
    assert all(s.command.w > 0 and s.command.v == 0 for s in settled["left"])  # user's left = CCW
    assert all(s.command.w < 0 and s.command.v == 0 for s in settled["right"])
    assert all(s.command.v == cfg.forward_speed and s.command.w == 0 for s in settled["up"])
    assert all(not s.detection.found and s.command.v == 0 and s.command.w == 0
               and s.command.state is PitchState.NO_FACE for s in got["gone"])
    # mirrored (selfie) frames: the same motion turns the other way
    cfg_m = HeadControlConfig(mode="discrete", window=2, mirror=True)
    steps_m = list(command_stream(str(path), cfg_m, calibrate_frames=10, max_frames=10 + 6, detector=detector))
    assert all(s.command.w < 0 for s in steps_m[2:])


@pytest.mark.slow
def test_continuous_mode_larger_turn_larger_rate(detector, astronaut_bgr, base_shift):
    cal = HeadCalibration(pitch_centre=50, pitch_half_width=8, yaw_centre=50, yaw_half_width=5,
                          yaw_low=20, yaw_high=80)
    cfg = HeadControlConfig(mode="continuous", window=1, alpha=0.3, turn_rate=0.8)
    pipe = HeadCameraPipeline(cfg, cal, detector)
    w = {dx: pipe.step(i, _frame(astronaut_bgr, base_shift, dx)).command.w for i, dx in enumerate([0, 30, 60, 130])}
    assert w[0] == 0.0
    assert 0.3 * 0.8 <= w[30] < w[60] < 0.8 and w[130] == pytest.approx(0.8)  # Eq. 5.1, saturates at w_max


@pytest.mark.slow
def test_overlay_and_cli(tmp_path, capsys, detector, astronaut_bgr, base_shift):
    frame = _frame(astronaut_bgr, base_shift)
    cal = default_calibration("continuous")
    pipe = HeadCameraPipeline(HeadControlConfig(mode="continuous", window=1), cal, detector)
    st = pipe.step(0.0, frame)
    img = draw_overlay(frame, cal, st)
    assert img.shape == frame.shape and img.dtype == np.uint8 and not np.array_equal(img, frame)
    assert np.array_equal(frame, _frame(astronaut_bgr, base_shift))  # input untouched
    x0, y0, _, _ = cal.neutral_box()
    px, py = round(x0 * W / 100), round((y0 + 2) * H / 100)
    assert tuple(img[py, px]) == (0, 200, 0)  # the neutral box edge, green
    assert draw_overlay(frame, cal).shape == frame.shape  # zones only (calibration view)

    path = tmp_path / "c.avi"
    _write_video(path, [frame] * 4 + [np.zeros((H, W, 3), np.uint8)] * 2)
    rc = main(["--video", str(path), "--mode", "continuous", "--window", "2", "--overlay-dir", str(tmp_path / "ov"),
               "--save-calibration", str(tmp_path / "cal.json")])
    assert rc == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert lines[0]["config"]["mode"] == "continuous" and len(lines) == 1 + 6
    assert [x["face"] for x in lines[1:]] == [True] * 4 + [False] * 2
    assert lines[-1]["v"] == 0 and lines[-1]["w"] == 0 and lines[-1]["state"] == "no_face"
    assert len(list((tmp_path / "ov").glob("*.png"))) == 6
    assert HeadCalibration.from_dict(json.loads((tmp_path / "cal.json").read_text())) == cal


def test_twist_message_scaling():
    pytest.importorskip("geometry_msgs.msg")
    from geometry_msgs.msg import Twist

    pub = TwistPublisher.__new__(TwistPublisher)  # no ROS master needed for the message itself
    pub.Twist, pub.v_max, pub.w_max = Twist, 0.67, 1.3
    from wcrl.interfaces.head_control import HeadCommand
    msg = pub.message(HeadCommand(0.5, -0.25, PitchState.FORWARD, None, None, None, None, "discrete", 0.0))
    assert msg.linear.x == pytest.approx(0.335) and msg.angular.z == pytest.approx(-0.325)


def test_detection_dataclass():
    assert FaceDetection(False, (W, H)).nose_pct is None
    assert FaceDetection(True, (200, 100), (0, 0, 10, 10), None, (50.0, 25.0), 1.0).nose_pct == (25.0, 25.0)
    with pytest.raises(ValueError):
        MTCNNDetector(min_face_size=5)


@pytest.mark.slow
def test_continuous_calibration_without_extremes_gets_a_yaw_range(detector, astronaut_bgr, base_shift):
    pipe = HeadCameraPipeline(HeadControlConfig(mode="continuous", window=1), detector=detector)
    cal = pipe.calibrate_from([_frame(astronaut_bgr, base_shift)] * 10)
    assert cal.has_yaw_range and cal.yaw_low < cal.yaw_centre < cal.yaw_high
    assert cal.pitch_centre == pytest.approx(50, abs=1) and cal.yaw_centre == pytest.approx(50, abs=1)
    edge = default_yaw_range(HeadCalibration(50, 5, 95, 3))
    assert edge.yaw_high == 100.0 and edge.yaw_low == pytest.approx(70.0)
