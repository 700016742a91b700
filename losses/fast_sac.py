"""SAC loss with the same math as TorchRL's ``SACLoss`` (v2), computed faster on CPU.

:class:`FastSACLoss` subclasses :class:`torchrl.objectives.SACLoss`: same constructor, same
parameters and target buffers (``actor_network_params``, ``qvalue_network_params`` stacked
``[num_qvalue_nets, ...]``, ``log_alpha``, ``target_qvalue_network_params``), same value estimator
(``make_value_estimator(gamma=...)``), same ``in_keys``/``out_keys``, same ``state_dict`` (a
checkpoint of one loads into the other), and it works unchanged with ``SoftUpdate(loss, tau)`` and
:func:`wcrl.algos.param_groups`. Only ``forward`` differs, and only in how it computes.

What it computes (Sec. 3.4.2, Eq. 3.23-3.24 of the thesis; SAC v2, no value network). For a batch
of transitions (s, a, r, s', d), d = ``("next", "terminated")``, with a' ~ pi(.|s') and a~ ~ pi(.|s)
reparameterised (TorchRL's ``TanhNormal``: a = tanh(mu + sigma * eps), eps ~ N(0, I)):

    y           = r + gamma (1 - d) ( min_i Qbar_i(s', a') - alpha log pi(a'|s') )       (3.23)
    loss_qvalue = mean_batch  sum_i dist(Q_i(s, a), y)     dist: l2 / l1 / smooth_l1      (3.23)
    loss_actor  = mean_batch ( alpha log pi(a~|s) - min_i Q_i(s, a~) )                     (3.24)
    loss_alpha  = mean_batch ( -log_alpha (log pi(a~|s) + target_entropy) )

with alpha = exp(log_alpha) detached, target_entropy = -action_dim for ``"auto"``, Qbar_i the target
critics and no gradient through y; the critics are detached in loss_actor and log pi in loss_alpha,
so loss_qvalue trains the critics only, loss_actor the actor only and loss_alpha the temperature
only. The output TensorDict has loss_actor, loss_qvalue, loss_alpha, alpha and entropy
(-mean log pi(a~|s)); the per-sample ``td_error`` (max_i |Q_i(s, a) - y|) is written into the input
TensorDict, as SACLoss does. The random draws are SACLoss's (the eps of s' first, then the eps of
s), so seeded alike both give the same losses and gradients up to float rounding.

How it differs from SACLoss: speed only. ``forward`` is one ``torch.autograd.Function`` with a
hand-written backward, in place of TensorDict, vmap and distribution code differentiated by autograd:

- the K twin critics are one batched MLP over the stacked weights SACLoss holds anyway: each
  layer of all K critics is one ``torch.bmm``, the bias added in place afterwards (``baddbmm`` /
  ``addmm`` first copy the broadcast bias into the fresh, cache-cold output: ~0.3 ms per
  [2, 512, 256] layer on one core, about 3 % of the update); Q(s, a) and Q(s, a~) go through the
  online critics in one call (2B rows), Qbar(s', a') through the target critics in another;
- the actor runs once, on the concatenated batch [s'; s];
- layers with a thin output (the Q heads, the actor's head) are computed as W @ h^T and the
  first layers (few inputs) with the bias folded into the matmul (a ones column): MKL is several
  times slower on thin outputs and on broadcasting a bias into a wide output;
- the backward computes only what the three losses need: the critics' weight gradients from the
  Q(s, a) rows; for loss_actor, d min_i Q_i(s, a~) / d a~ through, for each sample, the one critic
  that attains the min (the others contribute exactly zero), which is half the matmul work of
  differentiating all K critics, and no critic weight gradients; the actor's gradients from the s
  rows; each elementwise backward step is one fused op (``threshold_backward``, ``softplus_backward``);
- the parameter tensors are looked up once and cached (dropped on ``.to()`` and ``load_state_dict``).

Anything the fast path does not cover goes to ``SACLoss.forward`` (same results at TorchRL's speed,
with one warning): a value network (v1), a value estimator other than TD(0) (or with
``average_rewards``), ``reduction`` other than "mean", prioritized weights or loss masks in the
batch, ``skip_done_states``, ``steps_to_next_obs``, a batch that is not 1-D, or networks other than
an MLP (Linear layers, ReLU or Tanh between them) -> ``NormalParamExtractor`` with a (biased)
softplus -> ``TanhNormal`` for the actor and an MLP over the concatenated in_keys for the critic.
:meth:`FastSACLoss.fast_path_reason` says which applies.

The kernel's regulariser is pluggable: alpha log pi (SAC) or, for :class:`~wcrl.losses.UserCompliantSACLoss`
(a subclass, ``losses/user_compliant_sac.py``), alpha D' with D' the risk-discounted closed-form KL
from the user prior (``_fast_prior`` supplies its inputs; the forward computes D' from loc/scale, the
backward adds dD'/dloc, dD'/dscale to the actor's head gradients in place of the log-pi terms, and
loss_alpha becomes the dual-ascent loss log_alpha (delta - D')). For SAC nothing changes.

``compile=True`` runs the forward kernel through ``torch.compile`` (inductor fuses its elementwise
work; the backward stays eager: its per-critic row groups have data-dependent sizes). On the 2-core
Xeon (AVX-512) this was developed on it did not pay: the time is in the fp32 matmuls, which inductor
also hands to MKL, and the first update compiles for several seconds. So it is off by default;
``scripts/bench/bench_sac.py --compile`` measures it on another CPU.

Speed (``scripts/bench/bench_sac.py``, one thread, batch 256, 2 x 256 networks): the wcrl training step
runs about 1.7-1.8 x as many updates/s with this loss as with SACLoss. The floor is the matmul work:
15 [256 x 256 x 256]-sized products per update (TorchRL's SACLoss does 16, Stable-Baselines3's
SAC 18), the rest is memory traffic of the elementwise steps, the optimizer and the target update.
"""
from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, biased_softplus, dispatch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable
from torchrl.modules import TanhNormal
from torchrl.objectives import SACLoss
from torchrl.objectives.value import TD0Estimator

