"""UserCompliantSACLoss (wcrl.losses, Sec. 4.3 / Algorithm 7): the closed-form KL (vs torch.distributions
and, squashed, vs a Monte-Carlo estimate), the temperature's direction, the critic target by hand, the risk
discount, fast path == reference path (losses and gradients), set_keys, the shared feature network
(Fig. 4.4) and the Hydra config."""
from __future__ import annotations

import math
from types import SimpleNamespace

import hydra
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.modules import TanhNormal
from torchrl.objectives import SoftUpdate

from wcrl.algos import build_sac, param_groups
from wcrl.config import compose
from wcrl.losses import FastSACLoss, UserCompliantSACLoss
from wcrl.losses.user_compliant_sac import gaussian_kl
from wcrl.models import sac_actor_critic
from test_fast_sac import twin_q_by_hand  # the same by-hand twin critic

LOSS_KEYS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy", "kl")
PRIOR_KEYS = ("user_prior_loc", "user_prior_scale", "risk")


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def make_loss(obs_dim=8, act_dim=2, hidden=(32, 32), low=-1.0, high=1.0, seed=0, shared_features=None, **kw):
    """A UserCompliantSACLoss with the targets and the temperature moved off their init."""
    torch.manual_seed(seed)
    spec = Bounded(low, high, shape=(act_dim,))
    actor, qvalue = sac_actor_critic(obs_dim, spec, hidden=hidden, shared_features=shared_features)
    kw = {"num_qvalue_nets": 2, "loss_function": "l2", "delta": 0.7, **kw}
    loss = UserCompliantSACLoss(actor_network=actor, qvalue_network=qvalue, action_spec=spec, **kw)
    with torch.no_grad():
        loss.log_alpha.fill_(math.log(0.3))
        loss.target_qvalue_network_params.apply(lambda t: t.add_(0.05 * torch.randn_like(t)))
    loss.make_value_estimator(gamma=0.99)
    return loss


def _prior(n, act_dim, low, high, g):
    return {"user_prior_loc": low + (high - low) * torch.rand(n, act_dim, generator=g),
            "user_prior_scale": 0.1 + torch.rand(n, act_dim, generator=g),
            "risk": torch.rand(n, act_dim, generator=g)}


def make_batch(n=64, obs_dim=8, act_dim=2, low=-1.0, high=1.0, seed=1):
    g = torch.Generator().manual_seed(seed)
    terminated = torch.rand(n, 1, generator=g) < 0.3
    return TensorDict({
        "observation": torch.randn(n, obs_dim, generator=g),
        "action": low + (high - low) * torch.rand(n, act_dim, generator=g),
        **_prior(n, act_dim, low, high, g),
        "next": {"observation": torch.randn(n, obs_dim, generator=g), "reward": torch.randn(n, 1, generator=g),
                 "done": terminated.clone(), "terminated": terminated, **_prior(n, act_dim, low, high, g)},
    }, [n])


