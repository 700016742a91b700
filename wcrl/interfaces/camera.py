"""Webcam / video -> face -> nose tip -> head command: the camera pipeline of Sec. 5.3.1.

Pieces
    * :func:`open_capture`, :func:`read_frames`: OpenCV capture from a webcam index or a video file,
      each frame with its timestamp (the file's own ``CAP_PROP_POS_MSEC`` / frame index over FPS for
      a file, ``time.monotonic()`` for a live camera).
    * :class:`MTCNNDetector`: face detection and five facial landmarks (eyes, nose tip, mouth
      corners) with MTCNN (Zhang et al. 2016). The P-, R- and O-net weights are the ones the pip
      package ``facenet-pytorch`` ships in ``facenet_pytorch/data/{pnet,rnet,onet}.pt`` (no download
      at run time). facenet-pytorch itself is never imported: its detection code needs torchvision
      (for ``batched_nms``) and pins old torch versions, so it is installed with ``--no-deps`` only as
      the carrier of the weight files, and the three small networks plus the cascade (scale pyramid,
      box regression, non-maximum suppression in pure torch) are re-implemented here after its MIT
      licensed ``models/mtcnn.py`` and ``models/utils/detect_face.py``.
    * :class:`FaceDetection`: per frame: face found or not, its box, the landmarks and the nose tip,
      and :attr:`FaceDetection.nose_pct`, the nose as percentages of the frame (x -> yaw, y -> pitch),
      the input of :class:`wcrl.interfaces.head_control.HeadController`.
    * :class:`HeadCameraPipeline`: detector + controller (moving average, calibration, discrete and
      continuous modes); no face -> ``nose = None`` -> the controller halts (no command).
    * :func:`draw_overlay`: the calibration zones of Fig. 5.3 (neutral box, continuous-mode yaw
      range), the face box, the raw and smoothed nose and the command, drawn onto a copy of the frame;
      :func:`show_frame` displays it only when a display exists.
    * :func:`command_stream`: a plain iterator of :class:`HeadStep` (the user-input source for the
      deployment node); :class:`TwistPublisher` publishes each command as ``geometry_msgs/Twist`` (m/s,
      rad/s, what ``deploy.topics.user_type: twist`` expects) when rospy is importable.

CLI::

    python -m wcrl.interfaces.camera --video clip.avi [--mode discrete|continuous]
    python -m wcrl.interfaces.camera --camera 0 --calibrate-frames 60 --show [--ros --v-max 0.67 --w-max 1.3]

Needs the ``camera`` extra (``pip install opencv-python-headless`` and
``pip install --no-deps facenet-pytorch``); this module imports cv2 lazily so ``wcrl`` imports
without it.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.functional import interpolate

from .head_control import HeadCalibration, HeadCommand, HeadControlConfig, HeadController, PitchState, calibrate

__all__ = ["MTCNNDetector", "FaceDetection", "HeadCameraPipeline", "HeadStep", "default_calibration",
           "default_yaw_range", "draw_overlay", "show_frame", "has_display", "open_capture", "read_frames", "command_stream",
           "TwistPublisher", "mtcnn_weights_dir", "write_head_video", "main"]


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the head-control camera needs OpenCV: pip install opencv-python-headless "
                          "(or install wcrl with the 'camera' extra)") from exc
    return cv2


# ---------------------------------------------------------------------------------------------
# MTCNN networks (after facenet-pytorch's models/mtcnn.py, MIT licence)
# ---------------------------------------------------------------------------------------------
class _PNet(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 10, kernel_size=3)
        self.prelu1 = nn.PReLU(10)
        self.pool1 = nn.MaxPool2d(2, 2, ceil_mode=True)
        self.conv2 = nn.Conv2d(10, 16, kernel_size=3)
        self.prelu2 = nn.PReLU(16)
        self.conv3 = nn.Conv2d(16, 32, kernel_size=3)
        self.prelu3 = nn.PReLU(32)
        self.conv4_1 = nn.Conv2d(32, 2, kernel_size=1)
        self.softmax4_1 = nn.Softmax(dim=1)
        self.conv4_2 = nn.Conv2d(32, 4, kernel_size=1)

    def forward(self, x):
        x = self.prelu3(self.conv3(self.prelu2(self.conv2(self.pool1(self.prelu1(self.conv1(x)))))))
        return self.conv4_2(x), self.softmax4_1(self.conv4_1(x))


class _RNet(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 28, kernel_size=3)
        self.prelu1 = nn.PReLU(28)
        self.pool1 = nn.MaxPool2d(3, 2, ceil_mode=True)
        self.conv2 = nn.Conv2d(28, 48, kernel_size=3)
        self.prelu2 = nn.PReLU(48)
        self.pool2 = nn.MaxPool2d(3, 2, ceil_mode=True)
        self.conv3 = nn.Conv2d(48, 64, kernel_size=2)
        self.prelu3 = nn.PReLU(64)
        self.dense4 = nn.Linear(576, 128)
        self.prelu4 = nn.PReLU(128)
        self.dense5_1 = nn.Linear(128, 2)
        self.softmax5_1 = nn.Softmax(dim=1)
        self.dense5_2 = nn.Linear(128, 4)

    def forward(self, x):
        x = self.pool1(self.prelu1(self.conv1(x)))
        x = self.pool2(self.prelu2(self.conv2(x)))
        x = self.prelu3(self.conv3(x))
        x = x.permute(0, 3, 2, 1).contiguous()
        x = self.prelu4(self.dense4(x.view(x.shape[0], -1)))
        return self.dense5_2(x), self.softmax5_1(self.dense5_1(x))


class _ONet(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 32, kernel_size=3)
        self.prelu1 = nn.PReLU(32)
        self.pool1 = nn.MaxPool2d(3, 2, ceil_mode=True)
        self.conv2 = nn.Conv2d(32, 64, kernel_size=3)
        self.prelu2 = nn.PReLU(64)
        self.pool2 = nn.MaxPool2d(3, 2, ceil_mode=True)
        self.conv3 = nn.Conv2d(64, 64, kernel_size=3)
        self.prelu3 = nn.PReLU(64)
        self.pool3 = nn.MaxPool2d(2, 2, ceil_mode=True)
        self.conv4 = nn.Conv2d(64, 128, kernel_size=2)
        self.prelu4 = nn.PReLU(128)
        self.dense5 = nn.Linear(1152, 256)
        self.prelu5 = nn.PReLU(256)
        self.dense6_1 = nn.Linear(256, 2)
        self.softmax6_1 = nn.Softmax(dim=1)
        self.dense6_2 = nn.Linear(256, 4)
        self.dense6_3 = nn.Linear(256, 10)

    def forward(self, x):
        x = self.pool1(self.prelu1(self.conv1(x)))
        x = self.pool2(self.prelu2(self.conv2(x)))
        x = self.pool3(self.prelu3(self.conv3(x)))
        x = self.prelu4(self.conv4(x))
        x = x.permute(0, 3, 2, 1).contiguous()
        x = self.prelu5(self.dense5(x.view(x.shape[0], -1)))
        return self.dense6_2(x), self.dense6_3(x), self.softmax6_1(self.dense6_1(x))


def mtcnn_weights_dir() -> Path:
    """The folder of facenet-pytorch's shipped MTCNN weights, found without importing the package."""
    spec = importlib.util.find_spec("facenet_pytorch")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("the MTCNN face detector needs the weights shipped by facenet-pytorch: "
                          "pip install --no-deps facenet-pytorch (it is not imported, only its data/*.pt)")
    d = Path(list(spec.submodule_search_locations)[0]) / "data"
    missing = [n for n in ("pnet.pt", "rnet.pt", "onet.pt") if not (d / n).is_file()]
    if missing:
        raise FileNotFoundError(f"facenet-pytorch is installed but {d} lacks {missing}")
    return d


