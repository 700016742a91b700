"""FastSACLoss (wcrl.losses): the same losses and gradients as TorchRL's SACLoss on the same batch,
weights and noise; the SAC target by hand; gradients only into their own parameter group; SoftUpdate
on its target critics; it learns a tiny regression problem; state_dict round trips; the fallback."""
from __future__ import annotations

import math
import warnings

import hydra
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.objectives import SACLoss, SoftUpdate

from wcrl.algos import param_groups
from wcrl.config import compose
from wcrl.losses import FastSACLoss
from wcrl.models import sac_actor_critic

LOSS_KEYS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")


def twin_q_by_hand(params, obs, act):
    """Q_i(obs, act) of the two 2-layer ReLU critics held in ``params`` (stacked), by hand: [2, B]."""
    x = torch.cat([obs, act], -1)
    qs = []
    for i in range(2):
        p = params[i]
        h = torch.relu(x @ p["module", "0", "weight"].T + p["module", "0", "bias"])
        h = torch.relu(h @ p["module", "2", "weight"].T + p["module", "2", "bias"])
        qs.append((h @ p["module", "4", "weight"].T + p["module", "4", "bias"]).squeeze(-1))
    return torch.stack(qs)


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as wcrl.train runs (train.torch_threads=1): tiny ops on a busy machine are otherwise
    dominated by waiting for the second OpenMP thread."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def make_pair(obs_dim=16, act_dim=2, hidden=(256, 256), low=-1.0, high=1.0, loss_function="l2", seed=0, **kw):
    """A SACLoss and a FastSACLoss with identical weights (targets and temperature moved off their init)."""
    torch.manual_seed(seed)
    spec = Bounded(low, high, shape=(act_dim,))
    actor, qvalue = sac_actor_critic(obs_dim, spec, hidden=hidden)
    kwargs = dict(actor_network=actor, qvalue_network=qvalue, action_spec=spec, num_qvalue_nets=2,
                  loss_function=loss_function, alpha_init=1.0, target_entropy="auto", **kw)
    ref, fast = SACLoss(**kwargs), FastSACLoss(**kwargs)
    with torch.no_grad():
        ref.log_alpha.fill_(math.log(0.3))
        ref.target_qvalue_network_params.apply(lambda t: t.add_(0.05 * torch.randn_like(t)))
    fast.load_state_dict(ref.state_dict())
    for loss in (ref, fast):
        loss.make_value_estimator(gamma=0.99)
    return ref, fast