def run(loss, batch, reference=False, seed=123):
    """Seeded forward + backward of the sum of the losses; returns (outputs, gradients, td_error)."""
    loss.zero_grad(set_to_none=True)
    td = batch.clone()
    torch.manual_seed(seed)
    out = loss.reference_forward(td) if reference else loss(td)
    (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
    grads = {k: p.grad.clone() for k, p in loss.named_parameters() if p.grad is not None}
    return out, grads, td["td_error"]


def assert_paths_agree(loss, batch):
    assert loss.fast_path_reason(batch) is None
    out_f, g_f, td_f = run(loss, batch)
    out_r, g_r, td_r = run(loss, batch, reference=True)
    for k in LOSS_KEYS:
        a, b = out_r[k].item(), out_f[k].item()
        assert abs(a - b) <= 1e-5 * max(1.0, abs(a)), (k, a, b)
    torch.testing.assert_close(td_f, td_r, rtol=1e-5, atol=1e-5)
    assert set(g_r) == set(g_f) and len(g_r) == len(list(loss.parameters()))
    for k in g_r:
        scale = g_r[k].abs().max().item()
        assert (g_r[k] - g_f[k]).abs().max().item() <= 1e-5 * max(scale, 1e-3), k


# ------------------------------------------------------------------------------------ the divergence
def test_gaussian_kl_matches_torch():
    g = torch.Generator().manual_seed(0)
    m_p, m_q = torch.randn(100, 3, generator=g), torch.randn(100, 3, generator=g)
    s_p, s_q = 0.05 + torch.rand(100, 3, generator=g) * 2, 0.05 + torch.rand(100, 3, generator=g) * 2
    ref = torch.distributions.kl_divergence(torch.distributions.Normal(m_p, s_p), torch.distributions.Normal(m_q, s_q))
    torch.testing.assert_close(gaussian_kl(m_p, s_p, m_q, s_q), ref)
    assert float(gaussian_kl(m_q, s_q, m_q, s_q).abs().max()) < 1e-6  # KL(p || p) = 0


@pytest.mark.parametrize("low,high", [(-1.0, 1.0), (-2.0, 0.5)])
def test_squashed_kl_matches_monte_carlo(low, high):
    """D' (risk 0) = KL(tanh#p || tanh#pi) of the squashed (and rescaled) pair: a Monte-Carlo estimate over
    samples of the squashed prior, scored with TanhNormal's log-probs, agrees within its standard error."""
    loss = make_loss(act_dim=2, low=low, high=high)
    dt = torch.float64
    lo, hi = torch.tensor(low, dtype=dt), torch.tensor(high, dtype=dt)
    m_p, s_p = torch.tensor([[0.5, -0.8]], dtype=dt), torch.tensor([[0.4, 0.25]], dtype=dt)
    mu, sigma = torch.tensor([[0.1, -0.2]], dtype=dt), torch.tensor([[0.6, 0.5]], dtype=dt)
    p = TanhNormal(m_p, s_p, low=lo, high=hi)
    pi = TanhNormal(mu, sigma, low=lo, high=hi)
    # the user prior as the env writes it: its loc in action space (the squashed mean of the pre-tanh prior)
    loc = lo + (hi - lo) / 2 * (torch.tanh(m_p) + 1)
    td = TensorDict({"user_prior_loc": loc, "user_prior_scale": s_p, "risk": torch.zeros_like(loc)}, [1])
    closed = loss.divergence(pi, td).item()
    torch.testing.assert_close(closed, gaussian_kl(m_p, s_p, mu, sigma).sum().item())
    torch.manual_seed(0)
    a = p.sample((200_000,))
    lr = p.log_prob(a) - pi.log_prob(a)
    mc, se = lr.mean().item(), lr.std().item() / math.sqrt(lr.numel())
    assert abs(mc - closed) < 4 * se + 1e-3, (mc, closed, se)


def test_prior_clip_keeps_the_divergence_finite():
    loss = make_loss(prior_clip=0.99)
    batch = make_batch()
    batch["user_prior_loc"][:8] = 1.0  # commands at the bound
    batch["next", "user_prior_loc"][:8] = -1.0
    out, grads, _ = run(loss, batch)
    assert all(torch.isfinite(out[k]) for k in LOSS_KEYS)
    assert all(torch.isfinite(g).all() for g in grads.values())


def test_risk_discount():
    """risk 1 zeroes the KL (D' = 0: kl = 0, loss_alpha = log_alpha delta, no KL gradient); risk [1, 0] keeps
    dimension 1 only; risk_discount=False ignores (and does not need) the risk."""
    loss = make_loss()
    batch = make_batch()
    full = batch.clone()
    full["risk"].fill_(1.0)
    full["next", "risk"].fill_(1.0)
    out = loss(full.clone())
    assert out["kl"].item() == 0.0
    assert out["loss_alpha"].item() == pytest.approx(loss.log_alpha.item() * loss.delta, rel=1e-6)
    # the actor gradient is then that of -min Q alone: the same with any prior
    other = full.clone()
    other["user_prior_loc"].uniform_(-1, 1)
    other["user_prior_scale"].uniform_(0.1, 2.0)
    _, g1, _ = run(loss, full)
    _, g2, _ = run(loss, other)
    for k in g1:
        if k.startswith("actor"):
            torch.testing.assert_close(g1[k], g2[k])
    # one dimension discounted
    half = batch.clone()
    half["risk"][:] = torch.tensor([1.0, 0.0])
    with loss.actor_network_params.to_module(loss.actor_network):
        dist = loss.actor_network.get_dist(half.select("observation"))
    kl = gaussian_kl(torch.atanh(half["user_prior_loc"].clamp(-0.99, 0.99)), half["user_prior_scale"],
                     dist.root_dist.loc, dist.root_dist.scale)
    torch.testing.assert_close(loss.divergence(dist, half), kl[:, 1])
    # no risk discount: the risk is not an input
    plain = make_loss(risk_discount=False)
    assert "risk" not in plain.in_keys and ("next", "risk") not in plain.in_keys
    torch.testing.assert_close(plain.divergence(dist, half.exclude("risk")), kl.sum(-1))
    assert plain(batch.exclude("risk", ("next", "risk")))["kl"].item() > 0


@pytest.mark.parametrize("delta,up", [(0.0, True), (100.0, False)])
@pytest.mark.parametrize("reference", [False, True])
def test_alpha_moves_toward_the_constraint(delta, up, reference):
    """One Adam step on loss_alpha raises alpha while D' > delta and lowers it while D' < delta (Eq. 4.9)."""
    loss = make_loss(delta=delta)
    opt = torch.optim.Adam([loss.log_alpha], lr=0.01)
    before = loss.log_alpha.item()
    out = loss.reference_forward(make_batch()) if reference else loss(make_batch())
    assert (out["kl"].item() > delta) == up
    opt.zero_grad()
    out["loss_alpha"].backward()
    assert loss.log_alpha.grad.item() == pytest.approx(delta - out["kl"].item(), rel=1e-5)
    opt.step()
    assert (loss.log_alpha.item() > before) == up and loss.log_alpha.item() != before


# ------------------------------------------------------------------------------------ the losses
@pytest.mark.parametrize("reference", [False, True])
def test_critic_target_by_hand(reference):
    """loss_qvalue = mean_b sum_i (Q_i(s, a) - y)^2 with y = r + gamma (1 - d) (min_i Qbar_i(s', a') - alpha D'(s')),
    a' = tanh(mu(s') + sigma(s') eps'), eps' the first normal draw after seeding, D' from the ("next", ...) prior."""
    loss = make_loss()
    batch = make_batch()
    td = batch.clone()
    torch.manual_seed(7)
    out = loss.reference_forward(td) if reference else loss(td)
    torch.manual_seed(7)
    eps = torch.empty(64, 2).normal_()
    mlp = loss.actor_network.module[0].module  # Sequential(MLP, NormalParamExtractor)
    with loss.actor_network_params.to_module(loss.actor_network), torch.no_grad():
        loc, scale = mlp(batch["next", "observation"])
    a_next = torch.tanh(loc + scale * eps)
    m_p = torch.atanh(batch["next", "user_prior_loc"].clamp(-0.99, 0.99))
    s_p = batch["next", "user_prior_scale"]
    kl = torch.log(scale / s_p) + (s_p ** 2 + (m_p - loc) ** 2) / (2 * scale ** 2) - 0.5
    div = ((1 - batch["next", "risk"]) * kl).sum(-1)
    alpha = loss.log_alpha.exp().detach()

    q = twin_q_by_hand

    with torch.no_grad():
        q_next = q(loss.target_qvalue_network_params, batch["next", "observation"], a_next).min(0).values
        not_term = (~batch["next", "terminated"].squeeze(-1)).float()
        y = batch["next", "reward"].squeeze(-1) + 0.99 * not_term * (q_next - alpha * div)
        q_data = q(loss.qvalue_network_params, batch["observation"], batch["action"])
        expected = (q_data - y).pow(2).sum(0).mean()
    assert out["loss_qvalue"].item() == pytest.approx(expected.item(), rel=1e-5)
    torch.testing.assert_close(td["td_error"], (q_data - y).abs().max(0).values, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("loss_function", ["l2", "smooth_l1"])
def test_fast_path_equals_reference(loss_function):
    assert_paths_agree(make_loss(loss_function=loss_function), make_batch())


def test_fast_path_equals_reference_bounds_depth_no_risk():
    """Action bounds other than [-1, 1] (the prior loc is mapped to [-1, 1]), three actions, three layers,
    risk_discount=False."""
    loss = make_loss(obs_dim=5, act_dim=3, hidden=(16, 24, 16), low=-2.0, high=0.5, risk_discount=False)
    assert_paths_agree(loss, make_batch(obs_dim=5, act_dim=3, low=-2.0, high=0.5).exclude("risk", ("next", "risk")))


def test_fast_path_only_into_own_groups():
    loss = make_loss()
    names = {id(p): n.split(".")[0] for n, p in loss.named_parameters()}
    torch.manual_seed(0)
    out = loss(make_batch())
    for key, group in [("loss_qvalue", "qvalue_network_params"), ("loss_actor", "actor_network_params"),
                       ("loss_alpha", "log_alpha")]:
        loss.zero_grad(set_to_none=True)
        out[key].backward(retain_graph=True)
        with_grad = {names[id(p)] for p in loss.parameters() if p.grad is not None and p.grad.abs().sum() > 0}
        assert with_grad == {group}, (key, with_grad)


def test_keys_and_set_keys():
    loss = make_loss()
    for k in PRIOR_KEYS:
        assert k in loss.in_keys and ("next", k) in loss.in_keys
    assert set(loss.out_keys) == set(LOSS_KEYS)
    batch = make_batch()
    # the training loop keeps only the loss's in_keys in the replay buffer
    kept = batch.select(*loss.in_keys, strict=False)
    assert all(k in kept.keys(True) for k in [*PRIOR_KEYS, *(("next", k) for k in PRIOR_KEYS)])
    out_default = run(loss, batch)[0]

    custom = make_loss()
    custom.set_keys(prior_loc="u_loc", prior_scale="u_scale", risk=("safety", "risk"))
    assert "u_loc" in custom.in_keys and ("next", "u_scale") in custom.in_keys
    assert ("next", "safety", "risk") in custom.in_keys and "user_prior_loc" not in custom.in_keys
    renamed = batch.clone()
    for td in (renamed, renamed["next"]):
        td.rename_key_("user_prior_loc", "u_loc")
        td.rename_key_("user_prior_scale", "u_scale")
        td.set(("safety", "risk"), td.pop("risk"))
    for reference in (False, True):
        out = run(custom, renamed, reference=reference)[0]
        for k in LOSS_KEYS:
            assert out[k].item() == pytest.approx(out_default[k].item(), rel=1e-5), k
    with pytest.raises(KeyError, match="user_prior_loc"):
        loss(batch.exclude("user_prior_loc"))


# ------------------------------------------------------------------------------------ shared features (Fig. 4.4)
def test_shared_features_train_a_step():
    """The trunk is one set of parameters (the critics hold views of the actor's), trained by loss_actor
    only, in the actor's group; a training step, SoftUpdate and a state_dict round trip keep it shared."""
    loss = make_loss(shared_features=[16], hidden=(16,))
    assert loss.fast_path_reason() == "actor and critic share parameters"
    a_key, q_key = ("module", "0", "module", "0", "0", "weight"), ("module", "trunk", "0", "weight")
    trunk = loss.actor_network_params.get(a_key)
    assert loss.qvalue_network_params.get(q_key).data_ptr() == trunk.data_ptr()
    groups = param_groups(loss)
    assert any(p is trunk for p in groups["actor_network_params"])
    assert not any(p.data_ptr() == trunk.data_ptr() for p in groups["qvalue_network_params"])
    batch = make_batch()
    torch.manual_seed(0)
    out = loss(batch.clone())
    assert set(out.keys()) == set(LOSS_KEYS)
    loss.zero_grad(set_to_none=True)
    out["loss_qvalue"].backward(retain_graph=True)
    assert trunk.grad is None  # the critic loss does not train the trunk
    opts = [torch.optim.Adam(p, lr=1e-2) for p in groups.values()]
    for o in opts:
        o.zero_grad(set_to_none=True)
    (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
    assert trunk.grad is not None and trunk.grad.abs().sum() > 0
    before = trunk.detach().clone()
    for o in opts:
        o.step()
    SoftUpdate(loss, tau=0.5).step()
    assert not torch.equal(before, trunk)
    torch.testing.assert_close(loss.qvalue_network_params.get(q_key)[1], trunk.detach())  # still the same tensor
    # a checkpoint of another loss loads (SACLoss's own load_state_dict cannot write the views)
    other = make_loss(shared_features=[16], hidden=(16,), seed=3)
    sd = {k: v.clone() for k, v in loss.state_dict().items()}
    other.load_state_dict(sd)
    ot = other.actor_network_params.get(a_key)
    assert torch.equal(ot, trunk) and other.qvalue_network_params.get(q_key).data_ptr() == ot.data_ptr()
    o1, o2 = run(loss, batch)[0], run(other, batch)[0]
    for k in LOSS_KEYS:
        assert o1[k].item() == pytest.approx(o2[k].item(), rel=1e-6), k
    # plain SAC (FastSACLoss -> SACLoss.forward) keeps the trunk shared too
    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, shape=(2,))
    actor, qvalue = sac_actor_critic(8, spec, hidden=(16,), shared_features=[16])
    sac = FastSACLoss(actor_network=actor, qvalue_network=qvalue, action_spec=spec, loss_function="l2")
    assert sac.qvalue_network_params.get(q_key).data_ptr() == sac.actor_network_params.get(a_key).data_ptr()


# ------------------------------------------------------------------------------------ config
def test_config_instantiates_the_loss():
    cfg = compose("train", ["algo=uc_sac", "algo.model.hidden=[32,32]"])
    assert cfg.algo.name == "uc_sac" and cfg.algo.builder == "wcrl.algos.build_sac"
    assert cfg.algo.loss.delta == 0.5 and cfg.algo.model.shared_features is None
    spec = Bounded(-1.0, 1.0, shape=(2,))
    actor, qvalue = sac_actor_critic(8, spec, hidden=tuple(cfg.algo.model.hidden))
    loss = hydra.utils.instantiate(cfg.algo.loss)(actor_network=actor, qvalue_network=qvalue, action_spec=spec)
    assert isinstance(loss, UserCompliantSACLoss)
    assert (loss.delta, loss.risk_discount, loss.prior_clip, loss.log_alpha.exp().item()) == (0.5, True, 0.99, 1.0)
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    batch = make_batch()
    assert loss.fast_path_reason(batch) is None
    out = loss(batch)
    sum(v for k, v in out.items() if k.startswith("loss_")).backward()
    # delta follows the training user's target divergence (Table 4.1) when the config has one
    root = OmegaConf.create({"user": {"target_divergence": 1.2},
                             "algo": OmegaConf.to_container(cfg.algo, resolve=False)})
    assert hydra.utils.instantiate(root.algo.loss)(actor_network=actor, qvalue_network=qvalue,
                                                   action_spec=spec).delta == 1.2


def test_build_sac_with_shared_features():
    cfg = compose("train", ["algo=uc_sac", "algo.model.hidden=[16]", "algo.model.shared_features=[16]"])
    spec = Bounded(-1.0, 1.0, shape=(2,))
    env = SimpleNamespace(observation_spec=Composite(observation=Unbounded(shape=(8,))),
                          full_action_spec_unbatched=Composite(action=spec),
                          fake_tensordict=lambda: TensorDict({"observation": torch.zeros(8)}, []))
    parts = build_sac(cfg.algo, env)
    assert isinstance(parts.loss, UserCompliantSACLoss)
    assert parts.loss.fast_path_reason() == "actor and critic share parameters"
    out = parts.loss(make_batch())
    sum(v for k, v in out.items() if k.startswith("loss_")).backward()
    parts.target_updater.step()