__all__ = ["FastSACLoss"]

_ACTS = {nn.ReLU: "relu", nn.Tanh: "tanh"}
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
_LOG2 = math.log(2.0)
_aten = torch.ops.aten


# ------------------------------------------------------------------------------------ network plan
@dataclass(frozen=True)
class _MLP:
    weights: tuple  # param key of each Linear's weight
    biases: tuple  # param key of each Linear's bias, or None
    act: str  # "relu" | "tanh"


@dataclass(frozen=True)
class _Plan:
    obs_key: object  # the actor's one in_key
    q_keys: tuple  # the critic's in_keys, concatenated in this order
    q_action_pos: int  # where the action is among them
    actor: _MLP
    critic: _MLP
    sp_bias: float  # scale = max(softplus(raw + sp_bias) + sp_min, scale_lb)
    sp_min: float
    scale_lb: float
    safe_tanh: bool
    low: tuple | None  # action bounds when not [-1, 1]
    high: tuple | None
    n_act: int


def _mlp_plan(seq: nn.Module, names: dict) -> _MLP | None:
    if not isinstance(seq, nn.Sequential) or not len(seq) or not isinstance(seq[-1], nn.Linear):
        return None
    acts, ws, bs = set(), [], []
    for i, m in enumerate(seq):
        if i % 2 == 0:
            if not isinstance(m, nn.Linear):
                return None
            key = tuple(names[id(m)].split("."))
            ws.append(key + ("weight",))
            bs.append(key + ("bias",) if m.bias is not None else None)
        elif type(m) in _ACTS:
            acts.add(_ACTS[type(m)])
        else:
            return None
    if len(acts) > 1:
        return None
    return _MLP(tuple(ws), tuple(bs), acts.pop() if acts else "relu")


def _shared_keys(actor: nn.Module, qvalue: nn.Module) -> tuple:
    """((critic key, actor key), ...) of the parameters both networks hold (a shared trunk)."""
    a_names = {id(p): tuple(n.split(".")) for n, p in actor.named_parameters()}
    return tuple((tuple(n.split(".")), a_names[id(p)]) for n, p in qvalue.named_parameters() if id(p) in a_names)


