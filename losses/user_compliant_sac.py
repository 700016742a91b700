"""User-compliant SAC (Sec. 4.3, Algorithm 7, Eq. 4.4-4.12; docs/thesis_notes.md §5).

:class:`UserCompliantSACLoss` is SAC with the entropy regulariser alpha log pi replaced by the
risk-discounted forward KL from the user's intent prior to the policy. Per transition (s, a, r, s', d),
action dimensions k, policy pi(.|s) = tanh#N(mu(s), sigma(s)) (TorchRL's ``TanhNormal``), user prior
p(.|s) with ``user_prior_loc`` (the noisy user command, action space) and ``user_prior_scale``, and
the risk of the user's command ``risk`` = r in [0, 1]^k (``wcrl.envs.Risk``):

    KL_k(s)     = log(sigma_k / s_pk) + (s_pk^2 + (m_pk - mu_k)^2) / (2 sigma_k^2) - 1/2      (4.3, corrected)
    D'(s)       = sum_k (1 - r_k) KL_k(s)             (r = 0 with ``risk_discount=False``)  (4.12)
    y           = r + gamma (1 - d) ( min_i Qbar_i(s', a') - alpha D'(s') ),  a' ~ pi(.|s')
    loss_qvalue = mean_batch  sum_i dist(Q_i(s, a), y)
    loss_actor  = mean_batch ( alpha D'(s) - min_i Q_i(s, a~) ),  a~ ~ pi(.|s) reparameterised
    loss_alpha  = mean_batch ( log_alpha (delta - D'(s)) ),       D' detached           (4.7-4.9)

Eq. 4.3 as printed carries a spurious leading -1/2 (not copied); Algorithm 7 line 19 prints the
temperature update with the opposite sign: this follows Eq. 4.9 (docs/thesis_notes.md §5), the dual ascent on
the constraint D' <= delta ("target divergence", ``delta``: Table 4.1 shaky 0.3, laggy 0.5, twitchy
1.2). d loss_alpha / d log_alpha = delta - mean D', so a gradient-descent step *raises* alpha while
the divergence is above delta and lowers it below. As SACLoss does, the dual variable is
parameterised by its log (alpha = exp(log_alpha) stays positive; the step is in log space: the same
sign of change as the step on alpha itself, with a step size proportional to alpha);
``min_alpha``/``max_alpha`` clamp it as in SACLoss. The forward KL keeps the policy from collapsing
(it grows without bound as sigma -> 0), so there is no entropy term; ``target_entropy`` is unused.

The tanh squashing (decision). The policy is a Gaussian in pre-tanh space pushed through tanh (and
the affine map to [low, high] of the action spec when it is not [-1, 1]). The user prior is defined
in the same pre-tanh space: m_p = atanh(clamp(loc01, -prior_clip, prior_clip)) with loc01 the prior
loc mapped from [low, high] to [-1, 1], and s_p = ``user_prior_scale`` read as a pre-tanh std. The
KL divergence is invariant under a bijection applied to both distributions, so
KL(tanh#N(m_p, s_p) || tanh#N(mu, sigma)) = KL(N(m_p, s_p) || N(mu, sigma)) exactly: closed form,
no sampling, no variance (``tests/test_uc_sac.py`` checks it against a Monte-Carlo estimate of the
squashed pair). The clip keeps m_p finite for a command at the bound (atanh(0.99) = 2.65: a prior
mode at 0.99 of full scale). Near 0 tanh is close to the identity, so s_p is then also about the
action-space std the user prior (``wcrl.envs.UserPrior``) means; near the bounds the prior is
narrower in action space, as the policy's own distribution is.

Two implementations with the same math, the same random draws (the noise of s' first, then of s,
as SACLoss) and the same outputs (``tests/test_uc_sac.py`` checks losses and all gradients agree):

- the fast path: FastSACLoss's one-autograd-node kernel (``losses/fast_sac.py``) with the
  regulariser switched from log pi to D' (forward: D' from loc/scale in closed form; backward:
  dD'/dmu = (1 - r)(mu - m_p) / sigma^2 and dD'/dsigma = (1 - r)(1/sigma - (s_p^2 + (m_p - mu)^2) /
  sigma^3) added to the gradients of loc and scale, no log pi / tanh-Jacobian term). It applies
  where FastSACLoss's does (:meth:`fast_path_reason`): plain MLP actor and critic, TD(0), mean
  reduction, 1-D batch, no priority weights or loss masks;
- the reference path (:meth:`reference_forward`): plain autograd with TorchRL's functional modules
  (any TanhNormal actor, any critic, any TorchRL value estimator, priority weights, loss masks,
  reductions), used for everything else, e.g. the shared feature network of Fig. 4.4
  (``algo.model.shared_features``): there the shared trunk is trained by ``loss_actor`` only (see
  :class:`~wcrl.losses.FastSACLoss`).

Outputs: loss_actor, loss_qvalue, loss_alpha, alpha, entropy (-mean log pi(a~|s), logged only), kl
(mean D'(s)); the per-sample ``td_error`` (max_i |Q_i(s, a) - y|) is written into the input as SACLoss
does. Keys (``set_keys``): ``prior_loc`` ("user_prior_loc"), ``prior_scale`` ("user_prior_scale"),
``risk`` ("risk"), read at s and at ("next", ...) for s'; they are in ``in_keys`` (the replay
buffer keeps only those), ``risk`` only with ``risk_discount``. Risk is clipped to [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import TanhNormal
from torchrl.objectives import SACLoss
from torchrl.objectives.utils import distance_loss

from .fast_sac import FastSACLoss

__all__ = ["UserCompliantSACLoss", "gaussian_kl", "prior_preimage"]


def gaussian_kl(m_p: Tensor, s_p: Tensor, m_q: Tensor, s_q: Tensor) -> Tensor:
    """KL(N(m_p, s_p^2) || N(m_q, s_q^2)) per dimension (elementwise; sum over dims for a diagonal Gaussian)."""
    return torch.log(s_q / s_p) + (s_p.pow(2) + (m_p - m_q).pow(2)) / (2 * s_q.pow(2)) - 0.5


def prior_preimage(loc: Tensor, low: Tensor | None, high: Tensor | None, clip: float) -> Tensor:
    """The pre-tanh mean of the user prior: atanh of ``loc`` mapped from [low, high] to [-1, 1] and clipped."""
    if low is not None:
        half = (high - low) / 2
        loc = (loc - (low + half)) / half
    return torch.atanh(loc.clamp(-clip, clip))


def _next(key: NestedKey) -> tuple:
    return ("next", *key) if isinstance(key, tuple) else ("next", key)


class UserCompliantSACLoss(FastSACLoss):
    """User-compliant SAC (see the module docstring).

    Args: those of :class:`~wcrl.losses.FastSACLoss` / TorchRL's ``SACLoss`` (no value network, no
    ``skip_done_states``), plus

        delta: the target divergence of the constraint D' <= delta (Eq. 4.7), default 0.5.
        risk_discount: weigh each dimension's KL by 1 - risk (Eq. 4.12); False: plain KL, and the
            risk key is not read.
        prior_clip: |command| clip (in [-1, 1] units) before atanh, in (0, 1).
    """

    @dataclass
    class _AcceptedKeys(SACLoss._AcceptedKeys):
        """SACLoss's keys plus the user prior's ``prior_loc``, ``prior_scale`` and the ``risk``
        (all read at s and at ("next", key) for s')."""

        prior_loc: NestedKey = "user_prior_loc"
        prior_scale: NestedKey = "user_prior_scale"
        risk: NestedKey = "risk"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    _FALLBACK = "the reference path"

    def __init__(self, actor_network, qvalue_network, value_network=None, *, delta: float = 0.5,
                 risk_discount: bool = True, prior_clip: float = 0.99, **kwargs):
        if value_network is not None:
            raise ValueError("UserCompliantSACLoss is SAC v2: no value network")
        if kwargs.get("skip_done_states"):
            raise ValueError("UserCompliantSACLoss does not support skip_done_states")
        if not 0.0 < float(prior_clip) < 1.0:
            raise ValueError(f"prior_clip must be in (0, 1), got {prior_clip}")
        self.__dict__.update(delta=float(delta), risk_discount=bool(risk_discount), prior_clip=float(prior_clip))
        super().__init__(actor_network, qvalue_network, **kwargs)
        self._set_in_keys()

    # -- keys
    def _prior_keys(self) -> list:
        k = self.tensor_keys
        return [k.prior_loc, k.prior_scale] + ([k.risk] if self.__dict__.get("risk_discount", True) else [])

    def _set_in_keys(self):
        super()._set_in_keys()
        if hasattr(self.tensor_keys, "prior_loc"):
            extra = self._prior_keys()
            self._in_keys = list(dict.fromkeys([*self._in_keys, *extra, *(_next(k) for k in extra)]))

    @property
    def out_keys(self):
        if self._out_keys is None:
            self._out_keys = ["loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy", "kl"]
        return self._out_keys

    @out_keys.setter
    def out_keys(self, values):
        self._out_keys = values

    # -- the prior
    def _read(self, td: TensorDictBase) -> list:
        """[user_prior_loc, user_prior_scale(, risk)] from ``td`` (the batch, or its "next" for s')."""
        out = [td.get(k, None) for k in self._prior_keys()]
        if any(v is None for v in out):
            raise KeyError(f"UserCompliantSACLoss needs {self._prior_keys()} and their ('next', ...) versions in "
                           "the batch (written by wcrl.envs.UserPrior and wcrl.envs.Risk)")
        return out

    def _prior(self, td: TensorDictBase, like: Tensor) -> tuple[Tensor, Tensor, Tensor | None]:
        """(user_prior_loc, user_prior_scale, 1 - risk clipped to [0, 1], or None without the risk discount)
        read from ``td``, shaped like ``like``."""
        loc, scale, *risk = (v if v.shape == like.shape else v.expand_as(like) for v in self._read(td))
        return loc, scale, (risk[0].clamp(0.0, 1.0).neg_().add_(1.0) if risk else None)

    def divergence(self, dist: TanhNormal, td: TensorDictBase) -> Tensor:
        """D'(s) of Eq. 4.12 (shape: the batch) from the user prior (and risk) in ``td`` to the TanhNormal
        policy ``dist`` (for s': pass the batch's "next")."""
        base = dist.root_dist
        mu, sigma = base.loc, base.scale
        loc, s_p, w = self._prior(td, mu)
        trivial = not (bool(dist.non_trivial_min) or bool(dist.non_trivial_max))
        low, high = (None, None) if trivial else (dist.low.to(mu.dtype), dist.high.to(mu.dtype))
        kl = gaussian_kl(prior_preimage(loc, low, high, self.prior_clip), s_p, mu, sigma)
        return (kl if w is None else w * kl).sum(-1)

    # -- reference path (plain autograd)
    def _policy(self, td: TensorDictBase) -> TanhNormal:
        with set_exploration_type(ExplorationType.RANDOM), self.actor_network_params.to_module(
                self.actor_network, preserve_module_state=False):
            dist = self.actor_network.get_dist(td)
        if not isinstance(dist, TanhNormal):
            raise TypeError(f"UserCompliantSACLoss needs a TanhNormal policy, got {type(dist).__name__}")
        return dist

    def _target(self, td: TensorDictBase) -> Tensor:
        """y = r + gamma (1 - d) (min_i Qbar_i(s', a') - alpha D'(s')), through the value estimator."""
        keys = self.tensor_keys
        with torch.no_grad():
            td = td.clone(False)
            nxt = td.get("next").copy()
            dist = self._policy(nxt)
            a_next = dist.rsample()
            div_next = self.divergence(dist, nxt)
            nxt.set(keys.action, a_next)
            q_next = self._vmap_qnetworkN0(nxt, self.target_qvalue_network_params).get(keys.state_action_value)
            next_value = q_next.min(0)[0] - self._alpha * div_next.reshape(q_next.shape[1:])
            td.set(("next", self.value_estimator.tensor_keys.value), next_value)
            return self.value_estimator.value_estimate(td).squeeze(-1)

    def reference_forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The losses in plain autograd (what :meth:`forward` runs when the fast path does not apply)."""
        keys = self.tensor_keys
        weights = self._maybe_get_priority_weight(tensordict)
        alpha = self._alpha
        # critics (the noise of s' is drawn first, as in SACLoss)
        target = self._target(tensordict)
        td_q = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        q = self._vmap_qnetworkN0(td_q, self.qvalue_network_params).get(keys.state_action_value).squeeze(-1)
        loss_q = distance_loss(q, target.expand_as(q), loss_function=self.loss_function).sum(0)
        loss_q = self._reduce_loss(loss_q, tensordict=tensordict, weights=weights)
        td_error = (q - target).abs().max(0)[0].detach()
        # actor: a~ reparameterised, critics detached
        dist = self._policy(tensordict.select(*self.actor_network.in_keys, strict=False))
        a_pi, log_prob = dist.rsample_and_log_prob()
        div = self.divergence(dist, tensordict)
        td_pi = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        td_pi.set(keys.action, a_pi)
        q_pi = self._vmap_qnetworkN0(td_pi, self._cached_detached_qvalue_params).get(keys.state_action_value)
        loss_actor = self._reduce_loss(alpha * div - q_pi.squeeze(-1).min(0)[0], tensordict=tensordict,
                                       weights=weights)
        # temperature: dual ascent on D' <= delta (Eq. 4.9; see the module docstring for the sign)
        loss_alpha = self._reduce_loss(self.log_alpha * (self.delta - div.detach()), tensordict=tensordict,
                                       weights=weights)
        tensordict.set(keys.priority, td_error)
        out = {"loss_actor": loss_actor, "loss_qvalue": loss_q, "loss_alpha": loss_alpha}
        if self.reduction == "none":
            return TensorDict(out, batch_size=tensordict.batch_size)
        out.update(alpha=alpha, entropy=-log_prob.detach().mean(), kl=div.detach().mean())
        return TensorDict(out, batch_size=[])

    # -- dispatch: FastSACLoss.forward runs the fast path (with _fast_prior) or this
    def _fallback_forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.reference_forward(tensordict)

    def _fast_prior(self, tensordict: TensorDictBase, n: int):
        """(m_p, s_p, 1 - r, delta) over the kernel's actor rows [s'; s]."""
        p, shape = self._plan, (n, self._plan.n_act)
        loc, s_p, *risk = (torch.cat([a if a.shape == shape else a.expand(shape),
                                      b if b.shape == shape else b.expand(shape)], 0)
                           for a, b in zip(self._read(tensordict.get("next")), self._read(tensordict)))
        w = risk[0].clamp_(0.0, 1.0).neg_().add_(1.0) if risk else torch.ones_like(s_p)
        low = None if p.low is None else torch.tensor(p.low, dtype=loc.dtype, device=loc.device)
        high = None if p.high is None else torch.tensor(p.high, dtype=loc.dtype, device=loc.device)
        return prior_preimage(loc, low, high, self.prior_clip), s_p, w, self.delta