def make_batch(n=256, obs_dim=16, act_dim=2, low=-1.0, high=1.0, seed=1):
    g = torch.Generator().manual_seed(seed)
    terminated = torch.rand(n, 1, generator=g) < 0.3
    action = low + (high - low) * torch.rand(n, act_dim, generator=g)
    return TensorDict({
        "observation": torch.randn(n, obs_dim, generator=g),
        "action": action,
        "next": {"observation": torch.randn(n, obs_dim, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "done": terminated.clone(), "terminated": terminated},
    }, [n])


def run(loss, batch, seed=123):
    """Seeded forward + backward of the sum of the losses; returns (outputs, gradients, td_error)."""
    loss.zero_grad(set_to_none=True)
    td = batch.clone()
    torch.manual_seed(seed)
    out = loss(td)
    (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
    grads = {k: p.grad.clone() for k, p in loss.named_parameters() if p.grad is not None}
    return out, grads, td["td_error"]


def assert_same(ref, fast, batch):
    out_r, g_r, td_r = run(ref, batch)
    out_f, g_f, td_f = run(fast, batch)
    for k in LOSS_KEYS:
        a, b = out_r[k].item(), out_f[k].item()
        assert abs(a - b) <= 1e-5 * max(1.0, abs(a)), (k, a, b)
    torch.testing.assert_close(td_f, td_r, rtol=1e-5, atol=1e-5)
    assert set(g_r) == set(g_f)
    for k in g_r:
        scale = g_r[k].abs().max().item()
        assert (g_r[k] - g_f[k]).abs().max().item() <= 1e-5 * max(scale, 1e-3), k


@pytest.mark.parametrize("loss_function", ["l2", "smooth_l1", "l1"])
def test_matches_torchrl_sacloss(loss_function):
    ref, fast = make_pair(loss_function=loss_function)
    assert fast.fast_path_reason(make_batch()) is None
    assert_same(ref, fast, make_batch())


def test_matches_torchrl_sacloss_bounds_and_depth():
    """Action bounds other than [-1, 1] (TanhNormal's affine part), three hidden layers, another width."""
    ref, fast = make_pair(obs_dim=5, act_dim=3, hidden=(32, 48, 32), low=-2.0, high=0.5)
    batch = make_batch(n=100, obs_dim=5, act_dim=3, low=-2.0, high=0.5)
    assert fast.fast_path_reason(batch) is None
    assert_same(ref, fast, batch)


def test_critic_loss_by_hand():
    """loss_qvalue = mean_b sum_i (Q_i(s, a) - y)^2, y = r + gamma (1 - d) (min_i Qbar_i(s', a') - alpha log pi(a'|s')),
    with a' = tanh(mu(s') + sigma(s') eps') and eps' the first normal draw after seeding."""
    _, fast = make_pair(hidden=(32, 32))
    batch = make_batch(n=64)
    td = batch.clone()
    torch.manual_seed(7)
    out = fast(td)
    torch.manual_seed(7)
    eps = torch.empty(64, 2).normal_()
    actor_mlp = fast.actor_network.module[0]  # TensorDictModule -> Sequential(MLP, NormalParamExtractor)
    with fast.actor_network_params.to_module(fast.actor_network), torch.no_grad():
        loc, scale = actor_mlp.module(batch["next", "observation"])
    pre = loc + scale * eps
    a_next = torch.tanh(pre)
    logp = (torch.distributions.Normal(loc, scale).log_prob(pre) - torch.log1p(-a_next.pow(2))).sum(-1)
    alpha = fast.log_alpha.exp().detach()

    q = twin_q_by_hand

    with torch.no_grad():
        q_next = q(fast.target_qvalue_network_params, batch["next", "observation"], a_next).min(0).values
        y = batch["next", "reward"].squeeze(-1) + 0.99 * (~batch["next", "terminated"].squeeze(-1)).float() * (
            q_next - alpha * logp)
        q_data = q(fast.qvalue_network_params, batch["observation"], batch["action"])
        expected = (q_data - y).pow(2).sum(0).mean()
        expected_td = (q_data - y).abs().max(0).values
    assert abs(out["loss_qvalue"].item() - expected.item()) <= 1e-4 * max(1.0, expected.item())
    torch.testing.assert_close(td["td_error"], expected_td, rtol=1e-4, atol=1e-4)


def test_gradients_only_into_their_group():
    _, fast = make_pair(hidden=(32, 32))
    groups = param_groups(fast)
    assert set(groups) == {"actor_network_params", "qvalue_network_params", "log_alpha"}
    names = {id(p): n.split(".")[0] for n, p in fast.named_parameters()}
    torch.manual_seed(0)
    out = fast(make_batch(n=64))
    for key, group in [("loss_qvalue", "qvalue_network_params"), ("loss_actor", "actor_network_params"),
                       ("loss_alpha", "log_alpha")]:
        fast.zero_grad(set_to_none=True)
        out[key].backward(retain_graph=True)
        with_grad = {names[id(p)] for p in fast.parameters() if p.grad is not None and p.grad.abs().sum() > 0}
        assert with_grad == {group}, (key, with_grad)
        assert all(p.grad is None or not p.grad.abs().sum() for n, p in fast.named_parameters()
                   if not n.startswith(group))
    assert not any(t.requires_grad for t in fast.target_qvalue_network_params.values(True, True))


def test_soft_update_moves_target_toward_critic_and_is_used():
    ref, fast = make_pair(hidden=(32, 32))
    updater = SoftUpdate(fast, tau=0.1)
    batch = make_batch(n=64)
    run(fast, batch)  # fills the parameter caches
    with torch.no_grad():
        for p in fast.qvalue_network_params.values(True, True):
            p.add_(0.1 * torch.randn_like(p))
    online = fast.qvalue_network_params.detach().clone()
    before = fast.target_qvalue_network_params.detach().clone()
    updater.step()
    after = fast.target_qvalue_network_params
    for k in online.keys(True, True):
        torch.testing.assert_close(after[k], 0.9 * before[k] + 0.1 * online[k])
        assert (after[k] - online[k]).abs().sum() < (before[k] - online[k]).abs().sum()
    ref.load_state_dict(fast.state_dict())  # same weights, targets included: same losses
    assert_same(ref, fast, batch)


def test_fused_soft_update_is_bitwise_soft_update_across_state_loads():
    """FusedSoftUpdate (one foreach lerp) = TorchRL's SoftUpdate, also after load_state_dict and with the UC loss."""
    from wcrl.losses import FusedSoftUpdate, UserCompliantSACLoss

    for cls in (FastSACLoss, UserCompliantSACLoss):
        torch.manual_seed(0)
        spec = Bounded(-1.0, 1.0, shape=(2,))
        losses = []
        for _ in range(2):
            actor, qvalue = sac_actor_critic(5, spec, hidden=(16, 16))
            losses.append(cls(actor_network=actor, qvalue_network=qvalue, action_spec=spec, num_qvalue_nets=2))
        plain, fused = losses
        fused.load_state_dict(plain.state_dict())
        u_plain, u_fused = SoftUpdate(plain, tau=0.05), FusedSoftUpdate(fused, tau=0.05)
        assert isinstance(u_fused, SoftUpdate)
        for i in range(4):
            with torch.no_grad():
                noise = [0.1 * torch.randn_like(p) for p in plain.qvalue_network_params.values(True, True)]
                for p, n in zip(plain.qvalue_network_params.values(True, True), noise):
                    p.add_(n)
                for p, n in zip(fused.qvalue_network_params.values(True, True), noise):
                    p.add_(n)
            u_plain.step()
            u_fused.step()
            if i == 1:  # a checkpoint load between steps: the fused updater keeps updating the live tensors
                state = plain.state_dict()
                fused.load_state_dict(state)
            for (k, a), b in zip(plain.target_qvalue_network_params.items(True, True),
                                 fused.target_qvalue_network_params.values(True, True)):
                assert torch.equal(a, b), (cls.__name__, i, k)
        lag = sum(float((t - p).abs().sum()) for t, p in zip(plain.target_qvalue_network_params.values(True, True),
                                                               plain.qvalue_network_params.detach().values(True, True)))
        assert lag > 0  # the targets lag the critics (not a copy)


@pytest.mark.slow
def test_learns_a_tiny_regression():
    """Terminal transitions only (y = r): a few hundred updates of the wcrl training step fit the critics."""
    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, shape=(1,))
    actor, qvalue = sac_actor_critic(3, spec, hidden=(32, 32))
    loss = FastSACLoss(actor_network=actor, qvalue_network=qvalue, action_spec=spec, num_qvalue_nets=2,
                       loss_function="l2")
    loss.make_value_estimator(gamma=0.99)
    updater = SoftUpdate(loss, tau=0.01)
    opts = [torch.optim.Adam(p, lr=3e-3) for p in param_groups(loss).values()]
    g = torch.Generator().manual_seed(0)
    n = 512
    obs, act = torch.randn(n, 3, generator=g), torch.rand(n, 1, generator=g) * 2 - 1
    reward = (obs[:, :1] - act).pow(2).neg()
    done = torch.ones(n, 1, dtype=torch.bool)
    data = TensorDict({"observation": obs, "action": act, "next": {
        "observation": torch.randn(n, 3, generator=g), "reward": reward, "done": done, "terminated": done}}, [n])
    first = last = None
    for i in range(300):
        out = loss(data[torch.randint(n, (64,), generator=g)])
        total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        for o in opts:
            o.zero_grad(set_to_none=True)
        total.backward()
        for o in opts:
            o.step()
        updater.step()
        with torch.no_grad():
            q = out["loss_qvalue"].item()
        first = q if first is None else first
        last = q if i < 290 else min(last, q)
    assert last < 0.2 * first, (first, last)


def test_state_dict_round_trip():
    ref, fast = make_pair(hidden=(32, 32))
    assert list(fast.state_dict()) == list(ref.state_dict())  # interchangeable checkpoints
    batch = make_batch(n=64)
    other = make_pair(hidden=(32, 32), seed=5)[1]
    run(other, batch)  # caches filled with the old weights
    other.load_state_dict(fast.state_dict())
    for k, v in fast.state_dict().items():
        assert torch.equal(other.state_dict()[k], v), k
    out_a, g_a, _ = run(fast, batch)
    out_b, g_b, _ = run(other, batch)
    for k in LOSS_KEYS:
        assert out_a[k].item() == out_b[k].item(), k
    for k in g_a:
        assert torch.equal(g_a[k], g_b[k]), k


def test_fallback_to_sacloss():
    ref, fast = make_pair(hidden=(32, 32), reduction="sum")
    batch = make_batch(n=64)
    assert fast.fast_path_reason(batch) == "reduction='sum'"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert_same(ref, fast, batch)
    assert any("falling back to SACLoss.forward" in str(x.message) for x in w)


@pytest.mark.slow
def test_config_builds_fast_loss():
    """algo=sac (the default) uses FastSACLoss; algo=sac_torchrl keeps TorchRL's SACLoss."""
    ref = compose("train", ["algo=sac_torchrl"])
    assert ref.algo.loss._target_ == "torchrl.objectives.SACLoss" and ref.algo.name == "sac_torchrl"
    cfg = compose("train", ["algo=sac"])
    assert cfg.algo.name == "sac"
    spec = Bounded(-1.0, 1.0, shape=(2,))
    actor, qvalue = sac_actor_critic(16, spec, hidden=tuple(cfg.algo.model.hidden))
    loss = hydra.utils.instantiate(cfg.algo.loss)(actor_network=actor, qvalue_network=qvalue, action_spec=spec)
    assert isinstance(loss, FastSACLoss)
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    assert float(loss.value_estimator.gamma) == pytest.approx(0.99)
    assert loss.fast_path_reason(make_batch(n=8)) is None


def test_bench_script_drives_the_trainers_own_update():
    """scripts/bench/bench_sac.py times ``wcrl.algos.gradient_step``, the function ``Trainer._update`` calls, and
    imports neither the simulator nor Hydra's training entry point (so it runs where PyBullet is not installed)."""
    import subprocess
    import sys

    import importlib.util
    from pathlib import Path

    from wcrl.losses.fast_sac import FastSACLoss

    spec = importlib.util.spec_from_file_location("bench_sac", Path(__file__).resolve().parents[1] / "scripts" / "bench" / "bench_sac.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    run, loss = mod.make_wcrl(FastSACLoss, 512, 0)
    before = [p.detach().clone() for p in loss.actor_network_params.values(True, True)]
    run(2)
    after = list(loss.actor_network_params.values(True, True))
    assert any(not torch.equal(a, b) for a, b in zip(after, before))
    probe = ("import sys, importlib.util; spec = importlib.util.spec_from_file_location('b', sys.argv[1]); "
             "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
             "from wcrl.losses.fast_sac import FastSACLoss; m.make_wcrl(FastSACLoss, 512, 0)[0](1); "
             "print(sorted(k for k in ('pybullet', 'wcrl.sim', 'wcrl.train', 'hydra') if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe, spec.origin], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