def _make_plan(loss: SACLoss, actor: nn.Module, qvalue: nn.Module) -> tuple[_Plan | None, str]:
    """Describe the networks for the fast path, or return (None, why not)."""
    mods = list(getattr(actor, "module", []) or [])
    if len(mods) != 2 or not isinstance(mods[0], TensorDictModule):
        return None, "the actor is not a ProbabilisticActor over one TensorDictModule"
    tdm, prob = mods
    if getattr(prob, "distribution_class", None) is not TanhNormal:
        return None, "the actor's distribution is not TanhNormal"
    kw = dict(getattr(prob, "distribution_kwargs", None) or {})
    if kw.pop("tanh_loc", False) or kw.pop("event_dims", None) not in (1, None):
        return None, "TanhNormal with tanh_loc or event_dims != 1"
    safe = bool(kw.pop("safe_tanh", True))
    kw.pop("upscale", None)  # only used with tanh_loc
    low, high = kw.pop("low", -1.0), kw.pop("high", 1.0)
    if kw:
        return None, f"TanhNormal arguments {sorted(kw)}"
    if list(prob.in_keys) != ["loc", "scale"] or list(tdm.out_keys) != ["loc", "scale"] or len(tdm.in_keys) != 1:
        return None, "the actor's keys"
    if prob.out_keys[0] != loss.tensor_keys.action:
        return None, "the actor's action key"
    net = tdm.module
    if not (isinstance(net, nn.Sequential) and len(net) == 2 and isinstance(net[1], NormalParamExtractor)):
        return None, "the actor is not MLP -> NormalParamExtractor"
    ext, sm = net[1], net[1].scale_mapping
    if isinstance(sm, biased_softplus):
        sp_bias, sp_min = float(sm.bias), float(sm.min_val)
    elif sm is torch.nn.functional.softplus:
        sp_bias, sp_min = 0.0, 0.0
    else:
        return None, "the actor's scale mapping is not a (biased) softplus"
    a_mlp = _mlp_plan(net[0], {id(m): n for n, m in actor.named_modules()})
    if a_mlp is None:
        return None, "the actor's network is not a plain MLP"
    if not isinstance(qvalue, TensorDictModule) or len(qvalue.out_keys) != 1:
        return None, "the critic is not a TensorDictModule"
    q_mlp = _mlp_plan(qvalue.module, {id(m): n for n, m in qvalue.named_modules()})
    if q_mlp is None:
        return None, "the critic's network is not a plain MLP"
    q_keys = tuple(qvalue.in_keys)
    if loss.tensor_keys.action not in q_keys or qvalue.out_keys[0] != loss.tensor_keys.state_action_value:
        return None, "the critic's keys"
    n_out = net[0][-1].out_features
    if n_out % 2:
        return None, "odd actor output"
    low_t = torch.as_tensor(low, dtype=torch.float64).expand(n_out // 2)
    high_t = torch.as_tensor(high, dtype=torch.float64).expand(n_out // 2)
    trivial = bool((low_t == -1).all() and (high_t == 1).all())
    plan = _Plan(obs_key=tdm.in_keys[0], q_keys=q_keys, q_action_pos=q_keys.index(loss.tensor_keys.action),
                 actor=a_mlp, critic=q_mlp, sp_bias=sp_bias, sp_min=sp_min, scale_lb=float(ext.scale_lb),
                 safe_tanh=safe, low=None if trivial else tuple(low_t.tolist()),
                 high=None if trivial else tuple(high_t.tolist()), n_act=n_out // 2)
    return plan, ""


# ------------------------------------------------------------------------------------ kernels
def _act_(x: Tensor, act: str) -> Tensor:
    return x.relu_() if act == "relu" else x.tanh_()


def _act_bwd(g: Tensor, out: Tensor, act: str) -> Tensor:
    """Gradient w.r.t. the pre-activation given the activation's output (as autograd does)."""
    return _aten.threshold_backward(g, out, 0) if act == "relu" else _aten.tanh_backward(g, out)


def _act_bwd_(g: Tensor, out: Tensor, act: str) -> Tensor:
    """:func:`_act_bwd` in place on ``g`` (a temporary)."""
    if act == "relu":
        return _aten.threshold_backward.grad_input(g, out, 0, grad_input=g)
    return _aten.tanh_backward.grad_input(g, out, grad_input=g)


_NARROW = 16  # layers with at most this many outputs are computed as W @ h^T (MKL is slow on thin outputs)
_SMALL_K = 64  # layers with at most this many inputs get the bias folded into the matmul (a ones column)


def _linear(h: Tensor, w: Tensor, b: Tensor | None) -> Tensor:
    """``h @ w.T + b`` for ``h`` [N, in], ``w`` [out, in]; in the layout that is fastest for the shape."""
    n_out, n_in = w.shape
    if n_out <= _NARROW:
        return (torch.addmm(b.unsqueeze(1), w, h.t()) if b is not None else w @ h.t()).t()  # [N, out] view
    if b is not None and n_in <= _SMALL_K:
        return torch.cat([h, h.new_ones(h.shape[0], 1)], 1) @ torch.cat([w, b.unsqueeze(1)], 1).t()
    return h @ w.t() if b is None else (h @ w.t()).add_(b)


def _mlp_fwd(x: Tensor, ws, bs, act: str) -> list[Tensor]:
    """Plain MLP; returns every layer's output (activated, except the last)."""
    outs, h = [], x
    for i, (w, b) in enumerate(zip(ws, bs)):
        h = _linear(h, w, b)
        if i < len(ws) - 1:
            h = _act_(h, act)
        outs.append(h)
    return outs


def _mlp_bwd(g: Tensor, x: Tensor, outs, ws, bs, act: str) -> list:
    """[dW0, db0, dW1, ...] of a plain MLP given d loss / d output ``g`` (no input gradient)."""
    n = len(ws)
    grads: list = [None] * (2 * n)
    for i in range(n - 1, -1, -1):
        inp = outs[i - 1] if i else x
        grads[2 * i] = (inp.t() @ g).t().contiguous() if inp.shape[1] <= _SMALL_K else g.t() @ inp
        if bs[i] is not None:
            grads[2 * i + 1] = g.sum(0)
        if i:
            g = _act_bwd_(g @ ws[i], outs[i - 1], act)
    return grads


def _ens_fwd(x: Tensor, ws, bs, act: str) -> list[Tensor]:
    """K stacked MLPs (weights ``[K, out, in]``) on one input ``x`` ``[N, in]``; outputs ``[K, N, .]``."""
    k, n = ws[0].shape[0], x.shape[0]
    # all K first layers as one batched matmul over the shared input (batch stride 0), straight into a
    # contiguous [K, N, H]: one [N, K*H] matmul viewed as [K, N, H] is strided, and the next baddbmm
    # copies a strided input first (~0.5 ms for [2, 512, 256] on one core: more than the matmul itself)
    xk, w0t = x.expand(k, n, x.shape[-1]), ws[0].transpose(1, 2)
    h = torch.bmm(xk, w0t) if bs[0] is None else torch.bmm(xk, w0t).add_(bs[0].unsqueeze(1))
    if len(ws) > 1:
        h = _act_(h, act)
    outs = [h]
    for i in range(1, len(ws)):
        w, b = ws[i], bs[i]
        if w.shape[1] <= _NARROW:  # thin output (the Q value): W @ h^T
            h = torch.bmm(w, h.transpose(1, 2))
            h = (h if b is None else h.add_(b.unsqueeze(-1))).transpose(1, 2)
        else:
            wt = w.transpose(1, 2)
            h = torch.bmm(h, wt) if b is None else torch.bmm(h, wt).add_(b.unsqueeze(1))
        if i < len(ws) - 1:
            h = _act_(h, act)
        outs.append(h)
    return outs


def _q_input(plan: _Plan, parts: list, action: Tensor) -> Tensor:
    if len(parts) == 1:
        return action
    xs = list(parts)
    xs[plan.q_action_pos] = action
    return torch.cat(xs, -1)


def _forward_kernel(plan: _Plan, lossfn: str, obs, nobs, q_cur, q_next, act, reward, not_term, eps, log_alpha,
                    alpha, target_entropy, gamma, a_w, a_b, q_w, q_b, t_w, t_b, prior=None):
    """Losses and everything the backward needs (no autograd).

    The regulariser that alpha weighs is log pi (SAC) when ``prior`` is None, else the risk-discounted
    divergence D' to the user prior (user-compliant SAC, ``losses/user_compliant_sac.py``): ``prior`` =
    (m_p, s_p, w, delta) with m_p, s_p the prior's pre-tanh mean and std and w = 1 - risk, all
    [2B, n_act] in the rows of the actor batch [s'; s], and delta the target divergence."""
    B, na = obs.shape[0], plan.n_act
    # actor on [s'; s]
    xa = torch.cat([nobs, obs], 0)
    a_outs = _mlp_fwd(xa, a_w, a_b, plan.actor.act)
    out = a_outs[-1]
    loc, raw = out[:, :na], out[:, na:]
    u = raw + plan.sp_bias
    sp = torch.nn.functional.softplus(u)
    if plan.sp_min:
        sp = sp + plan.sp_min
    scale = sp.clamp_min(plan.scale_lb)
    pre = loc + eps * scale  # Normal.rsample
    th = pre.tanh()
    if plan.safe_tanh:  # TorchRL's SafeTanhTransform
        lim = 1.0 - torch.finfo(th.dtype).resolution
        th = th.clamp_(-lim, lim)
    # log N(pre; loc, scale) (with (pre - loc) / scale = eps) - log|d tanh / d pre|
    logn = (eps * eps).mul_(-0.5).sub_(scale.log()).sub_(_LOG_SQRT_2PI)
    ladj = 2.0 * ((_LOG2 - pre) - torch.nn.functional.softplus(-2.0 * pre))  # TanhTransform
    logp = (logn - ladj).sum(-1)
    if plan.low is not None:
        low = torch.tensor(plan.low, dtype=th.dtype, device=th.device)
        half = (torch.tensor(plan.high, dtype=th.dtype, device=th.device) - low) / 2
        action = th * half + (low + half)
        logp = logp - half.abs().log().sum()
    else:
        half, action = None, th
    a_next, a_pi = action[:B], action[B:]
    logp_pi = logp[B:]
    if prior is None:  # SAC: alpha log pi
        reg, kl_g = logp, (None, None)
    else:  # D' = sum_k w_k KL(N(m_p, s_p) || N(loc, scale))_k, and dD'/dloc, dD'/dscale of the s rows
        m_p, s_p, w, _ = prior
        d = loc - m_p
        iv = scale.reciprocal().square_()  # 1 / scale^2
        q2 = (s_p * s_p).add_(d * d)  # s_p^2 + (m_p - loc)^2
        reg = (((scale / s_p).log_().add_((q2 * iv).mul_(0.5)).sub_(0.5)).mul_(w)).sum(-1)
        ws, iv_s = w[B:], iv[B:]
        kl_g = (ws * iv_s * d[B:], (ws / scale[B:]).mul_((q2[B:] * iv_s).neg_().add_(1.0)))
    reg_next, reg_pi = reg[:B], reg[B:]
    # critics: online on [(s, a); (s, a~)], target on (s', a')
    xq = torch.cat([_q_input(plan, q_cur, act), _q_input(plan, q_cur, a_pi)], 0)
    xt = _q_input(plan, q_next, a_next)
    q_outs = _ens_fwd(xq, q_w, q_b, plan.critic.act)
    t_out = _ens_fwd(xt, t_w, t_b, plan.critic.act)[-1].squeeze(-1)  # [K, B]
    qall = q_outs[-1].squeeze(-1)  # [K, 2B]
    q_data, q_pi = qall[:, :B], qall[:, B:]
    next_value = (t_out - alpha * reg_next).min(0)[0]
    target = reward + gamma * not_term * next_value  # TD(0), as TorchRL's td0_return_estimate
    diff = q_data - target
    if lossfn == "l2":
        dist = diff * diff
    elif lossfn == "l1":
        dist = diff.abs()
    else:
        dist = torch.nn.functional.smooth_l1_loss(q_data, target.expand_as(q_data), reduction="none")
    loss_q = dist.sum(0).mean()
    min_q_pi, k_pi = q_pi.min(0)
    loss_actor = (alpha * reg_pi - min_q_pi).mean()
    if prior is None:
        loss_alpha = (-log_alpha * (logp_pi + target_entropy)).mean()
        kl = None
    else:  # dual ascent on the constraint D' <= delta: log_alpha grows while D' > delta
        loss_alpha = (log_alpha * (prior[3] - reg_pi)).mean()
        kl = reg_pi.mean()
    entropy = -logp_pi.mean()
    td_error = diff.abs().max(0)[0]
    saved = (xa, xq, eps, u, sp, scale, pre, th, diff, k_pi, reg_pi, half, *kl_g, a_outs, q_outs)
    return (loss_actor, loss_q, loss_alpha, entropy, td_error, kl), saved


def _critic_grads(plan: _Plan, lossfn: str, g_q: Tensor, diff: Tensor, xq: Tensor, q_outs, q_w, q_b) -> list:
    """d loss_qvalue / d theta_Q (all K critics), from the Q(s, a) rows (the first B) only."""
    K, B, nl, act = q_w[0].shape[0], diff.shape[1], len(q_w), plan.critic.act
    if lossfn == "l2":
        g = diff * (g_q * (2.0 / B))
    elif lossfn == "l1":
        g = diff.sign() * (g_q / B)
    else:  # smooth_l1, beta = 1
        g = diff.clamp(-1.0, 1.0) * (g_q / B)
    g = g.unsqueeze(-1)  # d loss / d Q, [K, B, 1]
    grads: list = [None] * (2 * nl)
    for i in range(nl - 1, -1, -1):
        if i:
            inp = q_outs[i - 1][:, :B]
            grads[2 * i] = torch.bmm(g.transpose(1, 2), inp)
        else:  # few inputs: (x^T g)^T
            x = xq[:B]
            grads[0] = torch.bmm(x.t().expand(K, x.shape[1], B), g).transpose(1, 2).contiguous()
        if q_b[i] is not None:
            grads[2 * i + 1] = g.sum(1)
        if i:
            g = g * q_w[i] if g.shape[-1] == 1 else torch.bmm(g, q_w[i])  # an outer product for a 1-wide layer
            g = _act_bwd_(g, inp, act)
    return grads


def _actor_grads(plan: _Plan, g_actor: Tensor, alpha: Tensor, k_pi: Tensor, xa, xq, eps, u, sp, scale, pre, th, half,
                 a_outs, q_outs, a_w, a_b, q_w, act_col: int, kl_g=(None, None)) -> list:
    """d loss_actor / d theta_pi: through a~ into the (detached) critics, and through the regulariser:
    log pi (SAC) or, given ``kl_g`` = (dD'/dloc, dD'/dscale) of the s rows, the divergence D'."""
    K, nl, B, na, act_q = q_w[0].shape[0], len(q_w), k_pi.shape[0], plan.n_act, plan.critic.act
    coef = g_actor / B
    # d(-min_k Q_k(s, a~)) / d a~: through the minimising critic of each sample only (the others contribute 0)
    g_a = xq.new_empty(B, na)
    for k in range(K):
        idx = (k_pi == k).nonzero().squeeze(1)
        if not idx.numel():
            continue
        rows = idx + B  # the (s, a~) rows of the online critics
        g = (-coef * q_w[-1][k]).expand(idx.numel(), -1)  # d(-Q_k) / d h_{L-1}
        for i in range(nl - 2, -1, -1):
            g = _act_bwd(g, q_outs[i][k].index_select(0, rows), act_q)
            g = g @ (q_w[i][k] if i else q_w[0][k][:, act_col:act_col + na])
        g_a.index_copy_(0, idx, g)
    if half is not None:
        g_a = g_a * half
    sl = slice(B, 2 * B)  # the s rows of the actor batch [s'; s]
    th, pre, eps, scale, u, sp = th[sl], pre[sl], eps[sl], scale[sl], u[sl], sp[sl]
    g_lp = coef * alpha  # d loss_actor / d log pi (or d D'), per sample
    g_pre = g_a * (1 - th * th)  # SafeTanh backward
    if kl_g[0] is None:
        # log pi = sum(-eps^2 / 2 - log scale - log sqrt(2 pi)) - sum(2 (log 2 - pre - softplus(-2 pre)))
        g_pre += g_lp * (2.0 - _aten.softplus_backward(torch.full_like(pre, 4.0), -2.0 * pre, 1.0, 20.0))
        g_scale = (g_pre * eps).sub_(g_lp / scale)  # pre = loc + eps * scale
        g_loc = g_pre
    else:  # D' depends on (loc, scale) directly, not on the sample: no log-pi / tanh-jacobian term
        g_scale = (g_pre * eps).add_(g_lp * kl_g[1])
        g_loc = g_pre.add_(g_lp * kl_g[0])
    g_scale.masked_fill_(sp < plan.scale_lb, 0.0)  # clamp_min backward
    g_raw = _aten.softplus_backward(g_scale, u, 1.0, 20.0)
    return _mlp_bwd(torch.cat([g_loc, g_raw], -1), xa[sl], [o[sl] for o in a_outs], a_w, a_b, plan.actor.act)


class _FastSACFn(torch.autograd.Function):
    """The three SAC losses as one autograd node with a hand-written backward."""

    @staticmethod
    def forward(ctx, loss: "FastSACLoss", data: tuple, log_alpha: Tensor, *params: Tensor):
        plan = loss._plan
        na, nq = 2 * len(plan.actor.weights), 2 * len(plan.critic.weights)
        a_p, q_p = params[:na], params[na:]
        t_p = loss._fast_target_params()
        obs, nobs, q_cur, q_next, act, reward, not_term, eps, alpha, act_col, prior = data
        te, gamma = loss.target_entropy, loss.value_estimator.gamma
        outs, saved = loss._fwd(plan, loss.loss_function, obs, nobs, q_cur, q_next, act, reward, not_term, eps,
                                log_alpha.detach(), alpha, te, gamma, a_p[0::2], a_p[1::2], q_p[0::2], q_p[1::2],
                                t_p[0::2], t_p[1::2], prior)
        *tensors, a_outs, q_outs = saved  # xa, xq, eps, u, sp, scale, pre, th, diff, k_pi, reg_pi, half, kl_g
        ctx.save_for_backward(*tensors, *a_outs, *q_outs, *a_p, *q_p)
        ctx.set_materialize_grads(False)
        ctx.mark_non_differentiable(*(o for o in outs[3:] if o is not None))
        ctx.plan, ctx.lossfn, ctx.alpha, ctx.te, ctx.act_col = plan, loss.loss_function, alpha, te, act_col
        ctx.delta = None if prior is None else prior[3]
        return outs

    @staticmethod
    @once_differentiable
    def backward(ctx, g_actor, g_q, g_alpha, _g_entropy, _g_td, _g_kl):
        plan = ctx.plan
        la, lq, n0 = len(plan.actor.weights), len(plan.critic.weights), 14
        saved = ctx.saved_tensors
        xa, xq, eps, u, sp, scale, pre, th, diff, k_pi, reg_pi, half, kl_gloc, kl_gscale = saved[:n0]
        a_outs, q_outs = saved[n0:n0 + la], saved[n0 + la:n0 + la + lq]
        a_p, q_p = saved[n0 + la + lq:n0 + la + lq + 2 * la], saved[n0 + la + lq + 2 * la:]
        need = ctx.needs_input_grad
        a_grads = [None] * (2 * la)
        if g_actor is not None and any(need[3:3 + 2 * la]):
            a_grads = _actor_grads(plan, g_actor, ctx.alpha, k_pi, xa, xq, eps, u, sp, scale, pre, th, half, a_outs,
                                   q_outs, a_p[0::2], a_p[1::2], q_p[0::2], ctx.act_col, (kl_gloc, kl_gscale))
        q_grads = [None] * (2 * lq)
        if g_q is not None and any(need[3 + 2 * la:]):
            q_grads = _critic_grads(plan, ctx.lossfn, g_q, diff, xq, q_outs, q_p[0::2], q_p[1::2])
        g_log_alpha = None
        if g_alpha is not None and need[2]:
            if ctx.delta is None:  # reg_pi = log pi(a~|s)
                g_log_alpha = -(reg_pi + ctx.te).mean() * g_alpha
            else:  # reg_pi = D'(s)
                g_log_alpha = (ctx.delta - reg_pi).mean() * g_alpha
        return (None, None, g_log_alpha, *a_grads, *q_grads)


# ------------------------------------------------------------------------------------ loss module
class FastSACLoss(SACLoss):
    """TorchRL's :class:`~torchrl.objectives.SACLoss` with a fast ``forward`` (see the module docstring).

    Same arguments as SACLoss, plus ``compile``: run the forward kernel through ``torch.compile``
    (off by default: it did not pay on the CPU this was measured on, and the first update compiles).

    Networks sharing parameters (``wcrl.models.sac_actor_critic(shared_features=...)``, Fig. 4.4: a
    feature trunk used by the actor and the critic) take the SACLoss path and are kept shared: the
    loss is built with ``separate_losses=True`` (forced), so, as TorchRL does it, the critics' copies
    of the shared tensors are detached views of the actor's parameters. The shared trunk is thus
    trained by ``loss_actor`` only (the critic heads by ``loss_qvalue`` on the trunk's features; as
    Stable-Baselines3 does with ``share_features_extractor=True``), it is optimised in the
    ``actor_network_params`` group, and the target critics hold a soft-updated copy of it. (Without
    ``separate_losses`` SACLoss would silently give each critic its own re-initialised trunk.)
    SACLoss's own ``load_state_dict`` cannot load into those views and ``.to()`` breaks them: this
    class loads the actor's values and re-links the views (:meth:`_relink_shared`).
    """

    _FALLBACK = "SACLoss.forward"  # what the warning names when the fast path does not apply

    def __init__(self, actor_network, qvalue_network, value_network=None, *, compile: bool = False, **kwargs):
        self.__dict__["_shared"] = shared = _shared_keys(actor_network, qvalue_network)
        if shared:
            kwargs["separate_losses"] = True
        super().__init__(actor_network, qvalue_network, value_network, **kwargs)
        if value_network is not None:
            plan, why = None, "a value network (SAC v1)"
        elif shared:
            plan, why = None, "actor and critic share parameters"
        else:
            plan, why = _make_plan(self, actor_network, qvalue_network)
        self._plan, self._why_not = plan, why
        self._param_cache = self._target_cache = None
        self._warned = False
        self.compiled = bool(compile)  # (not ``self.compile``: that is nn.Module.compile)
        # the backward has data-dependent shapes (the rows of each critic), so only the forward is compiled
        self._fwd = torch.compile(_forward_kernel, dynamic=False) if self.compiled else _forward_kernel

    # -- parameters
    def _fast_params(self) -> tuple[Tensor, ...]:
        if self._param_cache is None:
            out = []
            for params, mlp in ((self.actor_network_params, self._plan.actor),
                                (self.qvalue_network_params, self._plan.critic)):
                out += [params.get(k) if k is not None else None for pair in zip(mlp.weights, mlp.biases) for k in pair]
            self._param_cache = tuple(out)
        return self._param_cache

    def _fast_target_params(self) -> tuple:
        if self._target_cache is None:
            tp = self.target_qvalue_network_params
            c = self._plan.critic
            self._target_cache = tuple(tp.get(k) if k is not None else None for pair in zip(c.weights, c.biases)
                                       for k in pair)
        return self._target_cache

    def _relink_shared(self) -> None:
        """Make the critics' entries of the shared parameters views of the actor's again."""
        for q_key, a_key in self._shared:
            p = self.actor_network_params.get(a_key)
            self.qvalue_network_params.get(q_key).data = p.data.expand(self.num_qvalue_nets, *p.shape)

    def _apply(self, fn, *args, **kwargs):
        self._param_cache = self._target_cache = None
        out = super()._apply(fn, *args, **kwargs)
        self._relink_shared()
        return out

    def load_state_dict(self, state_dict, *args, **kwargs):
        if self._shared:  # the critics' views of shared parameters come from the actor's entries
            skip = {"qvalue_network_params." + ".".join(q) for q, _ in self._shared}
            meta = getattr(state_dict, "_metadata", None)
            state_dict = OrderedDict((k, v) for k, v in state_dict.items() if k not in skip)
            if meta is not None:
                state_dict._metadata = meta
        out = super().load_state_dict(state_dict, *args, **kwargs)
        self._relink_shared()
        self._param_cache = self._target_cache = None
        return out

    # -- dispatch
    def fast_path_reason(self, tensordict: TensorDictBase | None = None) -> str | None:
        """None when ``forward`` takes the fast path (for this batch), else why it falls back to SACLoss."""
        if self._plan is None:
            return self._why_not
        if self._version != 2:
            return "a value network (SAC v1)"
        est = self.value_estimator
        if type(est) is not TD0Estimator or getattr(est, "average_rewards", False):
            return f"value estimator {type(est).__name__}"
        if self.reduction != "mean":
            return f"reduction={self.reduction!r}"
        if self.skip_done_states:
            return "skip_done_states"
        if tensordict is not None:
            if tensordict.batch_dims != 1:
                return f"batch shape {tuple(tensordict.batch_size)}"
            if self.use_prioritized_weights in (True, "auto") and self.tensor_keys.priority_weight in tensordict.keys():
                return "prioritized weights"
            for k in self._loss_mask_keys():
                if tensordict.get(k, None) is not None:
                    return f"loss mask {k}"
            if tensordict.get(est.tensor_keys.steps_to_next_obs, None) is not None:
                return "steps_to_next_obs"
            n = tensordict.batch_size[0]
            for key in (("next", self.tensor_keys.reward), ("next", self.tensor_keys.done)):
                v = tensordict.get(key, None)
                if v is None or v.numel() != n:
                    return f"{key} missing or not one value per sample"
        return None

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        why = self.fast_path_reason(tensordict)
        if why is not None:
            if not self._warned:
                warnings.warn(f"{type(self).__name__}: falling back to {self._FALLBACK} ({why})", stacklevel=2)
                self._warned = True
            return self._fallback_forward(tensordict)
        return self._fast_forward(tensordict)

    def _fallback_forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return SACLoss.forward(self, tensordict)

    def _fast_prior(self, tensordict: TensorDictBase, n: int):
        """The regulariser's inputs for the kernel: None = SAC's alpha log pi (see ``_forward_kernel``)."""
        return None

    def _fast_forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        plan, keys = self._plan, self.tensor_keys
        nxt = tensordict.get("next")
        obs, nobs = tensordict.get(plan.obs_key), nxt.get(plan.obs_key)
        act = tensordict.get(keys.action)
        B = obs.shape[0]
        pos = plan.q_action_pos
        q_cur = [act if i == pos else obs if k == plan.obs_key else tensordict.get(k) for i, k in enumerate(plan.q_keys)]
        q_next = [None if i == pos else nobs if k == plan.obs_key else nxt.get(k) for i, k in enumerate(plan.q_keys)]
        act_col = sum(p.shape[-1] for p in q_cur[:pos])
        reward = nxt.get(keys.reward).reshape(B)
        done = nxt.get(keys.done)
        terminated = nxt.get(keys.terminated, done).reshape(B)
        not_term = (~terminated).int()
        dtype, device = obs.dtype, obs.device
        # SACLoss draws the noise of s' (target) first, then the noise of s (actor loss)
        eps = torch.cat([torch.empty(B, plan.n_act, dtype=dtype, device=device).normal_(),
                         torch.empty(B, plan.n_act, dtype=dtype, device=device).normal_()], 0)
        alpha = self._alpha
        prior = self._fast_prior(tensordict, B)
        data = (obs, nobs, q_cur, q_next, act, reward, not_term, eps, alpha, act_col, prior)
        loss_actor, loss_q, loss_alpha, entropy, td_error, kl = _FastSACFn.apply(self, data, self.log_alpha,
                                                                                *self._fast_params())
        tensordict.set(keys.priority, td_error)
        out = {"loss_actor": loss_actor, "loss_qvalue": loss_q, "loss_alpha": loss_alpha, "alpha": alpha,
               "entropy": entropy}
        if kl is not None:
            out["kl"] = kl
        return TensorDict(out, batch_size=[])