# ---------------------------------------------------------------------------------------------
# cascade helpers (after facenet-pytorch's models/utils/detect_face.py, MIT licence)
# ---------------------------------------------------------------------------------------------
def _nms(boxes: torch.Tensor, scores: torch.Tensor, threshold: float, method: str = "union") -> torch.Tensor:
    """Greedy non-maximum suppression, pure torch: indices of the kept boxes, best first.

    ``method="union"``: overlap = IoU; ``"min"``: intersection over the smaller box (MTCNN's last
    stage). Areas use the ``+1`` pixel convention of the original MTCNN code.
    """
    if boxes.numel() == 0:
        return torch.empty(0, dtype=torch.long)
    x1, y1, x2, y2 = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
    area = (x2 - x1 + 1) * (y2 - y1 + 1)
    order = torch.argsort(scores, descending=True)
    keep = []
    while order.numel() > 0:
        i = order[0]
        keep.append(int(i))
        rest = order[1:]
        if rest.numel() == 0:
            break
        w = (torch.minimum(x2[i], x2[rest]) - torch.maximum(x1[i], x1[rest]) + 1).clamp(min=0)
        h = (torch.minimum(y2[i], y2[rest]) - torch.maximum(y1[i], y1[rest]) + 1).clamp(min=0)
        inter = w * h
        denom = torch.minimum(area[i], area[rest]) if method == "min" else area[i] + area[rest] - inter
        order = rest[inter / denom <= threshold]
    return torch.as_tensor(keep, dtype=torch.long)


