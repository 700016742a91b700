"""Export a trained policy for the onboard computer (Sec. 4.6: the policy ran on a Jetson).

:func:`deterministic_actor_module` turns a checkpoint into a plain ``torch.nn.Module`` (no
TensorDict, no TorchRL distribution) mapping an observation tensor ``[B, n]`` (the normalised
observation in [0, 1] that :class:`wcrl.envs.transforms.ObservationAssembler` writes) to the
deterministic action ``[B, 2]`` in the env's normalised units (``v / v_max``, ``w / w_max``):

* SAC: the Gaussian mean of the actor MLP through TorchRL's ``TanhNormal`` deterministic sample,
  i.e. ``tanh`` (clamped to ``1 - finfo.resolution`` like TorchRL's safe tanh), then the affine
  map to the action bounds when they are not [-1, 1]: what the ``ProbabilisticActor`` returns
  under ``ExplorationType.DETERMINISTIC``.
* DQN: the dueling Q-network, ``argmax`` (first of tied maxima, as
  :meth:`wcrl.envs.DiscreteActions.index`), mapped to (v, w) through the ``DiscreteActions`` grid.

:func:`export_torchscript` and :func:`export_onnx` write the module (ONNX: opset 17, dynamic batch
axis) and, next to it, ``<stem>_io.json`` (or an explicit ``io_path``) with the observation layout
(the checkpoint's ``sensors.observation`` entries, or ``task.observation`` for a shared-control model, resolved, with the size of each piece) and the
action scaling (the robot's max speeds), so a robot node assembles the same values and scales the
output the same way. :class:`OnnxPolicy` runs an exported file with onnxruntime (CPU, 1 thread);
:func:`latency` times a callable at batch 1.
"""
from __future__ import annotations

import copy
import json
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from omegaconf import OmegaConf
from torch import nn

ONNX_OPSET = 17
_ACTIVATION_TYPES = (nn.ReLU, nn.Tanh, nn.ELU, nn.SiLU)


def _plain_mlp(mlp: nn.Module) -> nn.Sequential:
    """A copy of a TorchRL ``MLP`` (an ``nn.Sequential`` of Linear / activation layers) as a plain
    ``nn.Sequential`` (TorchRL's ``forward(*inputs)`` does not script)."""
    layers = []
    for m in mlp.children():
        if not isinstance(m, (nn.Linear, *_ACTIVATION_TYPES)):
            raise TypeError(f"cannot export MLP layer {type(m).__name__} (only Linear and activations)")
        layers.append(copy.deepcopy(m))
    return nn.Sequential(*layers)


