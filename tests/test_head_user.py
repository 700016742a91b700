"""The simulated head-control user (wcrl.envs.head_user): bounds, constant forward speed, lag,
excursion rate, seeding, batched partial resets, and the shared-control env with user=head_control."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from wcrl.envs.head_user import HeadControlUser
from wcrl.interfaces.head_control import continuous_yaw_rate


def _td(clean: torch.Tensor) -> TensorDict:
    return TensorDict({"user_action_clean": clean}, batch_size=clean.shape[:-1])


def _run(user, cleans: torch.Tensor, record_starts: bool = False):
    """cleans (T, N, 2) -> commands (T, N, 2); the first step is a reset."""
    outs = [user._reset(None, _td(cleans[0]))["user_action"]]
    starts = [user.excursion_started.clone()]
    for t in range(1, len(cleans)):
        outs.append(user._call(_td(cleans[t]))["user_action"])
        starts.append(user.excursion_started.clone())
    return (torch.stack(outs), torch.stack(starts)) if record_starts else torch.stack(outs)


def _quiet(**kw):
    base = dict(p_excursion=0.0, pose_noise=0.0, window=4, seed=0)
    base.update(kw)
    return HeadControlUser(**base)


def test_shapes_bounds_and_constant_forward_speed():
    u = HeadControlUser(forward_speed=0.4, turn_rate=0.6, alpha=0.25, p_excursion=0.1, seed=1)
    g = torch.Generator().manual_seed(0)
    cleans = torch.rand(400, 8, 2, generator=g) * 2 - 1
    out = _run(u, cleans)
    assert out.shape == (400, 8, 2) and out.dtype == torch.float32
    v, w = out[..., 0], out[..., 1]
    assert torch.allclose(v.unique(), torch.tensor([0.0, 0.4]))  # only stop or the fixed speed
    a = w.abs()
    assert bool(((a == 0) | ((a >= 0.25 * 0.6 - 1e-6) & (a <= 0.6 + 1e-6))).all())  # 0 or in [w_min, w_max]
    assert (a > 0).any() and (a == 0).any()
    # never reverses, whatever the intent
    out = _run(_quiet(forward_speed=0.4), torch.tensor([[-1.0, 0.0]]).expand(20, 1, 2))
    assert bool((out[..., 0] == 0).all())


def test_quiet_steady_state_is_eq_5_1():
    u = _quiet(turn_rate=0.8, alpha=0.3, neutral_half_width=0.2, window=1)
    for w in (0.0, 0.03, 0.24, 0.4, 0.6, 0.8, 1.0, -0.5):
        out = _run(u, torch.tensor([[0.9, w]]).expand(3, 1, 2))[-1, 0]
        assert out[0] == pytest.approx(u.forward_speed)
        if abs(w) < u.w_threshold:
            assert out[1] == 0
        else:  # the inverse of Eq. 5.1 then Eq. 5.1: the intended rate, clipped to [w_min, w_max]
            assert out[1] == pytest.approx(math.copysign(min(max(abs(w), 0.24), 0.8), w), abs=1e-3)
    # and the vectorised Eq. 5.1 matches the scalar one of the interface
    poses = torch.linspace(-1.3, 1.3, 53)
    got = u.interface(torch.stack([poses, torch.zeros_like(poses)], -1))[..., 1]
    ref = [math.copysign(continuous_yaw_rate(abs(p), 0.2, 1.0, 0.8, 0.3), p) for p in poses.tolist()]
    assert torch.allclose(got, torch.tensor(ref), atol=1e-6)


def test_lag_step_response():
    k = 4
    u = _quiet(window=k, turn_rate=0.5, neutral_half_width=0.2)
    cleans = torch.zeros(12, 1, 2)
    cleans[3:] = torch.tensor([1.0, 1.0])  # intent: forward and full left from step 3
    out = _run(u, cleans)[:, 0]
    assert bool((out[:3] == 0).all())
    # pitch: the smoothed pose j/k passes the 0.5 edge at j = 3 (> k/2): forward from step 3 + 2
    assert out[3:5, 0].tolist() == [0, 0] and bool((out[5:, 0] == u.forward_speed).all())
    # yaw: j/k > nb from the first step; rises monotonically, reaches w_max once the window is full
    w = out[3:, 1]
    assert bool((w[1:] >= w[:-1]).all()) and 0 < w[0] < w[2] < 0.5
    assert w[k - 1] == pytest.approx(0.5) and bool((w[k - 1:] == w[k - 1]).all())
    # and back: release -> stops after the lag, not at once
    cleans2 = torch.cat([torch.ones(8, 1, 2), torch.zeros(6, 1, 2)])
    out2 = _run(_quiet(window=k), cleans2)[:, 0]
    assert out2[8, 0] == u.forward_speed and out2[8 + k - 1, 0] == 0 and out2[8 + k - 1, 1] == 0


@pytest.mark.slow
def test_excursions_at_configured_rate():
    p, d, T, N = 0.05, 3, 2000, 8
    u = HeadControlUser(p_excursion=p, excursion_steps=d, excursion_size=1.5, pose_noise=0.0, window=1, seed=7)
    out, starts = _run(u, torch.zeros(T, N, 2), record_starts=True)
    # starts happen only when no excursion is under way: a start rate of p among the idle steps
    n_start = starts.sum().item()
    idle = T * N - n_start * d  # steps not covered by an excursion (near enough at the end)
    assert abs(n_start / idle - p) < 5 * math.sqrt(p * (1 - p) / idle)
    # with a zero intent every non-zero command comes from an excursion and vice versa (window 1)
    moving = (out != 0).any(-1)
    covered = torch.zeros_like(moving)
    for lag in range(d):
        covered[lag:] |= starts[: T - lag]
    assert bool((moving <= covered).all())
    assert moving.float().mean().item() > 0.5 * covered.float().mean().item()  # size 1.5 is large: most show


def test_reproducible_with_seed():
    cleans = torch.rand(60, 3, 2, generator=torch.Generator().manual_seed(1)) * 2 - 1
    a = _run(HeadControlUser(p_excursion=0.2, seed=5), cleans)
    b = _run(HeadControlUser(p_excursion=0.2, seed=5), cleans)
    c = _run(HeadControlUser(p_excursion=0.2, seed=6), cleans)
    assert torch.equal(a, b) and not torch.equal(a, c)
    u = HeadControlUser(p_excursion=0.2, seed=5)
    _run(u, cleans)
    u.set_seed(5)
    assert torch.equal(_run(u, cleans), a)  # reseeding + reset replays


def test_batched_partial_reset():
    u = _quiet(window=4)
    go = torch.tensor([[1.0, 1.0]]).expand(3, 2)
    u._reset(None, _td(go))
    for _ in range(5):
        out = u._call(_td(go))["user_action"]
    assert bool((out[:, 0] == u.forward_speed).all())
    mask = torch.tensor([False, True, False])
    reset_out = u._reset(TensorDict({"_reset": mask.unsqueeze(-1)}, batch_size=[3]), _td(go))["user_action"]
    assert torch.equal(reset_out[0], out[0]) and torch.equal(reset_out[2], out[2])  # re-emit last command
    assert reset_out[1, 0] == 0  # the reset env starts from a neutral head: pitch 1/4, lag again
    nxt = u._call(_td(go))["user_action"]  # pitch 2/4: not above the 0.5 edge yet
    assert bool((nxt[[0, 2], 0] == u.forward_speed).all()) and nxt[1, 0] == 0
    nxt2 = u._call(_td(go))["user_action"]  # 3/4
    assert bool((nxt2[:, 0] == u.forward_speed).all())
    # the envs not reset were not disturbed: they equal an env never reset (same number of steps)
    ref = _quiet(window=4)
    ref._reset(None, _td(go[:1]))
    for _ in range(7):
        r = ref._call(_td(go[:1]))["user_action"]
    assert torch.equal(nxt2[0], r[0]) and torch.equal(nxt2[2], r[0])
    assert torch.equal(u._buf[0], ref._buf[0])
    # a 2-d batch shape works too
    out2 = _run(HeadControlUser(seed=0), torch.zeros(5, 2, 3, 2))
    assert out2.shape == (5, 2, 3, 2)


def test_bad_parameters():
    for kw in (dict(forward_speed=0), dict(turn_rate=1.5), dict(alpha=1.0), dict(window=0),
               dict(p_excursion=1.5), dict(excursion_steps=0), dict(neutral_half_width=1.0), dict(pose_noise=-1)):
        with pytest.raises(ValueError):
            HeadControlUser(**kw)


@pytest.mark.slow
def test_shared_control_env_with_head_control_user():
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("train", ["+experiment=assist", "user=head_control", "world=real_circuit"])
    assert cfg.user.name == "head_control" and cfg.user.target_divergence == 0.5
    env = make_env(cfg, seed=0, num_envs=2)
    users = [t for t in env.transform if isinstance(t, HeadControlUser)]
    assert len(users) == 1
    td = env.rollout(6, break_when_any_done=False)
    ua = td["next", "user_action"]
    assert ua.shape[-1] == 2 and ua.shape[:2] == (2, 6)
    assert bool(((ua[..., 0] == 0) | (ua[..., 0] - users[0].forward_speed).abs().lt(1e-6)).all())
    assert bool((ua[..., 1].abs() <= users[0].turn_rate + 1e-6).all())
    env.close()
