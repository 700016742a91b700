"""A simulated head-control user (Ch. 5, Sec. 5.5 in simulation).

The autonomous user's intent ``user_action_clean`` (v, w) in [-1, 1]^2 is passed through the limits
of the head-control interface of Sec. 5.3.2 (continuous mode), and the result written as
``user_action``, like the other noise models of :mod:`wcrl.envs.users`:

1. Intended head pose, in normalised pose units (0 = the neutral pose, +-1 = the calibrated edge):
   * pitch ``1`` (head raised above the neutral zone) when the intent's ``v > v_threshold``, else
     ``0`` (neutral): the user can only ask for "forward at the fixed speed" or "stop" (discrete
     pitch; no reverse);
   * yaw: ``0`` when ``|w| < w_threshold``; otherwise the pose that Eq. 5.1 maps to the intended
     rate, i.e. the inverse of Eq. 5.1 with ``|w|`` clipped to ``[w_min, w_max]`` (``w_min = alpha *
     w_max``): ``|yaw| = nb + (|w| - w_min) / (w_max - w_min) * (1 - nb)`` with the sign of ``w``
     (left / CCW positive), ``nb`` the neutral half-width (at least ``nb + 1e-4``: Eq. 5.1 gives 0
     on the edge itself, so a user asking for ``w_min`` holds the head just beyond it).
2. Head-pose jitter: N(0, ``pose_noise``^2) per axis and step.
3. Occasional large head movements: with probability ``p_excursion`` per env and step (only when
   none is under way) a spurious excursion starts that adds an offset of magnitude
   ``excursion_size`` in a uniformly random direction of the (yaw, pitch) plane to the pose for
   ``excursion_steps`` steps (the step it starts included).
4. Smoothing lag: the moving average over the last ``window`` poses (Sec. 5.3.1's k-frame filter,
   at the env's control rate).
5. The interface: ``v = forward_speed`` when the smoothed pitch is above ``pitch_threshold`` (the
   neutral-zone edge), else 0; ``w = sign * Eq. 5.1(|yaw|, nb, 1, w_max = turn_rate, alpha)``
   (as :func:`wcrl.interfaces.head_control.continuous_yaw_rate`, vectorised): 0 inside the neutral zone, ``w_min``
   at its edge, ``w_max`` at and beyond the calibrated edge.

So ``v`` is always 0 or ``forward_speed`` and ``|w|`` is 0 or in ``[w_min, w_max]``.

Batches, resets and seeding follow :mod:`wcrl.envs.users`: any leading batch shape, state per env
(the pose window, the excursion under way); at a reset (``"_reset"`` mask) the envs being reset
start from a neutral head (the window is filled with the neutral pose, then the fresh intended pose
is pushed; no excursion under way) while the others keep their state and re-emit their last
command; one owned, seeded ``torch.Generator`` (``set_seed``), the same draws per step whatever the
state, so the same seed gives the same commands.
"""
from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from .users import SimulatedUser, _prob, register_user, reset_mask

__all__ = ["HeadControlUser"]