def _generate_boxes(reg, probs, scale, thresh):
    stride, cellsize = 2, 12
    reg = reg.permute(1, 0, 2, 3)
    mask = probs >= thresh
    idx = mask.nonzero()
    score = probs[mask]
    reg = reg[:, mask].permute(1, 0)
    bb = idx[:, 1:].to(reg.dtype).flip(1)
    q1 = ((stride * bb + 1) / scale).floor()
    q2 = ((stride * bb + cellsize) / scale).floor()
    return torch.cat([q1, q2, score.unsqueeze(1), reg], dim=1)


def _bbreg(boxes, reg):
    w = boxes[:, 2] - boxes[:, 0] + 1
    h = boxes[:, 3] - boxes[:, 1] + 1
    out = boxes.clone()
    out[:, 0] = boxes[:, 0] + reg[:, 0] * w
    out[:, 1] = boxes[:, 1] + reg[:, 1] * h
    out[:, 2] = boxes[:, 2] + reg[:, 2] * w
    out[:, 3] = boxes[:, 3] + reg[:, 3] * h
    return out


def _square(boxes):
    out = boxes.clone()
    h = boxes[:, 3] - boxes[:, 1]
    w = boxes[:, 2] - boxes[:, 0]
    side = torch.maximum(w, h)
    out[:, 0] = boxes[:, 0] + w * 0.5 - side * 0.5
    out[:, 1] = boxes[:, 1] + h * 0.5 - side * 0.5
    out[:, 2] = out[:, 0] + side
    out[:, 3] = out[:, 1] + side
    return out