class SACDeterministicActor(nn.Module):
    """tanh-squashed Gaussian mean of the SAC actor, scaled to the action bounds."""

    def __init__(self, mlp: nn.Module, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        self.mlp = _plain_mlp(mlp)
        low = torch.as_tensor(low, dtype=torch.float32).reshape(-1)
        high = torch.as_tensor(high, dtype=torch.float32).reshape(-1)
        self.n_act = int(low.numel())
        self.register_buffer("loc", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)
        # TorchRL skips the affine map for [-1, 1] bounds (x * 1 + 0 is exact anyway)
        self.affine = bool((high != 1.0).any() or (low != -1.0).any())
        self.lim = 1.0 - float(torch.finfo(torch.float32).resolution)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        out = self.mlp(observation)
        mean = out[..., : self.n_act]  # NormalParamExtractor: chunk(2) -> (loc, scale)
        a = torch.tanh(mean).clamp(-self.lim, self.lim)
        if self.affine:
            a = self.loc + self.half_range * a
        return a


class DQNDeterministicActor(nn.Module):
    """Greedy action of the dueling Q-network mapped to (v, w) by the ``DiscreteActions`` grid."""

    def __init__(self, net: nn.Module, table: torch.Tensor):
        super().__init__()
        self.features = _plain_mlp(net.features)
        self.advantage = _plain_mlp(net.advantage)
        self.value = _plain_mlp(net.value)
        self.register_buffer("table", table.detach().clone().to(torch.float32))

    def q_values(self, observation: torch.Tensor) -> torch.Tensor:
        x = self.features(observation)
        adv = self.advantage(x)
        return self.value(x) + adv - adv.mean(dim=-1, keepdim=True)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        idx = torch.argmax(self.q_values(observation), dim=-1)
        return self.table[idx]


def _find_transform(env, cls):
    from torchrl.envs.transforms import Compose

    stack = [env.transform]
    while stack:
        t = stack.pop(0)
        if isinstance(t, cls):
            return t
        if isinstance(t, Compose):
            stack.extend(list(t.transforms))
    return None


def actor_module_from_policy(policy: nn.Module, env, algo: str) -> nn.Module:
    """The plain module for a TorchRL eval policy built by :mod:`wcrl.algos` (and its env)."""
    if algo in ("sac", "sac_torchrl", "uc_sac", "sac_agreeability"):  # every tanh-Gaussian actor of wcrl.algos.build_sac
        td_module = policy.module[0]  # ProbabilisticActor: [TensorDictModule(actor_net), ProbabilisticTensorDictModule]
        actor_net = td_module.module
        spec = env.full_action_spec_unbatched["action"]
        mod = SACDeterministicActor(actor_net[0], spec.space.low, spec.space.high)
    elif algo == "dqn":
        from wcrl.envs.discrete import DiscreteActions

        net = policy.module[0].module  # QValueActor: [TensorDictModule(net), QValueModule]
        disc = _find_transform(env, DiscreteActions)
        if disc is None:
            raise TypeError("DQN policy without a DiscreteActions transform in its env")
        mod = DQNDeterministicActor(net, disc.table)
    else:
        raise ValueError(f"cannot export algo {algo!r} (sac or dqn)")
    return mod.eval()


def io_spec(env, cfg) -> dict:
    """Observation layout and action scaling of a policy (what ``<stem>_io.json`` holds)."""
    from wcrl.envs.transforms import ObservationAssembler

    shared = OmegaConf.select(cfg, "task.reward.mode") == "shared_control"  # the 17-value observation of Sec. 4.4
    entries = OmegaConf.to_container(cfg.task.observation if shared else cfg.sensors.observation, resolve=True)
    asm = _find_transform(env, ObservationAssembler)
    sizes = list(asm._sizes) if asm is not None and asm._sizes is not None else [None] * len(entries)
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    layout, start = [], 0
    for e, n in zip(entries, sizes):
        n = int(n) if n is not None else None
        item = {"key": e["key"], "index": e.get("index"), "size": n, "start": start,
                "low": e["low"], "high": e["high"]}
        layout.append(item)
        start += n or 0
    robot = cfg.robot
    out = {
        "algo": str(cfg.algo.name),
        "observation": {
            "key": "observation", "dtype": "float32", "shape": ["batch", obs_dim], "size": obs_dim,
            "history": int(OmegaConf.select(cfg, "sensors.history", default=1) or 1),
            "normalisation": "obs[i] = clip((x[i] - low[i]) / (high[i] - low[i]), 0, 1), pieces concatenated in order",
            "entries": layout,
        },
        "action": {
            "key": "action", "dtype": "float32", "shape": ["batch", 2], "names": ["v", "w"],
            "range": [-1.0, 1.0],
            "scaling": "v [m/s] = action[0] * max_linear_speed; w [rad/s] = action[1] * max_angular_speed",
            "max_linear_speed": float(robot.max_linear_speed),
            "max_angular_speed": float(robot.max_angular_speed),
        },
        "control_period_s": float(env.base_env.sim.physics.control_period),
    }
    return out


def load_for_export(checkpoint: str | Path):
    """(module, env, policy, cfg): the plain module and the TorchRL pieces it was made from.
    Raises :class:`wcrl.checkpoint.CheckpointError` for a missing or corrupt checkpoint."""
    from .evaluate import load_policy

    env, policy, cfg = load_policy(checkpoint)
    return actor_module_from_policy(policy, env, str(cfg.algo.name)), env, policy, cfg


def deterministic_actor_module(checkpoint: str | Path) -> nn.Module:
    """Plain module: observation [B, n] -> deterministic action [B, 2] (normalised units)."""
    mod, env, _, _ = load_for_export(checkpoint)
    env.close()
    return mod


def write_io(env, cfg, path: Path, io_path: str | Path | None = None) -> Path:
    """Write :func:`io_spec` to ``io_path`` (default: ``<stem>_io.json`` next to ``path``)."""
    io_path = Path(io_path) if io_path is not None else path.with_name(path.stem + "_io.json")
    io_path.write_text(json.dumps(io_spec(env, cfg), indent=2))
    return io_path


def save_torchscript(mod: nn.Module, path: str | Path) -> Path:
    """Script a plain actor module and save it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.script(mod).save(str(path))
    return path


def save_onnx(mod: nn.Module, obs_dim: int, path: str | Path, opset: int = ONNX_OPSET) -> Path:
    """Export a plain actor module to ONNX (input ``observation`` [batch, obs_dim], output
    ``action`` [batch, 2], dynamic batch axis) with the classic TorchScript-based exporter."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(mod, (torch.full((1, int(obs_dim)), 0.5),), str(path), input_names=["observation"],
                          output_names=["action"], dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
                          opset_version=int(opset), dynamo=False)
    return path


def _obs_dim(env) -> int:
    return int(env.observation_spec["observation"].shape[-1])


def export_torchscript(checkpoint: str | Path, path: str | Path, io_path: str | Path | None = None) -> Path:
    """``policy.ts`` (TorchScript) and its io JSON from a checkpoint."""
    mod, env, _, cfg = load_for_export(checkpoint)
    try:
        path = save_torchscript(mod, path)
        write_io(env, cfg, path, io_path)
    finally:
        env.close()
    return path


def export_onnx(checkpoint: str | Path, path: str | Path, io_path: str | Path | None = None, opset: int = ONNX_OPSET) -> Path:
    """``policy.onnx`` (opset >= 17, dynamic batch) and its io JSON from a checkpoint."""
    mod, env, _, cfg = load_for_export(checkpoint)
    try:
        path = save_onnx(mod, _obs_dim(env), path, opset)
        write_io(env, cfg, path, io_path)
    finally:
        env.close()
    return path


class OnnxPolicy:
    """An exported ONNX policy on onnxruntime (CPUExecutionProvider, 1 thread): ``policy(obs)``
    takes a numpy array or tensor [B, n] (or [n]) and returns the action as numpy float32."""

    def __init__(self, path: str | Path, threads: int = 1):
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = int(threads)
        self.session = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name
        self.output_name = self.session.get_outputs()[0].name

    def __call__(self, obs) -> np.ndarray:
        if isinstance(obs, torch.Tensor):
            obs = obs.detach().cpu().numpy()
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        out = self.session.run([self.output_name], {self.input_name: obs})[0]
        return out[0] if single else out


def latency(fn: Callable, obs, samples: int = 1000, warmup: int = 20) -> dict[str, float]:
    """p50 / p99 wall time in ms of ``fn(obs)`` (call it with a batch-1 observation)."""
    times = []
    with torch.no_grad():
        for i in range(int(samples) + int(warmup)):
            t0 = time.perf_counter()
            fn(obs)
            if i >= warmup:
                times.append(time.perf_counter() - t0)
    p50, p99 = np.percentile(times, [50, 99])
    return {"p50_ms": 1e3 * float(p50), "p99_ms": 1e3 * float(p99)}