@register_user("head_control")
class HeadControlUser(SimulatedUser):
    """The autonomous user's intent through the head-control interface (module docstring).

    forward_speed: ``v`` while the head is raised, in (0, 1]. v_threshold: the intent's ``v`` above
        which the user raises the head. turn_rate: ``w_max`` of Eq. 5.1, in (0, 1]. alpha: ``w_min =
        alpha * w_max``, in [0, 1). neutral_half_width: ``nb``, the neutral zone's yaw half-width as a
        fraction of the calibrated range, in (0, 1). w_threshold: the intent's ``|w|`` below which the
        user keeps the head straight. pitch_threshold: the neutral zone's pitch edge, in (0, 1).
        window: k of the moving average, >= 1. p_excursion: the probability per step that a spurious
        large head movement starts. excursion_size: its offset, pose units (>= 0). excursion_steps:
        its duration in steps (>= 1). pose_noise: the jitter std, pose units (>= 0).
    """

    def __init__(self, forward_speed: float = 0.5, v_threshold: float = 0.2, turn_rate: float = 0.5,
                 alpha: float = 0.3, neutral_half_width: float = 0.2, w_threshold: float = 0.05,
                 pitch_threshold: float = 0.5, window: int = 3, p_excursion: float = 0.02,
                 excursion_size: float = 1.5, excursion_steps: int = 4, pose_noise: float = 0.05,
                 seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)

        def unit(name, x, lo_open=True, hi=1.0, hi_open=False):
            x = float(x)
            ok = (x > 0.0 if lo_open else x >= 0.0) and (x < hi if hi_open else x <= hi)
            if not (math.isfinite(x) and ok):
                raise ValueError(f"HeadControlUser {name}={x!r} out of range")
            return x

        self.forward_speed = unit("forward_speed", forward_speed)
        self.turn_rate = unit("turn_rate", turn_rate)
        self.alpha = unit("alpha", alpha, lo_open=False, hi_open=True)
        self.neutral_half_width = unit("neutral_half_width", neutral_half_width, hi_open=True)
        self.pitch_threshold = unit("pitch_threshold", pitch_threshold, hi_open=True)
        self.v_threshold = float(v_threshold)
        self.w_threshold = unit("w_threshold", w_threshold, lo_open=False)
        if isinstance(window, bool) or int(window) != window or int(window) < 1:
            raise ValueError(f"HeadControlUser window={window!r} must be an integer >= 1")
        self.window = int(window)
        self.p_excursion = _prob(p_excursion, "HeadControlUser p_excursion")
        if not float(excursion_size) >= 0.0 or not math.isfinite(float(excursion_size)):
            raise ValueError(f"HeadControlUser excursion_size={excursion_size!r} must be >= 0")
        self.excursion_size = float(excursion_size)
        if isinstance(excursion_steps, bool) or int(excursion_steps) != excursion_steps or int(excursion_steps) < 1:
            raise ValueError(f"HeadControlUser excursion_steps={excursion_steps!r} must be an integer >= 1")
        self.excursion_steps = int(excursion_steps)
        if not float(pose_noise) >= 0.0:
            raise ValueError(f"HeadControlUser pose_noise={pose_noise!r} must be >= 0")
        self.pose_noise = float(pose_noise)
        self.w_min = self.alpha * self.turn_rate
        # per-env state
        self._buf: torch.Tensor | None = None      # (*batch, window, 2) poses (yaw, pitch), newest last
        self._exc_left: torch.Tensor | None = None  # (*batch,) steps of the excursion still to come
        self._exc_off: torch.Tensor | None = None   # (*batch, 2) its offset
        self.excursion_started: torch.Tensor | None = None  # (*batch,) bool: one started this step

    # -- the pieces -----------------------------------------------------------------------------
    def intended_pose(self, clean: torch.Tensor) -> torch.Tensor:
        """(yaw, pitch) the user aims for: inverse Eq. 5.1 for the yaw, raised head for forward."""
        v, w = clean[..., 0], clean[..., 1]
        pitch = (v > self.v_threshold).to(clean.dtype)
        mag = w.abs().clamp(self.w_min, self.turn_rate)
        span = self.turn_rate - self.w_min
        frac = (mag - self.w_min) / span if span > 0 else torch.ones_like(mag)
        # just beyond the neutral edge at least: Eq. 5.1 gives 0 *on* the edge
        mag = (self.neutral_half_width + frac * (1.0 - self.neutral_half_width)).clamp(min=self.neutral_half_width + 1e-4)
        yaw = torch.sign(w) * mag
        yaw = torch.where(w.abs() < self.w_threshold, torch.zeros_like(yaw), yaw)
        return torch.stack([yaw, pitch], -1)

    def interface(self, pose: torch.Tensor) -> torch.Tensor:
        """Smoothed (yaw, pitch) -> (v, w) (Sec. 5.3.2: discrete pitch, continuous yaw by Eq. 5.1)."""
        yaw, pitch = pose[..., 0], pose[..., 1]
        v = torch.where(pitch > self.pitch_threshold, torch.full_like(pitch, self.forward_speed), torch.zeros_like(pitch))
        a = yaw.abs()
        nb = self.neutral_half_width
        ramp = self.w_min + (self.turn_rate - self.w_min) / (1.0 - nb) * (a - nb)
        mag = torch.where(a <= nb, torch.zeros_like(a), torch.where(a > 1.0, torch.full_like(a, self.turn_rate), ramp))
        return torch.stack([v, torch.sign(yaw) * mag], -1)

    def _draw(self, batch, device, dtype):
        """This step's draws, fixed in number (reproducible whatever the state): start?, angle, jitter."""
        g = self._gen_for(device)
        u = torch.rand((*batch, 2), generator=g, device=device)
        jitter = torch.randn((*batch, 2), generator=g, device=device).to(dtype)
        return u[..., 0] < self.p_excursion, u[..., 1].to(dtype) * (2 * math.pi), jitter

    def _advance(self, clean: torch.Tensor, buf, exc_left, exc_off):
        """One step from the given state: (command, new buf, new exc_left, new exc_off, started)."""
        batch = clean.shape[:-1]
        start, angle, jitter = self._draw(batch, clean.device, clean.dtype)
        start = start & (exc_left <= 0)
        off = self.excursion_size * torch.stack([torch.cos(angle), torch.sin(angle)], -1)
        exc_off = torch.where(start.unsqueeze(-1), off, exc_off)
        exc_left = torch.where(start, torch.full_like(exc_left, self.excursion_steps), exc_left)
        active = (exc_left > 0).unsqueeze(-1)
        pose = self.intended_pose(clean) + self.pose_noise * jitter + torch.where(active, exc_off, torch.zeros_like(exc_off))
        exc_left = (exc_left - 1).clamp(min=0)
        buf = torch.cat([buf[..., 1:, :], pose.unsqueeze(-2)], -2)
        cmd = self.interface(buf.mean(-2)).clamp(-1.0, 1.0).to(clean.dtype)
        return cmd, buf, exc_left, exc_off, start

    def _fresh_state(self, clean):
        b = clean.shape[:-1]
        return (torch.zeros(*b, self.window, 2, dtype=clean.dtype, device=clean.device),
                torch.zeros(b, dtype=torch.long, device=clean.device),
                torch.zeros(*b, 2, dtype=clean.dtype, device=clean.device))

    def _has_state(self, clean) -> bool:
        return (self._buf is not None and self._buf.shape[:-2] == clean.shape[:-1]
                and self._buf.device == clean.device and self._buf.dtype == clean.dtype)

    # -- transform hooks ------------------------------------------------------------------------
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        clean = self._clean(next_tensordict)
        if not self._has_state(clean):
            self._buf, self._exc_left, self._exc_off = self._fresh_state(clean)  # first step without a reset
        out, self._buf, self._exc_left, self._exc_off, self.excursion_started = self._advance(
            clean, self._buf, self._exc_left, self._exc_off)
        self._prev = out.detach().clone()
        next_tensordict.set(self.out_keys[0], out)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        clean = self._clean(tensordict_reset)
        mask = reset_mask(tensordict, clean.shape[:-1], clean.device)
        fbuf, fleft, foff = self._fresh_state(clean)
        if not self._has_state(clean) or self._prev is None or self._prev.shape != clean.shape:
            mask = torch.ones_like(mask)
            self._buf, self._exc_left, self._exc_off = fbuf, fleft, foff
            self._prev = torch.zeros_like(clean)
        out, nbuf, nleft, noff, started = self._advance(clean, fbuf, fleft, foff)
        m1, m3 = mask.unsqueeze(-1), mask[..., None, None]
        self._buf = torch.where(m3, nbuf, self._buf)
        self._exc_left = torch.where(mask, nleft, self._exc_left)
        self._exc_off = torch.where(m1, noff, self._exc_off)
        self.excursion_started = started & mask
        out = torch.where(m1, out, self._prev.to(out.dtype))
        self._prev = out.detach().clone()
        tensordict_reset.set(self.out_keys[0], out)
        return tensordict_reset

    def extra_repr(self) -> str:
        return (f"forward_speed={self.forward_speed}, turn_rate={self.turn_rate}, alpha={self.alpha}, "
                f"window={self.window}, p_excursion={self.p_excursion}, excursion_steps={self.excursion_steps}")

