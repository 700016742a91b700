"""Head pose -> wheelchair command: the vision-based head-control interface of Ch. 5 (Sec. 5.3).

Pure Python/NumPy, no camera dependency: the camera pipeline (face detection, nose-tip landmark,
Sec. 5.3.1) is a separate step that feeds this module one nose position per frame.

Input, per frame (Sec. 5.3.1)
    ``nose = (x_pct, y_pct)``: the nose tip as percentages of the frame, in image coordinates
    (origin at the top-left corner; ``x_pct`` = column / width * 100 grows to the right of the
    image, ``y_pct`` = row / height * 100 grows *downwards*). The vertical position stands for the
    head's pitch, the horizontal one for its yaw. ``None``, a NaN/inf coordinate or a coordinate
    outside [0, 100] means "no face / no valid pose". Each frame comes with its timestamp ``t`` in
    seconds (the camera's, not the wall clock), non-decreasing.

Directions
    * Pitch: with ``pitch_up_is_forward=True`` (default) the nose *above* the neutral box in the
      image (smaller ``y_pct``, head raised) is the "above the neutral zone" region that drives
      forward, as Sec. 5.3.2 reads ("exceeds the upper bound of the neutral zone in the vertical
      direction"); ``False`` swaps the two sides (nodding down drives forward).
    * Yaw: a camera facing the user sees them face to face, so when the user turns their head to
      *their* left the nose moves to the *right* of a raw (un-mirrored) image (larger ``x_pct``).
      ``mirror=False`` (default) assumes such a raw frame; ``mirror=True`` is for a selfie-style,
      horizontally flipped frame, where the user's left is the image's left (smaller ``x_pct``).
      Head turned to the user's left -> ``w > 0``.

Output: :class:`HeadCommand`, a normalised ``(v, w)`` in [-1, 1]^2 with the wheelchair env's
action convention (``v`` forward positive, ``w`` counter-clockwise = left positive; the env scales
them by the robot's maximum speeds), plus the state and regions for an on-screen overlay.

Pieces and the thesis text they implement
    * :class:`MovingAverage`: the k-frame sliding-window mean of Sec. 5.3.1 ("Smoothing the input"),
      in its incremental form p_{n+1} = p_n + (p_{n+1} - p_{n-k+1}) / k (running sum, O(1) a frame).
    * :func:`calibrate_neutral_zone`, :func:`calibrate_yaw_range`, :class:`HeadCalibration`: the
      calibration phase of Sec. 5.3.2 ("Discrete control": the neutral zone; "Continuous control":
      the maximum comfortable yaw range); Fig. 5.3 draws both boxes.
    * :class:`HeadController`: the pitch state machine of Sec. 5.3.2 "Discrete control" (shared by
      both modes), the discrete yaw mapping (fixed turn rate while held) and, in continuous mode,
      the yaw mapping of Eq. 5.1 (:func:`continuous_yaw_rate`). Sec. 5.3.2 first paragraph: no
      face or no valid pose -> no command (the chair halts).

Pitch state machine (Sec. 5.3.2; region = where the smoothed pitch lies relative to the neutral
zone: ABOVE = beyond the forward-side edge, BELOW = beyond the other edge, NEUTRAL = inside or on
an edge; states and their ``v``: IDLE 0, FORWARD ``+forward_speed``, STOPPING 0, REVERSE
``-reverse_speed``, NO_FACE / ACQUIRING 0)::

    state \\ region   ABOVE      NEUTRAL                       BELOW
    IDLE             FORWARD    IDLE                          STOPPING (dwell timer starts)
    FORWARD          FORWARD    FORWARD (latched)             STOPPING (dwell timer starts)
    STOPPING         FORWARD    IDLE (pending reverse         REVERSE once t - t_below >= dwell_time,
                                cancelled)                    else STOPPING
    REVERSE          FORWARD    IDLE (reverse cancelled);     REVERSE
                                REVERSE if reverse_latched
    any              (no face / invalid pose) -> NO_FACE: halt, latch and dwell timer cleared,
                     moving-average window emptied; then ACQUIRING (halted) until the window
                     holds k frames again (``wait_full_window``), then IDLE-based as above.

So returning into the neutral zone *from above* keeps the forward latch ("remains so as long as
the vertical position does not exceed the lower bound"); returning *from below* stops: a pending
reverse (still in the dwell) is cancelled, and so is an active reverse unless
``reverse_latched=True``. The thesis's "Reverse can then be cancelled by again exceeding the upper
vertical bound" reads as if reverse also latched through the neutral zone; ``reverse_latched=True``
gives that reading. The default stops instead, so the user can stop a reverse without first
driving forward. Going above always cancels reverse and drives forward.

Yaw (both modes): never latched ("the head position needs to remain either right or left, and
beyond the neutral thresholds, to maintain a non-zero angular speed"); it applies in IDLE, FORWARD,
STOPPING and REVERSE alike (turning on the spot when ``v == 0``), never while halted.
Discrete mode: ``w = +-turn_rate`` beyond the left/right neutral edge. Continuous mode: Eq. 5.1 with
``w_max = turn_rate``, ``w_min = alpha * w_max``.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from enum import Enum
from typing import Any

import numpy as np

from ..options import dataclass_from_mapping

MODES = ("discrete", "continuous")


# ---------------------------------------------------------------------------------------------
# config
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HeadControlConfig:
    """Head-control settings (Sec. 5.3.2). The thesis gives no numbers; the defaults are ours.

    Speeds are fractions of the robot's maximum speeds (the env's normalised action).

    mode: ``"discrete"`` (DM, fixed turn rate) or ``"continuous"`` (CM, yaw mapped by Eq. 5.1).
    forward_speed: ``v`` while driving forward, in (0, 1]. Default 0.5.
    reverse_speed: ``|v|`` while reversing (``v = -reverse_speed``), in (0, 1]. Default 0.3.
    turn_rate: ``|w|`` while turning in DM, and ``w_max`` of Eq. 5.1 in CM, in (0, 1]. Default 0.5.
    dwell_time: seconds the smoothed pitch must stay below the neutral zone before reverse is
        enabled, >= 0 (0: reverse on the first frame below). Default 1.0.
    window: k, the number of frames in the moving average (Sec. 5.3.1), >= 1. Default 10
        (a third of a second at the ~30 Hz the thesis reports on a Jetson).
    alpha: a of Eq. 5.1, ``w_min = alpha * w_max`` at the neutral-zone edge, in [0, 1). Default 0.3.
    mirror: the frames are horizontally flipped (selfie view): the user's left is the image's
        left. Default False (raw camera frame: the user's left is the image's right).
    pitch_up_is_forward: the nose above the neutral box in the image (head raised) drives forward.
        Default True; False: the nose below the box (nodding down) drives forward.
    reverse_latched: an active reverse stays on when the pitch returns into the neutral zone, until
        the pitch goes above it (the thesis's literal reading). Default False: returning stops.
    wait_full_window: after the face is (re)acquired, stay halted until the moving average holds k
        frames, so a single noisy first frame cannot move the chair. Default True.
    """

    mode: str = "discrete"
    forward_speed: float = 0.5
    reverse_speed: float = 0.3
    turn_rate: float = 0.5
    dwell_time: float = 1.0
    window: int = 10
    alpha: float = 0.3
    mirror: bool = False
    pitch_up_is_forward: bool = True
    reverse_latched: bool = False
    wait_full_window: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"head control {name}={getattr(self, name)!r}: {why}")

        if self.mode not in MODES:
            raise bad("mode", f"expected one of {list(MODES)}")
        for name in ("forward_speed", "reverse_speed", "turn_rate"):
            x = getattr(self, name)
            if not _is_real(x) or not 0.0 < x <= 1.0:
                raise bad(name, "must be a number in (0, 1] (a fraction of the maximum speed)")
        if not _is_real(self.dwell_time) or not (math.isfinite(self.dwell_time) and self.dwell_time >= 0.0):
            raise bad("dwell_time", "must be a finite number of seconds >= 0")
        if isinstance(self.window, bool) or not isinstance(self.window, (int, np.integer)) or self.window < 1:
            raise bad("window", "must be an integer >= 1 (frames in the moving average)")
        if not _is_real(self.alpha) or not 0.0 <= self.alpha < 1.0:
            raise bad("alpha", "must be a number in [0, 1) (Eq. 5.1: w_min = alpha * w_max)")
        for name in ("mirror", "pitch_up_is_forward", "reverse_latched", "wait_full_window"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise bad(name, "must be true or false")

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any] | None) -> "HeadControlConfig":
        """Build from a config mapping (e.g. ``conf/interface/head_*.yaml``), naming unknown keys."""
        return dataclass_from_mapping(cls, cfg, "head control")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)) and not math.isnan(x)


# ---------------------------------------------------------------------------------------------
# input validation
# ---------------------------------------------------------------------------------------------
def valid_nose(nose: Sequence[float] | None) -> tuple[float, float] | None:
    """``(x_pct, y_pct)`` as floats, or ``None`` for no face / an invalid pose (Sec. 5.3.2).

    Invalid: ``None``, a NaN or infinite coordinate, or one outside [0, 100]. Anything that is not
    a pair of numbers raises ``ValueError`` (a caller bug, not a lost face).
    """
    if nose is None:
        return None
    try:
        x, y = (float(c) for c in nose)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"nose position must be a pair (x_pct, y_pct) or None, got {nose!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)) or not (0.0 <= x <= 100.0 and 0.0 <= y <= 100.0):
        return None
    return x, y


# ---------------------------------------------------------------------------------------------
# smoothing (Sec. 5.3.1)
# ---------------------------------------------------------------------------------------------
class MovingAverage:
    """Sliding-window mean over the last ``k`` samples (Sec. 5.3.1, "Smoothing the input").

    Incremental form of the thesis: once the window is full, a new sample ``p_{n+1}`` enters and the
    oldest ``p_{n-k+1}`` drops out, ``mean_{n+1} = mean_n + (p_{n+1} - p_{n-k+1}) / k``, kept as a
    running sum over a ring buffer: O(1) a sample (the sum is re-added exactly from the buffer once
    every ``1024 * k`` samples, amortised O(1), so rounding cannot drift over hours of driving).
    Before the window is full the mean is over the samples so far. :meth:`reset` empties it (done
    when the face is lost).
    """

    RESYNC = 1024

    def __init__(self, k: int, dim: int = 2) -> None:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"moving average window k={k!r} must be an integer >= 1")
        self.k = int(k)
        self.dim = int(dim)
        self._buf = np.zeros((self.k, self.dim))
        self._sum = np.zeros(self.dim)
        self._next = 0
        self._count = 0
        self._since_resync = 0

    def reset(self) -> None:
        self._sum[:] = 0.0
        self._next = 0
        self._count = 0
        self._since_resync = 0

    def __len__(self) -> int:
        return self._count

    @property
    def full(self) -> bool:
        return self._count == self.k

    @property
    def mean(self) -> np.ndarray | None:
        return None if self._count == 0 else self._sum / self._count

    def push(self, value: Sequence[float] | float) -> np.ndarray:
        """Add one sample (finite, ``dim`` values) and return the new mean (a fresh array)."""
        v = np.asarray(value, dtype=float).reshape(self.dim)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"moving average sample must be finite, got {value!r}")
        if self._count == self.k:
            self._sum += v - self._buf[self._next]  # p_{n+1} in, p_{n-k+1} out
        else:
            self._sum += v
            self._count += 1
        self._buf[self._next] = v
        self._next = (self._next + 1) % self.k
        self._since_resync += 1
        if self._since_resync >= self.RESYNC * self.k and self.full:
            self._sum = self._buf.sum(axis=0)
            self._since_resync = 0
        return self._sum / self._count


# ---------------------------------------------------------------------------------------------
# calibration (Sec. 5.3.2)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HeadCalibration:
    """The user's calibration (Sec. 5.3.2, Fig. 5.3), in image percentages as the camera gives them.

    pitch_centre, pitch_half_width: the neutral zone's vertical centre and half-height (% of the
        frame height, from the top).
    yaw_centre, yaw_half_width: its horizontal centre and half-width (% of the frame width, from
        the image's left edge).
    yaw_low, yaw_high: continuous mode only: the calibrated maximum comfortable horizontal nose
        positions, on the image-left side (``yaw_low < yaw_centre - yaw_half_width``) and the
        image-right side (``yaw_high > yaw_centre + yaw_half_width``); which of them is the user's
        left depends on :attr:`HeadControlConfig.mirror`. Both ``None`` when not calibrated.

    Stored in image coordinates so the same calibration draws directly as the overlay's boxes.
    :meth:`to_dict` / :meth:`from_dict` give a JSON-able round trip.
    """

    pitch_centre: float
    pitch_half_width: float
    yaw_centre: float
    yaw_half_width: float
    yaw_low: float | None = None
    yaw_high: float | None = None

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"head calibration {name}={getattr(self, name)!r}: {why}")

        for name in ("pitch_centre", "yaw_centre"):
            x = getattr(self, name)
            if not _is_real(x) or not 0.0 <= x <= 100.0:
                raise bad(name, "must be a percentage of the frame in [0, 100]")
        for name in ("pitch_half_width", "yaw_half_width"):
            x = getattr(self, name)
            if not _is_real(x) or not (math.isfinite(x) and x > 0.0):
                raise bad(name, "must be a positive finite percentage")
        if (self.yaw_low is None) != (self.yaw_high is None):
            raise ValueError("head calibration needs both yaw_low and yaw_high, or neither")
        if self.yaw_low is not None:
            for name in ("yaw_low", "yaw_high"):
                x = getattr(self, name)
                if not _is_real(x) or not 0.0 <= x <= 100.0:
                    raise bad(name, "must be a percentage of the frame in [0, 100]")
            if not self.yaw_low < self.yaw_centre - self.yaw_half_width:
                raise bad("yaw_low", f"the image-left yaw extreme must lie outside the neutral zone "
                                     f"(< {self.yaw_centre - self.yaw_half_width:g}); recalibrate")
            if not self.yaw_high > self.yaw_centre + self.yaw_half_width:
                raise bad("yaw_high", f"the image-right yaw extreme must lie outside the neutral zone "
                                      f"(> {self.yaw_centre + self.yaw_half_width:g}); recalibrate")

    @property
    def has_yaw_range(self) -> bool:
        return self.yaw_low is not None

    def neutral_box(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the neutral zone, image %, for the overlay."""
        return (self.yaw_centre - self.yaw_half_width, self.pitch_centre - self.pitch_half_width,
                self.yaw_centre + self.yaw_half_width, self.pitch_centre + self.pitch_half_width)

    def with_yaw_range(self, yaw_low: float, yaw_high: float) -> "HeadCalibration":
        return replace(self, yaw_low=float(yaw_low), yaw_high=float(yaw_high))

    def to_dict(self) -> dict[str, float | None]:
        return {f.name: (None if getattr(self, f.name) is None else float(getattr(self, f.name))) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "HeadCalibration":
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ``ValueError``."""
        missing = sorted({"pitch_centre", "pitch_half_width", "yaw_centre", "yaw_half_width"} - set(d))
        if missing:
            raise ValueError(f"head calibration is missing {missing}")
        return dataclass_from_mapping(cls, d, "head calibration")


def _valid_samples(samples: Iterable[Sequence[float] | None]) -> list[tuple[float, float] | None]:
    return [valid_nose(s) for s in samples]


def calibrate_neutral_zone(samples: Iterable[Sequence[float] | None], k_std: float = 3.0,
                           min_half_width: float = 2.0, min_samples: int = 10) -> HeadCalibration:
    """The neutral zone from a recorded stream of neutral poses (Sec. 5.3.2, "Discrete control").

    The thesis takes the zone from the extremes of the estimates while the user moves the head very
    slightly around their comfortable straight position; we use the more outlier-robust
    ``centre = mean``, ``half_width = max(k_std * std, min_half_width)`` per axis (image %), over
    the valid frames (lost-face frames are skipped). Fewer than ``min_samples`` valid frames raises
    ``ValueError``.
    """
    if not (_is_real(k_std) and k_std > 0 and _is_real(min_half_width) and min_half_width > 0):
        raise ValueError(f"calibration needs k_std > 0 and min_half_width > 0, got {k_std!r}, {min_half_width!r}")
    pts = np.array([p for p in _valid_samples(samples) if p is not None], dtype=float).reshape(-1, 2)
    if len(pts) < max(1, min_samples):
        raise ValueError(f"neutral-zone calibration needs at least {min_samples} frames with a valid face, got {len(pts)}")
    mean = pts.mean(axis=0)
    half = np.maximum(k_std * pts.std(axis=0), min_half_width)
    return HeadCalibration(pitch_centre=float(mean[1]), pitch_half_width=float(half[1]),
                           yaw_centre=float(mean[0]), yaw_half_width=float(half[0]))


def calibrate_yaw_range(samples: Iterable[Sequence[float] | None], calibration: HeadCalibration,
                        window: int = HeadControlConfig.window) -> HeadCalibration:
    """Add the maximum comfortable yaw range (Sec. 5.3.2, "Continuous control") to a calibration.

    ``samples``: a recorded stream of extreme poses (the user turning as far left and right as is
    comfortable, holding each for a moment). The edges are the smallest and largest horizontal
    positions of the stream smoothed by the same k-frame moving average used when driving (only
    full windows count; a lost face empties the window), so the smoothed signal can reach them
    (``w_max`` is attainable). Pass ``window = config.window``. Raises ``ValueError`` when no full
    window was seen or an edge falls inside the neutral zone.
    """
    avg = MovingAverage(window, dim=1)
    lo, hi = math.inf, -math.inf
    for p in _valid_samples(samples):
        if p is None:
            avg.reset()
            continue
        m = float(avg.push(p[0])[0])
        if avg.full:
            lo, hi = min(lo, m), max(hi, m)
    if not math.isfinite(lo):
        raise ValueError(f"yaw-range calibration needs at least {window} consecutive frames with a valid face")
    return calibration.with_yaw_range(lo, hi)


def calibrate(neutral_samples: Iterable[Sequence[float] | None],
              extreme_samples: Iterable[Sequence[float] | None] | None = None,
              config: HeadControlConfig | None = None, **neutral_kwargs: Any) -> HeadCalibration:
    """Both calibration steps: the neutral zone, then (if given) the yaw range with ``config.window``."""
    config = config or HeadControlConfig()
    cal = calibrate_neutral_zone(neutral_samples, **neutral_kwargs)
    if extreme_samples is not None:
        cal = calibrate_yaw_range(extreme_samples, cal, window=config.window)
    return cal


# ---------------------------------------------------------------------------------------------
# Eq. 5.1
# ---------------------------------------------------------------------------------------------
def continuous_yaw_rate(y: float, nb: float, b: float, w_max: float, alpha: float) -> float:
    """Eq. 5.1: angular speed magnitude for one turning side.

    ``y`` the smoothed yaw, ``nb`` the neutral-zone boundary and ``b`` the calibrated outer boundary
    on that side, all on an axis that grows towards that side (``b > nb``)::

        w(y) = 0                                                 y <= nb
               w_min + (w_max - w_min) / (b - nb) * (y - nb)      nb < y <= b
               w_max                                             otherwise,   w_min = alpha * w_max

    (So the rate jumps from 0 to ``w_min`` on leaving the neutral zone.) The caller gives the sign.
    """
    if not b > nb:
        raise ValueError(f"Eq. 5.1 needs the outer boundary beyond the neutral one, got nb={nb!r}, b={b!r}")
    if y <= nb:
        return 0.0
    if y > b:
        return float(w_max)
    w_min = alpha * w_max
    return float(w_min + (w_max - w_min) / (b - nb) * (y - nb))


# ---------------------------------------------------------------------------------------------
# controller (Sec. 5.3.2)
# ---------------------------------------------------------------------------------------------
class PitchState(str, Enum):
    """States of the pitch state machine (see the module docstring's table)."""

    NO_FACE = "no_face"      # no face / invalid pose: halt, everything cleared
    ACQUIRING = "acquiring"  # face back, moving-average window still filling: halt
    IDLE = "idle"            # v = 0
    FORWARD = "forward"      # v = +forward_speed, latched through the neutral zone
    STOPPING = "stopping"    # below the zone, v = 0, dwell timer running towards reverse
    REVERSE = "reverse"      # v = -reverse_speed


class PitchRegion(str, Enum):
    ABOVE = "above"      # beyond the forward-side edge of the neutral zone
    NEUTRAL = "neutral"  # inside the zone or on an edge
    BELOW = "below"      # beyond the other edge


class YawRegion(str, Enum):
    LEFT = "left"        # the user's left (after resolving ``mirror``): w > 0
    NEUTRAL = "neutral"
    RIGHT = "right"      # the user's right: w < 0


@dataclass(frozen=True)
class HeadCommand:
    """One frame's command and what an overlay needs to show.

    v, w: the normalised command in [-1, 1] (env action convention: v forward +, w left/CCW +).
    state: the pitch state after this frame; pitch_region / yaw_region: where the smoothed pose lies
    (``None`` while halted); smoothed: the smoothed ``(x_pct, y_pct)`` (``None`` without a face);
    dwell_remaining: seconds until reverse while STOPPING, else ``None``; mode: "discrete" or
    "continuous"; t: the frame's timestamp.
    """

    v: float
    w: float
    state: PitchState
    pitch_region: PitchRegion | None
    yaw_region: YawRegion | None
    smoothed: tuple[float, float] | None
    dwell_remaining: float | None
    mode: str
    t: float

    @property
    def halted(self) -> bool:
        return self.state in (PitchState.NO_FACE, PitchState.ACQUIRING)

    @property
    def action(self) -> np.ndarray:
        """``[v, w]`` as float32, ready for the wheelchair env."""
        return np.array([self.v, self.w], dtype=np.float32)

    @property
    def label(self) -> str:
        """Short overlay text, e.g. ``"FORWARD LEFT"`` or ``"STOPPING (reverse in 0.4 s)"``."""
        s = self.state.value.upper().replace("_", " ")
        if self.yaw_region is not None and self.yaw_region is not YawRegion.NEUTRAL and self.w != 0.0:
            s += " " + self.yaw_region.value.upper()
        if self.dwell_remaining is not None:
            s += f" (reverse in {self.dwell_remaining:.1f} s)"
        return s


class HeadController:
    """Smoothed nose position -> ``(v, w)`` (Sec. 5.3.2; the state machine is in the module docstring).

    ``update(t, nose)`` once per camera frame. Halts (``v = w = 0``), clears the forward/reverse latch
    and the dwell timer, and empties the moving average whenever the face is lost or the pose is
    invalid. Continuous mode needs a calibration with a yaw range (:func:`calibrate_yaw_range`).
    """

    def __init__(self, calibration: HeadCalibration, config: HeadControlConfig | None = None) -> None:
        self.config = config or HeadControlConfig()
        self.calibration = calibration
        if self.config.mode == "continuous" and not calibration.has_yaw_range:
            raise ValueError("continuous head control needs a calibration with the yaw range "
                             "(yaw_low, yaw_high): run calibrate_yaw_range")
        c, cal = self.config, calibration
        self._avg = MovingAverage(c.window, dim=2)
        # pitch: displacement towards the forward side, from the zone's centre
        self._pitch_sign = 1.0 if c.pitch_up_is_forward else -1.0  # image y grows downwards
        # yaw: displacement towards the user's left; raw frame: user's left = image right (+x)
        self._left_sign = -1.0 if c.mirror else 1.0
        self._left_extent = self._right_extent = None  # Eq. 5.1's b - centre, per side (CM only)
        if cal.has_yaw_range:
            image_right = cal.yaw_high - cal.yaw_centre
            image_left = cal.yaw_centre - cal.yaw_low
            self._left_extent, self._right_extent = (image_left, image_right) if c.mirror else (image_right, image_left)
        self._last_t: float | None = None
        self.reset()

    # -- state ----------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to NO_FACE: latch, dwell timer and moving average cleared (the time base is kept)."""
        self._avg.reset()
        self._state = PitchState.NO_FACE
        self._below_since: float | None = None

    @property
    def state(self) -> PitchState:
        return self._state

    # -- mapping --------------------------------------------------------------------------------
    def pitch_region(self, y_pct: float) -> PitchRegion:
        d = self._pitch_sign * (self.calibration.pitch_centre - y_pct)
        if d > self.calibration.pitch_half_width:
            return PitchRegion.ABOVE
        if d < -self.calibration.pitch_half_width:
            return PitchRegion.BELOW
        return PitchRegion.NEUTRAL

    def yaw_command(self, x_pct: float) -> tuple[YawRegion, float]:
        """Yaw region and ``w``: ``+-turn_rate`` (discrete) or Eq. 5.1 (continuous); never latched."""
        cal, c = self.calibration, self.config
        d = self._left_sign * (x_pct - cal.yaw_centre)  # towards the user's left
        nb = cal.yaw_half_width
        if d > nb:
            region, sign, extent = YawRegion.LEFT, 1.0, self._left_extent
        elif d < -nb:
            region, sign, extent, d = YawRegion.RIGHT, -1.0, self._right_extent, -d
        else:
            return YawRegion.NEUTRAL, 0.0
        if c.mode == "discrete":
            return region, sign * c.turn_rate
        return region, sign * continuous_yaw_rate(d, nb, extent, c.turn_rate, c.alpha)

    def _step_pitch(self, region: PitchRegion, t: float) -> None:
        s = self._state
        if region is PitchRegion.ABOVE:
            s, self._below_since = PitchState.FORWARD, None  # also cancels a (pending) reverse
        elif region is PitchRegion.BELOW:
            if s not in (PitchState.STOPPING, PitchState.REVERSE):
                s, self._below_since = PitchState.STOPPING, t
            if s is PitchState.STOPPING and t - self._below_since >= self.config.dwell_time:
                s, self._below_since = PitchState.REVERSE, None
        else:  # NEUTRAL
            if s is PitchState.FORWARD or (s is PitchState.REVERSE and self.config.reverse_latched):
                pass  # latched
            else:
                s, self._below_since = PitchState.IDLE, None
        self._state = s

    # -- per frame ------------------------------------------------------------------------------
    def update(self, t: float, nose: Sequence[float] | None) -> HeadCommand:
        """One camera frame: timestamp ``t`` (s, non-decreasing) and the nose ``(x_pct, y_pct)`` or None."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"frame timestamp must be finite, got {t!r}")
        if self._last_t is not None and t < self._last_t:
            raise ValueError(f"frame timestamps must not go backwards: {t!r} after {self._last_t!r}")
        self._last_t = t
        mode = self.config.mode
        p = valid_nose(nose)
        if p is None:  # Sec. 5.3.2: no face / no valid pose -> no command, the chair halts
            self.reset()
            return HeadCommand(0.0, 0.0, PitchState.NO_FACE, None, None, None, None, mode, t)
        x, y = (float(m) for m in self._avg.push(p))
        if self.config.wait_full_window and not self._avg.full:
            self._state, self._below_since = PitchState.ACQUIRING, None
            return HeadCommand(0.0, 0.0, PitchState.ACQUIRING, None, None, (x, y), None, mode, t)
        region = self.pitch_region(y)
        self._step_pitch(region, t)
        yaw_region, w = self.yaw_command(x)
        v = {PitchState.FORWARD: self.config.forward_speed,
             PitchState.REVERSE: -self.config.reverse_speed}.get(self._state, 0.0)
        dwell = (max(0.0, self.config.dwell_time - (t - self._below_since))
                 if self._state is PitchState.STOPPING else None)
        return HeadCommand(float(v), float(np.clip(w, -1.0, 1.0)), self._state, region, yaw_region, (x, y), dwell, mode, t)
