"""Simulated users (Algorithms 4-6), the user prior (Eq. 4.1) and the risk (Eq. 4.10-4.11) on
hand-built TensorDicts, plus one small integration check on a batched WheelchairEnv."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Compose, Transform, TransformedEnv

from wcrl.envs.risk import Risk
from wcrl.envs.users import LaggyUser, OptimalUser, ShakyUser, TwitchyUser, UserPrior

N_DRAWS = 5000


def _tol(p: float, n: int) -> float:
    return 5 * math.sqrt(p * (1 - p) / n)  # 5-sigma binomial bound


def _td(clean: torch.Tensor) -> TensorDict:
    return TensorDict({"user_action_clean": clean}, batch_size=clean.shape[:-1])


def _run(user, cleans: torch.Tensor) -> torch.Tensor:
    """cleans: (T, N, 2) -> emitted commands (T, N, 2); the first is a reset."""
    outs = [user._reset(None, _td(cleans[0]))["user_action"]]
    for t in range(1, len(cleans)):
        outs.append(user._call(_td(cleans[t]))["user_action"])
    return torch.stack(outs)


def _fresh_cleans(T: int, N: int, seed: int = 123) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(T, N, 2, generator=g) * 2 - 1  # distinct every step: repeats are detectable


@pytest.mark.slow
def test_laggy_repeat_rate():
    p = 0.55
    cleans = _fresh_cleans(N_DRAWS + 1, 1)
    out = _run(LaggyUser(p, seed=1), cleans)[:, 0]
    repeat = (out[1:] == out[:-1]).all(-1).float()
    assert abs(repeat.mean().item() - p) < _tol(p, N_DRAWS)
    # otherwise the command is the current clean one
    assert torch.equal(out[1:][repeat == 0], cleans[1:, 0][repeat == 0])


def test_shaky_residual_std_and_bounds():
    sigma = 0.6
    clean = torch.zeros(N_DRAWS, 2)
    out = ShakyUser(sigma, seed=2)._call(_td(clean))["user_action"]
    assert out.abs().max() <= 1.0
    # unclipped residuals are the |x| < 1 part of N(0, sigma^2); compare to its truncated std
    x = out[out.abs() < 1.0]
    a = 1.0 / sigma
    phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    trunc_std = sigma * math.sqrt(1 - 2 * a * phi / math.erf(a / math.sqrt(2)))
    assert abs(x.std().item() - trunc_std) < 0.03
    # and the clipped mass matches P(|N(0, sigma^2)| >= 1)
    p_clip = 1 - math.erf(a / math.sqrt(2))
    assert abs((out.abs() == 1.0).float().mean().item() - p_clip) < _tol(p_clip, 2 * N_DRAWS)
    # small sigma: residual std ~ sigma exactly (no clipping)
    out = ShakyUser(0.05, seed=2)._call(_td(clean))["user_action"]
    assert abs(out.std().item() - 0.05) < 0.003


def test_twitchy_rate_and_uniform():
    p = 0.45
    clean = torch.full((N_DRAWS, 2), 0.25)
    out = TwitchyUser(p, seed=3)._call(_td(clean))["user_action"]
    replaced = (out != clean).any(-1)
    assert abs(replaced.float().mean().item() - p) < _tol(p, N_DRAWS)
    r = out[replaced]
    assert r.abs().max() <= 1.0
    # uniform on [-1, 1]: mean 0, var 1/3, each quarter ~ 1/4
    assert abs(r.mean().item()) < 0.05 and abs(r.var().item() - 1 / 3) < 0.03
    hist = torch.histc(r[:, 0], bins=4, min=-1, max=1) / len(r)
    assert (hist - 0.25).abs().max() < _tol(0.25, len(r))


def test_optimal_is_identity():
    clean = _fresh_cleans(1, 7)[0]
    assert torch.equal(OptimalUser()._call(_td(clean))["user_action"], clean)


@pytest.mark.parametrize("make", [lambda s: LaggyUser(0.5, seed=s), lambda s: ShakyUser(0.6, seed=s), lambda s: TwitchyUser(0.5, seed=s)])
def test_seeds_reproduce(make):
    cleans = _fresh_cleans(50, 4)
    a, b, c = _run(make(7), cleans), _run(make(7), cleans), _run(make(8), cleans)
    assert torch.equal(a, b) and not torch.equal(a, c)
    u = make(7)
    _run(u, cleans)
    u.set_seed(7)
    assert torch.equal(_run(u, cleans), a)


@pytest.mark.parametrize("make", [lambda: LaggyUser(0.5), lambda: ShakyUser(0.6), lambda: TwitchyUser(0.5)])
def test_batch_envs_independent(make):
    cleans = _fresh_cleans(200, 1).expand(200, 2, 2).contiguous()  # both envs see the same clean commands
    out = _run(make(), cleans)
    same = (out[:, 0] == out[:, 1]).all(-1)
    assert same.float().mean() < 0.9  # identical draws would make every step equal


def test_laggy_reset_mask():
    user = LaggyUser(1.0)  # always repeat: the memory is visible
    c0 = torch.tensor([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    user._reset(None, _td(c0))
    c1 = torch.tensor([[0.9, -0.9], [0.8, -0.8], [0.7, -0.7]])
    assert torch.equal(user._call(_td(c1))["user_action"], c0)  # repeats forever
    mask = TensorDict({"_reset": torch.tensor([[False], [True], [False]])}, batch_size=[3])
    out = user._reset(mask, _td(c1))["user_action"]
    assert torch.equal(out[1], c1[1]) and torch.equal(out[0], c0[0]) and torch.equal(out[2], c0[2])
    out = user._call(_td(-c1))["user_action"]
    assert torch.equal(out, torch.stack([c0[0], c1[1], c0[2]]))


def test_user_prior_fixed():
    u = torch.tensor([[0.5, -0.2], [0.0, 1.0]])
    td = UserPrior(scale=[0.3, 0.2])._call(TensorDict({"user_action": u}, [2]))
    assert torch.equal(td["user_prior_loc"], u)
    assert torch.allclose(td["user_prior_scale"], torch.tensor([[0.3, 0.2]] * 2))


def test_user_prior_window():
    prior = UserPrior(scale=0.3, window=3, min_scale=0.01)
    td = lambda x: TensorDict({"user_action": torch.tensor(x)}, [2])  # noqa: E731
    out = prior._reset(None, td([[0.0, 0.0], [1.0, 1.0]]))
    assert torch.allclose(out["user_prior_scale"], torch.full((2, 2), 0.3))  # < 2 commands: fixed scale
    for x in ([[0.3, 0.0], [1.0, 1.0]], [[0.6, 0.0], [1.0, 1.0]], [[0.9, 0.0], [1.0, 1.0]]):
        out = prior._call(td(x))
    # env 0 window = 0.3, 0.6, 0.9 (oldest dropped); env 1 constant -> floor
    assert torch.allclose(out["user_prior_loc"][0], torch.tensor([0.6, 0.0]))
    assert math.isclose(out["user_prior_scale"][0, 0].item(), math.sqrt(0.06), rel_tol=1e-4)
    assert torch.allclose(out["user_prior_scale"][0, 1], torch.tensor(0.01))
    assert torch.allclose(out["user_prior_scale"][1], torch.tensor([0.01, 0.01]))
    # partial reset of env 0 only: its window restarts, env 1's is untouched
    mask = TensorDict({"_reset": torch.tensor([[True], [False]])}, [2])
    prior._reset(mask, td([[-1.0, -1.0], [0.0, 0.0]]))
    out = prior._call(td([[-0.5, -1.0], [1.0, 1.0]]))
    assert torch.allclose(out["user_prior_loc"][0], torch.tensor([-0.75, -1.0]))
    assert torch.allclose(out["user_prior_loc"][1], torch.tensor([1.0, 1.0]))


# ---------------------------------------------------------------------------- risk
FRONT, LEFT, RIGHT, REAR = [0, 1, 2, 3, 4], [5, 7, 9], [6, 8, 10], [9, 10]


def _ranges(front=3.0, left=3.0, right=3.0, rear=None, n=1):
    r = torch.full((n, 11), 3.0)
    r[:, FRONT] = front
    r[:, LEFT] = left
    r[:, RIGHT] = right
    if rear is not None:
        r[:, REAR] = rear
    return r


def _risk(rk: Risk, ranges, v, w):
    return rk.compute(ranges, torch.tensor([[v, w]], dtype=torch.float32).expand(len(ranges), 2))[0]


def test_risk_groups_default_layout():
    g = Risk().groups
    assert g == {"front": FRONT, "left": LEFT, "right": RIGHT, "rear": REAR}


def test_risk_edge_cases():
    rk = Risk(min_safety_range=0.25)
    near = _ranges(front=0.1, left=0.1, right=0.1, rear=0.1)
    assert torch.equal(_risk(rk, near, 0.0, 0.0), torch.zeros(2))  # zero intent -> 0
    assert torch.equal(_risk(rk, near, 0.5, 0.5), torch.ones(2))  # below safety -> 1
    assert torch.equal(_risk(rk, _ranges(front=0.25, left=0.25), 0.5, 0.5), torch.ones(2))  # at safety -> 1
    far = _risk(rk, _ranges(), 0.5, 0.5)
    assert (far < 0.01).all() and (far >= 0).all()
    assert torch.equal(_risk(rk, _ranges(front=math.inf, left=math.inf), 1.0, 1.0), torch.zeros(2))
    # values in [0, 1] over random inputs
    g = torch.Generator().manual_seed(0)
    r = rk.compute(torch.rand(1000, 11, generator=g) * 3, torch.rand(1000, 2, generator=g) * 2 - 1)
    assert ((r >= 0) & (r <= 1)).all()


def test_risk_monotone():
    rk = Risk()
    d = [0.3, 0.5, 1.0, 2.0]
    rv = [_risk(rk, _ranges(front=x), 0.5, 0.0)[0].item() for x in d]
    rw = [_risk(rk, _ranges(left=x), 0.0, 0.5)[1].item() for x in d]
    assert all(a > b for a, b in zip(rv, rv[1:])) and all(a > b for a, b in zip(rw, rw[1:]))
    s = [0.1, 0.3, 0.6, 1.0]
    rv = [_risk(rk, _ranges(front=0.6), x, 0.0)[0].item() for x in s]
    rw = [_risk(rk, _ranges(right=0.6), 0.0, -x)[1].item() for x in s]
    assert all(a < b for a, b in zip(rv, rv[1:])) and all(a < b for a, b in zip(rw, rw[1:]))
    assert math.isclose(rv[-1], math.exp(-(0.6 - rk.min_safety_range) / 1.0), rel_tol=1e-5)


def test_risk_turn_side():
    rk = Risk()
    left_wall = _ranges(left=0.3)
    assert _risk(rk, left_wall, 0.0, 0.8)[1] > 0.5  # turning left toward the wall
    assert _risk(rk, left_wall, 0.0, -0.8)[1] < 0.05  # turning right, away from it
    right_wall = _ranges(right=0.3)
    assert _risk(rk, right_wall, 0.0, -0.8)[1] > 0.5
    assert _risk(rk, right_wall, 0.0, 0.8)[1] < 0.05
    # a single left sonar (the rear-most) counts
    r = _ranges()
    r[:, 9] = 0.3
    assert _risk(rk, r, 0.0, 0.8)[1] > 0.5


def test_risk_reverse_rules():
    front_wall = _ranges(front=0.1)
    rear_wall = _ranges(rear=0.15)
    rk = Risk()  # rear_side (default)
    assert _risk(rk, front_wall, -0.5, 0.0)[0] < 0.01  # a wall ahead does not matter when reversing
    assert _risk(rk, rear_wall, -0.5, 0.0)[0] > 0.8  # rear-most side sensors do
    assert _risk(rk, rear_wall, 0.5, 0.0)[0] < 0.01  # ... and not when driving forward
    assert _risk(Risk(reverse="zero"), rear_wall, -0.5, 0.0)[0] == 0
    assert _risk(Risk(reverse="max"), _ranges(), -0.5, 0.0)[0] == 1
    assert _risk(Risk(reverse="max"), _ranges(), 0.0, 0.0)[0] == 0
    with pytest.raises(ValueError):
        Risk(reverse="backwards")


def test_risk_custom_layout_and_nan():
    mounts = [(0.5, 0.0, 0.0), (0.0, 0.3, 90.0), (0.0, -0.3, -90.0), (0.4, 0.2, 74.0)]
    rk = Risk(layout=mounts)
    assert rk.groups["front"] == [0, 3] and rk.groups["left"] == [1] and rk.groups["right"] == [2]
    r = torch.tensor([[float("nan"), 1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match="sonar"):
        rk.compute(r, torch.zeros(1, 2))
    with pytest.raises(ValueError, match="user_action"):
        rk.compute(torch.ones(1, 4), torch.tensor([[float("nan"), 0.0]]))
    td = TensorDict({"sonar": r, "user_action": torch.zeros(1, 2)}, [1])
    with pytest.raises(ValueError, match="sonar"):
        rk._call(td)


# ---------------------------------------------------------------------------- integration
class _CleanFromVelocity(Transform):
    """Dummy AutonomousUser: a fixed command per env, written at step and reset."""

    def __init__(self):
        super().__init__(in_keys=[], out_keys=["user_action_clean"])

    def _cmd(self, td):
        n = td.batch_size[0]
        return torch.stack([torch.linspace(-0.5, 0.5, n), torch.full((n,), 0.3)], -1)

    def _call(self, td):
        td.set("user_action_clean", self._cmd(td))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["user_action_clean"] = Bounded(-1.0, 1.0, shape=(*spec.shape, 2), dtype=torch.float32)
        return spec


def test_integration_batched_env():
    from torchrl.envs.utils import check_env_specs

    from wcrl.envs import WheelchairEnv

    base = WheelchairEnv("arena", num_envs=3)
    env = TransformedEnv(base, Compose(_CleanFromVelocity(), ShakyUser(0.3, seed=0), UserPrior(0.3, window=4), Risk(base.sim.layouts["sonar"])))
    try:
        check_env_specs(env, seed=0)
        td = env.rollout(4)
        assert td.shape == (3, 4)
        for k, lo in (("user_action", -1), ("user_prior_loc", -1), ("risk", 0)):
            x = td["next", k]
            assert x.shape == (3, 4, 2) and (x >= lo).all() and (x <= 1).all()
        td = env.reset()
        td["_reset"] = torch.tensor([[True], [False], [False]])
        env.reset(td)
    finally:
        env.close()


def test_footprint_risk_judges_what_the_command_does():
    """mode=footprint (docs/decisions.md "A risk of what the command does"): driving straight along a 1 m
    corridor or through a 0.9 m door keeps the clearance (risk 0) though every literal risk there is
    high; turning into the wall, or driving at a wall ahead, closes in (risk high); zero intent is 0."""
    from wcrl.sim.robot import RobotParams

    robot = RobotParams()
    rk = Risk(mode="footprint", v_max=robot.max_linear_speed, w_max=robot.max_angular_speed)
    lit = Risk()
    corridor = _ranges(left=0.18, right=0.18)  # the chair centred in a 1 m corridor
    door = _ranges(left=0.13, right=0.13)  # ... and in a 0.9 m door
    for ranges in (corridor, door):
        assert torch.equal(_risk(rk, ranges, 1.0, 0.0), torch.zeros(2))  # straight on: nothing closes in
        assert _risk(lit, ranges, 1.0, 0.5)[1] > 0.5  # the literal risk of a turn there is high
        assert _risk(rk, ranges, 0.3, 1.0)[0] > 0.5  # a sharp turn swings the chassis into the wall
        r = _risk(rk, ranges, 0.3, 1.0)
        assert r[0] == r[1]  # one risk for the command as a whole
    wall_ahead = _ranges(front=0.3)
    assert _risk(rk, wall_ahead, 1.0, 0.0)[0] > 0.5 and _risk(rk, wall_ahead, 0.2, 0.0)[0] < _risk(rk, wall_ahead, 1.0, 0.0)[0]
    assert torch.equal(_risk(rk, wall_ahead, 0.0, 0.0), torch.zeros(2))
    assert torch.equal(_risk(rk, _ranges(), 1.0, 1.0), torch.zeros(2))  # open space
    assert _risk(rk, wall_ahead, -0.5, 0.0)[0] == 0  # backing away from it
    with pytest.raises(ValueError, match="v_max"):
        Risk(mode="footprint")
    with pytest.raises(ValueError, match="mode"):
        Risk(mode="nearest")