def _crops(img: torch.Tensor, boxes: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Resized crops (N, 3, size, size) of ``img`` (3, H, W) and the mask of the boxes that had one."""
    h, w = img.shape[1:]
    b = boxes[:, :4].trunc().int().numpy().copy()
    x, y, ex, ey = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    x[x < 1], y[y < 1] = 1, 1
    ex[ex > w], ey[ey > h] = w, h
    out, ok = [], []
    for k in range(len(b)):
        good = ey[k] > y[k] - 1 and ex[k] > x[k] - 1
        ok.append(good)
        if good:
            crop = img[:, y[k] - 1:ey[k], x[k] - 1:ex[k]].unsqueeze(0)
            out.append(interpolate(crop, size=(size, size), mode="area"))
    if not out:
        return torch.zeros(0, 3, size, size), torch.as_tensor(ok, dtype=torch.bool)
    return (torch.cat(out) - 127.5) * 0.0078125, torch.as_tensor(ok, dtype=torch.bool)


# ---------------------------------------------------------------------------------------------
# detection result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaceDetection:
    """One frame's detection.

    found: a face was detected. frame_size: ``(width, height)`` in pixels. box: ``(x1, y1, x2, y2)``
    in pixels; landmarks: (5, 2) pixel ``(x, y)`` of the left eye, right eye, nose tip, left and right
    mouth corners (image left/right); nose: the nose tip ``(x, y)`` in pixels; score: the O-net face
    probability. All ``None`` when no face was found.
    """

    found: bool
    frame_size: tuple[int, int]
    box: tuple[float, float, float, float] | None = None
    landmarks: np.ndarray | None = None
    nose: tuple[float, float] | None = None
    score: float | None = None

    @property
    def nose_pct(self) -> tuple[float, float] | None:
        """The nose as ``(x_pct, y_pct)`` of the frame (x -> yaw, y -> pitch), or ``None`` without a face."""
        if not self.found or self.nose is None:
            return None
        w, h = self.frame_size
        return (100.0 * self.nose[0] / w, 100.0 * self.nose[1] / h)


class MTCNNDetector:
    """MTCNN face + five-landmark detector on the weights shipped by facenet-pytorch.

    min_face_size: the smallest face searched, in pixels (MTCNN's ``minsize``; larger is faster: a
        wheelchair user sits close to the camera). thresholds: the P-, R- and O-net face-probability
        thresholds. factor: the scale-pyramid step. max_side: frames whose longer side exceeds it are
        downscaled first (speed; the results are mapped back to the frame's pixels); None: never.
    :meth:`detect` returns the most probable face (ties: the largest), or a not-found result.
    """

    def __init__(self, min_face_size: int = 40, thresholds: tuple[float, float, float] = (0.6, 0.7, 0.7),
                 factor: float = 0.709, max_side: int | None = 640, weights_dir: str | os.PathLike | None = None) -> None:
        if not min_face_size >= 12:
            raise ValueError(f"min_face_size must be >= 12 pixels, got {min_face_size!r}")
        if not 0.0 < factor < 1.0:
            raise ValueError(f"factor must be in (0, 1), got {factor!r}")
        self.min_face_size = float(min_face_size)
        self.thresholds = tuple(float(t) for t in thresholds)
        self.factor = float(factor)
        self.max_side = None if max_side is None else int(max_side)
        d = Path(weights_dir) if weights_dir is not None else mtcnn_weights_dir()
        self.pnet, self.rnet, self.onet = _PNet(), _RNet(), _ONet()
        for net, name in ((self.pnet, "pnet.pt"), (self.rnet, "rnet.pt"), (self.onet, "onet.pt")):
            net.load_state_dict(torch.load(d / name, map_location="cpu", weights_only=True))
            net.eval()

    # -- the cascade ----------------------------------------------------------------------------
    @torch.inference_mode()
    def detect_all(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All faces of an RGB uint8 (H, W, 3) image: boxes (N, 5: x1, y1, x2, y2, score), landmarks (N, 5, 2)."""
        img = torch.as_tensor(np.ascontiguousarray(rgb)).permute(2, 0, 1).float()
        h, w = img.shape[1:]
        m = 12.0 / self.min_face_size
        minl = min(h, w) * m
        scales, s = [], m
        while minl >= 12:
            scales.append(s)
            s *= self.factor
            minl *= self.factor
        empty = (np.zeros((0, 5), np.float32), np.zeros((0, 5, 2), np.float32))
        # stage 1: P-net over the scale pyramid
        cands = []
        for scale in scales:
            im = interpolate(img.unsqueeze(0), size=(int(h * scale + 1), int(w * scale + 1)), mode="area")
            reg, probs = self.pnet((im - 127.5) * 0.0078125)
            b = _generate_boxes(reg, probs[:, 1], scale, self.thresholds[0])
            if len(b):
                cands.append(b[_nms(b[:, :4], b[:, 4], 0.5)])
        if not cands:
            return empty
        boxes = torch.cat(cands)
        boxes = boxes[_nms(boxes[:, :4], boxes[:, 4], 0.7)]
        bw, bh = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
        boxes = torch.stack([boxes[:, 0] + boxes[:, 5] * bw, boxes[:, 1] + boxes[:, 6] * bh,
                             boxes[:, 2] + boxes[:, 7] * bw, boxes[:, 3] + boxes[:, 8] * bh, boxes[:, 4]], dim=1)
        boxes = _square(boxes)
        # stage 2: R-net refinement
        crops, ok = _crops(img, boxes, 24)
        boxes = boxes[ok]
        if len(boxes) == 0:
            return empty
        reg, probs = self.rnet(crops)
        keep = probs[:, 1] > self.thresholds[1]
        boxes = torch.cat([boxes[keep, :4], probs[keep, 1:2]], dim=1)
        reg = reg[keep]
        pick = _nms(boxes[:, :4], boxes[:, 4], 0.7)
        boxes = _square(_bbreg(boxes[pick], reg[pick]))
        if len(boxes) == 0:
            return empty
        # stage 3: O-net boxes and landmarks
        crops, ok = _crops(img, boxes, 48)
        boxes = boxes[ok]
        if len(boxes) == 0:
            return empty
        reg, pts, probs = self.onet(crops)
        keep = probs[:, 1] > self.thresholds[2]
        boxes = torch.cat([boxes[keep, :4], probs[keep, 1:2]], dim=1)
        reg, pts = reg[keep], pts[keep]
        bw = boxes[:, 2] - boxes[:, 0] + 1
        bh = boxes[:, 3] - boxes[:, 1] + 1
        px = bw[:, None] * pts[:, :5] + boxes[:, 0:1] - 1
        py = bh[:, None] * pts[:, 5:10] + boxes[:, 1:2] - 1
        points = torch.stack([px, py], dim=-1)
        boxes = _bbreg(boxes, reg)
        pick = _nms(boxes[:, :4], boxes[:, 4], 0.7, "min")
        return boxes[pick].numpy().astype(np.float32), points[pick].numpy().astype(np.float32)

    def detect(self, frame: np.ndarray, bgr: bool = True) -> FaceDetection:
        """The most probable face of one frame (uint8 (H, W, 3), BGR as OpenCV gives it unless ``bgr=False``;
        a grey (H, W) frame is accepted too)."""
        frame = np.asarray(frame)
        if frame.ndim == 2:
            frame = np.repeat(frame[..., None], 3, axis=2)
        if frame.ndim != 3 or frame.shape[2] not in (3, 4) or frame.shape[0] < 12 or frame.shape[1] < 12:
            raise ValueError(f"expected an (H, W, 3) image of at least 12x12 pixels, got shape {frame.shape}")
        h, w = frame.shape[:2]
        rgb = frame[..., :3][..., ::-1] if bgr else frame[..., :3]
        if rgb.dtype != np.uint8:
            rgb = np.clip(rgb, 0, 255).astype(np.uint8)
        k = 1.0
        if self.max_side is not None and max(h, w) > self.max_side:
            k = self.max_side / max(h, w)
            rgb = _cv2().resize(np.ascontiguousarray(rgb), (max(12, round(w * k)), max(12, round(h * k))),
                                interpolation=_cv2().INTER_AREA)
        boxes, points = self.detect_all(rgb)
        if len(boxes) == 0:
            return FaceDetection(False, (w, h))
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        i = int(np.lexsort((-area, -boxes[:, 4]))[0])
        box = tuple(float(c) / k for c in boxes[i, :4])
        lm = points[i] / k
        return FaceDetection(True, (w, h), box, lm, (float(lm[2, 0]), float(lm[2, 1])), float(boxes[i, 4]))


# ---------------------------------------------------------------------------------------------
# pipeline: detector + Sec. 5.3.2 controller
# ---------------------------------------------------------------------------------------------
def default_calibration(mode: str = "discrete") -> HeadCalibration:
    """A neutral zone at the frame centre (+-6 % yaw, +-5 % pitch) and, for continuous mode, a yaw
    range of 25-75 %; a stand-in until the user calibrates (``--calibrate-frames``)."""
    cal = HeadCalibration(pitch_centre=50.0, pitch_half_width=5.0, yaw_centre=50.0, yaw_half_width=6.0)
    return cal.with_yaw_range(25.0, 75.0) if mode == "continuous" else cal


def default_yaw_range(cal: HeadCalibration, extent: float = 25.0) -> HeadCalibration:
    """``cal`` with a stand-in yaw range (continuous mode without extreme-pose frames): ``extent`` %
    of the frame either side of the neutral centre, at least 1.5 neutral half-widths, within [0, 100]."""
    d = max(extent, 1.5 * cal.yaw_half_width)
    lo = max(0.0, cal.yaw_centre - d)
    hi = min(100.0, cal.yaw_centre + d)
    return cal.with_yaw_range(lo, hi)


@dataclass(frozen=True)
class HeadStep:
    """One frame through the pipeline: its timestamp, the detection and the command."""

    t: float
    detection: FaceDetection
    command: HeadCommand

    def to_dict(self) -> dict[str, Any]:
        c, d = self.command, self.detection
        return {"t": round(self.t, 4), "face": d.found,
                "nose_pct": None if d.nose_pct is None else [round(x, 2) for x in d.nose_pct],
                "v": round(c.v, 4), "w": round(c.w, 4), "state": c.state.value, "label": c.label}


class HeadCameraPipeline:
    """Frames -> detections -> :class:`HeadController` commands (no face -> halt).

    ``calibration=None`` uses :func:`default_calibration`; :meth:`calibrate_from` replaces it with
    one computed from recorded frames (neutral frames, and extreme frames for continuous mode).
    """

    def __init__(self, config: HeadControlConfig | None = None, calibration: HeadCalibration | None = None,
                 detector: MTCNNDetector | None = None) -> None:
        self.config = config or HeadControlConfig()
        self.detector = detector or MTCNNDetector()
        self.controller = HeadController(calibration or default_calibration(self.config.mode), self.config)

    @property
    def calibration(self) -> HeadCalibration:
        return self.controller.calibration

    def calibrate_from(self, neutral_frames, extreme_frames=None, bgr: bool = True, **kwargs) -> HeadCalibration:
        """Calibrate (Sec. 5.3.2) from frames: the neutral zone, plus the yaw range if given."""
        neutral = [self.detector.detect(f, bgr).nose_pct for f in neutral_frames]
        extreme = None if extreme_frames is None else [self.detector.detect(f, bgr).nose_pct for f in extreme_frames]
        cal = calibrate(neutral, extreme, config=self.config, **kwargs)
        if self.config.mode == "continuous" and not cal.has_yaw_range:
            cal = default_yaw_range(cal)
        self.controller = HeadController(cal, self.config)
        return cal

    def step(self, t: float, frame: np.ndarray, bgr: bool = True) -> HeadStep:
        det = self.detector.detect(frame, bgr)
        return HeadStep(float(t), det, self.controller.update(t, det.nose_pct))

    def run(self, frames) -> Iterator[HeadStep]:
        """``frames``: an iterable of ``(t, frame)`` (e.g. :func:`read_frames`)."""
        for t, frame in frames:
            yield self.step(t, frame)


# ---------------------------------------------------------------------------------------------
# capture
# ---------------------------------------------------------------------------------------------
def open_capture(source: int | str):
    """``cv2.VideoCapture`` of a webcam index (int, or a digit string) or a video file; raises if it cannot open."""
    cv2 = _cv2()
    if isinstance(source, str) and source.isdigit():
        source = int(source)
    if isinstance(source, str) and not Path(source).exists():
        raise FileNotFoundError(f"video file {source!r} not found")
    cap = cv2.VideoCapture(source)
    if not cap.isOpened():
        raise OSError(f"cannot open video source {source!r}")
    return cap


def read_frames(source: int | str, max_frames: int | None = None) -> Iterator[tuple[float, np.ndarray]]:
    """``(t, bgr_frame)`` from a webcam or a video file until it ends (or ``max_frames``).

    ``t``: for a file, the frame index over its FPS (30 if unknown), so a file replays with its own
    timing however fast it is processed; for a camera, ``time.monotonic()``.
    """
    cv2 = _cv2()
    live = isinstance(source, int) or (isinstance(source, str) and source.isdigit())
    cap = open_capture(source)
    fps = cap.get(cv2.CAP_PROP_FPS) or 0.0
    fps = fps if math.isfinite(fps) and fps > 0 else 30.0
    n = 0
    try:
        while max_frames is None or n < max_frames:
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            yield (time.monotonic() if live else n / fps), frame
            n += 1
    finally:
        cap.release()


def command_stream(source: int | str, config: HeadControlConfig | None = None,
                   calibration: HeadCalibration | None = None, calibrate_frames: int = 0,
                   extreme_frames: int = 0, max_frames: int | None = None,
                   detector: MTCNNDetector | None = None) -> Iterator[HeadStep]:
    """The head-control user input as a plain iterator of :class:`HeadStep` (one per frame).

    With ``calibrate_frames > 0`` the first that many frames (the user holding a comfortable neutral
    pose) calibrate the neutral zone, then (continuous mode) the next ``extreme_frames`` the yaw
    range; commands start after them. Otherwise ``calibration`` (or :func:`default_calibration`).
    """
    pipe = HeadCameraPipeline(config, calibration, detector)
    frames = read_frames(source, max_frames)
    if calibrate_frames > 0:
        neutral = [f for _, f in _take(frames, calibrate_frames)]
        extreme = [f for _, f in _take(frames, extreme_frames)] if extreme_frames > 0 else None
        pipe.calibrate_from(neutral, extreme)
    yield from pipe.run(frames)


def _take(it, n):
    out = []
    for _ in range(n):
        try:
            out.append(next(it))
        except StopIteration:
            break
    return out


# ---------------------------------------------------------------------------------------------
# overlay (Fig. 5.3)
# ---------------------------------------------------------------------------------------------
def draw_overlay(frame: np.ndarray, calibration: HeadCalibration, step: HeadStep | None = None) -> np.ndarray:
    """A copy of ``frame`` (BGR) with the calibration zones of Fig. 5.3 and the current state.

    Green: the neutral zone box. Blue vertical lines: the calibrated yaw range (continuous mode).
    Yellow: the face box and the five landmarks; red dot: the raw nose tip; magenta ring: the
    smoothed nose (what the controller uses). Text: the command label and ``v``, ``w``.
    """
    cv2 = _cv2()
    out = np.ascontiguousarray(frame).copy()
    if out.ndim == 2:
        out = cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)
    h, w = out.shape[:2]

    def px(x_pct, y_pct):
        return int(round(x_pct * w / 100.0)), int(round(y_pct * h / 100.0))

    x0, y0, x1, y1 = calibration.neutral_box()
    cv2.rectangle(out, px(x0, y0), px(x1, y1), (0, 200, 0), 2)
    if calibration.has_yaw_range:
        for x in (calibration.yaw_low, calibration.yaw_high):
            cv2.line(out, px(x, 0), px(x, 100), (255, 80, 0), 2)
    if step is not None:
        d, c = step.detection, step.command
        if d.found:
            b = [int(round(v)) for v in d.box]
            cv2.rectangle(out, (b[0], b[1]), (b[2], b[3]), (0, 220, 220), 1)
            for x, y in d.landmarks:
                cv2.circle(out, (int(round(x)), int(round(y))), 2, (0, 220, 220), -1)
            cv2.circle(out, (int(round(d.nose[0])), int(round(d.nose[1]))), 4, (0, 0, 255), -1)
        if c.smoothed is not None:
            cv2.circle(out, px(*c.smoothed), 7, (255, 0, 255), 2)
        text = f"{c.label}  v={c.v:+.2f} w={c.w:+.2f}" if d.found else "NO FACE - HALT"
        fs = min(1.0, max(0.35, w / 1000.0))
        org = (8, int(12 + 30 * fs))
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def has_display() -> bool:
    """Whether a window can be shown (an X/Wayland display on Linux)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def show_frame(image: np.ndarray, window: str = "wcrl head control") -> bool:
    """Show ``image`` in a window when a display exists (and OpenCV has GUI support); returns
    whether it was shown. ``q`` / Esc in the window returns ``False`` too (the caller may stop)."""
    if not has_display():
        return False
    cv2 = _cv2()
    try:
        cv2.imshow(window, image)
        return (cv2.waitKey(1) & 0xFF) not in (ord("q"), 27)
    except cv2.error:  # headless OpenCV build: no highgui
        return False


def write_head_video(path: str | os.PathLike, segments, size: tuple[int, int] = (320, 240), fps: float = 10.0,
                     detector: "MTCNNDetector | None" = None) -> Path:
    """A recorded head-movement video for tests, demos and replays: a real face (scikit-image's
    ``astronaut``, shipped with the package) moved in the frame as a head would move the nose.

    ``segments``: ``[(dx, dy, frames), ...]``: the nose ``dx``, ``dy`` pixels from the frame centre
    (``dx > 0``: the image's right = the user's left in a raw frame; ``dy < 0``: up = head raised)
    for that many frames, or ``(None, None, frames)`` for frames without a face. MJPG in an ``.avi``.
    """
    cv2 = _cv2()
    from skimage import data

    img = np.ascontiguousarray(data.astronaut()[..., ::-1])  # RGB -> BGR
    d = (detector or MTCNNDetector(min_face_size=30)).detect(img)
    if not d.found:  # pragma: no cover - the shipped image has a face
        raise RuntimeError("no face found in skimage.data.astronaut")
    w, h = size
    base = (w / 2 - d.nose[0], h / 2 - d.nose[1])
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), float(fps), (w, h))
    if not vw.isOpened():
        raise OSError(f"cannot write video {path}")
    try:
        for dx, dy, n in segments:
            if dx is None:
                frame = np.zeros((h, w, 3), np.uint8)
            else:
                m = np.float32([[1, 0, base[0] + dx], [0, 1, base[1] + dy]])
                frame = cv2.warpAffine(img, m, (w, h), borderMode=cv2.BORDER_CONSTANT, borderValue=(128, 128, 128))
            for _ in range(int(n)):
                vw.write(frame)
    finally:
        vw.release()
    return Path(path)


# ---------------------------------------------------------------------------------------------
# ROS output
# ---------------------------------------------------------------------------------------------
class TwistPublisher:
    """Publishes each command as ``geometry_msgs/Twist`` in m/s and rad/s (``v * v_max``, ``w * w_max``),
    the user input of the deployment node with ``deploy.topics.user_type: twist``. Needs rospy; use
    the same ``v_max`` / ``w_max`` as the policy's training scaling (the node divides by them)."""

    def __init__(self, topic: str = "/head_cmd", v_max: float = 1.0, w_max: float = 1.0,
                 node_name: str = "wcrl_head_control", init_node: bool = True) -> None:
        try:
            import rospy
            from geometry_msgs.msg import Twist
        except ImportError as exc:
            raise ImportError("publishing head commands needs rospy and geometry_msgs (ROS 1)") from exc
        if init_node:
            rospy.init_node(node_name, anonymous=True, disable_signals=True)
        self.rospy, self.Twist = rospy, Twist
        self.v_max, self.w_max = float(v_max), float(w_max)
        self.pub = rospy.Publisher(topic, Twist, queue_size=1)

    def message(self, command: HeadCommand):
        msg = self.Twist()
        msg.linear.x = float(command.v) * self.v_max
        msg.angular.z = float(command.w) * self.w_max
        return msg

    def publish(self, command: HeadCommand) -> None:
        self.pub.publish(self.message(command))


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------
def _load_config(args) -> HeadControlConfig:
    base: dict[str, Any] = {}
    if args.config:
        import yaml
        with open(args.config) as f:
            base = dict(yaml.safe_load(f) or {})
    else:
        import yaml
        from importlib.resources import files
        name = f"head_{args.mode or 'discrete'}.yaml"
        try:
            base = dict(yaml.safe_load(files("wcrl.conf").joinpath("interface", name).read_text()) or {})
        except (FileNotFoundError, ModuleNotFoundError, OSError):
            base = {}
    if args.mode:
        base["mode"] = args.mode
    if args.window is not None:
        base["window"] = args.window
    return HeadControlConfig.from_mapping(base)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m wcrl.interfaces.camera",
                                description="Head-control interface (Sec. 5.3): webcam/video -> (v, w) commands.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--video", help="a video file")
    src.add_argument("--camera", type=int, help="a webcam index (e.g. 0)")
    p.add_argument("--mode", choices=("discrete", "continuous"), default=None, help="default: the config's (discrete)")
    p.add_argument("--config", help="a head-control YAML (default: conf/interface/head_<mode>.yaml)")
    p.add_argument("--window", type=int, default=None, help="override the moving-average window k")
    p.add_argument("--calibration", help="a calibration JSON (HeadCalibration.to_dict)")
    p.add_argument("--calibrate-frames", type=int, default=0, help="calibrate the neutral zone on the first N frames")
    p.add_argument("--extreme-frames", type=int, default=0, help="then the yaw range on the next M frames (continuous)")
    p.add_argument("--save-calibration", help="write the calibration used to this JSON")
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--min-face", type=int, default=40, help="smallest face in pixels (larger is faster)")
    p.add_argument("--show", action="store_true", help="show the overlay window (only when a display exists)")
    p.add_argument("--overlay-dir", help="write each annotated frame as a PNG into this folder")
    p.add_argument("--ros", action="store_true", help="publish geometry_msgs/Twist (needs rospy)")
    p.add_argument("--topic", default="/head_cmd")
    p.add_argument("--v-max", type=float, default=1.0, help="m/s of v = 1 in the Twist (the policy's scaling)")
    p.add_argument("--w-max", type=float, default=1.0, help="rad/s of w = 1 in the Twist")
    args = p.parse_args(argv)

    config = _load_config(args)
    cal = None
    if args.calibration:
        cal = HeadCalibration.from_dict(json.loads(Path(args.calibration).read_text()))
    pipe = HeadCameraPipeline(config, cal, MTCNNDetector(min_face_size=args.min_face))
    frames = read_frames(args.video if args.video is not None else args.camera, args.max_frames)
    if args.calibrate_frames > 0:
        neutral = [f for _, f in _take(frames, args.calibrate_frames)]
        extreme = [f for _, f in _take(frames, args.extreme_frames)] if args.extreme_frames > 0 else None
        pipe.calibrate_from(neutral, extreme)
    if args.save_calibration:
        Path(args.save_calibration).write_text(json.dumps(pipe.calibration.to_dict(), indent=2))
    print(json.dumps({"calibration": pipe.calibration.to_dict(), "config": config.to_dict()}), flush=True)
    pub = TwistPublisher(args.topic, args.v_max, args.w_max) if args.ros else None
    if args.overlay_dir:
        Path(args.overlay_dir).mkdir(parents=True, exist_ok=True)
    show = args.show and has_display()
    if args.show and not show:
        print("no display: --show ignored", file=sys.stderr)
    n = 0
    try:
        for t, frame in frames:
            st = pipe.step(t, frame)
            print(json.dumps(st.to_dict()), flush=True)
            if pub is not None:
                pub.publish(st.command)
            if show or args.overlay_dir:
                img = draw_overlay(frame, pipe.calibration, st)
                if args.overlay_dir:
                    _cv2().imwrite(str(Path(args.overlay_dir) / f"frame_{n:05d}.png"), img)
                if show and not show_frame(img):
                    break
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        if pub is not None:  # leave the chair halted
            pub.publish(HeadCommand(0.0, 0.0, PitchState.NO_FACE, None, None, None, None, config.mode, 0.0))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
