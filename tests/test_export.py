"""Policy export for the onboard computer (Sec. 4.6): TorchScript and ONNX reproduce the TorchRL policy."""
from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from wcrl.checkpoint import CheckpointError

# onnx and onnxruntime (the ``test`` extra) are found, not imported, at collection: importing them costs the
# quick subset (pytest -m "not slow") more than its one test here
_MISSING = [m for m in ("onnxruntime", "onnx") if importlib.util.find_spec(m) is None]
pytestmark = pytest.mark.skipif(bool(_MISSING), reason=f"could not import {', '.join(_MISSING)} (the test extra)")

STEPS = 50


@pytest.fixture(scope="module", params=["sac", "dqn"])
def exported(request, tmp_path_factory, tiny_run):
    """The session's tiny training run of the algo, its exports and a 50-step deterministic rollout of
    the TorchRL policy."""
    from wcrl.envs.discrete import DiscreteActions
    from wcrl.export import _find_transform, export_onnx, export_torchscript, load_for_export

    algo = request.param
    ckpt = tiny_run(algo) / "checkpoints" / "best.pt"
    out = tmp_path_factory.mktemp(f"export_{algo}")
    ts_path = export_torchscript(ckpt, out / "policy.ts")
    onnx_path = export_onnx(ckpt, out / "policy.onnx")
    mod, env, policy, cfg = load_for_export(ckpt)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = env.rollout(STEPS, policy, break_when_any_done=False)
    obs, act = td["observation"], td["action"]
    if algo == "dqn":  # the rollout keeps the one-hot action; the env drives the grid's (v, w)
        act = _find_transform(env, DiscreteActions).to_continuous(act)
    env.close()
    return {"algo": algo, "ckpt": ckpt, "ts": ts_path, "onnx": onnx_path, "module": mod, "obs": obs, "act": act}


def _check(algo, out, ref):
    out = torch.as_tensor(out)
    assert out.shape == ref.shape and out.dtype == torch.float32
    if algo == "dqn":
        assert torch.equal(out, ref)
    else:
        torch.testing.assert_close(out, ref, atol=1e-5, rtol=0)


@pytest.mark.slow
def test_plain_module_matches_torchrl_policy(exported):
    obs, act = exported["obs"], exported["act"]
    assert obs.shape == (STEPS, 16) and act.shape == (STEPS, 2)
    mod = exported["module"]
    assert not any(type(m).__module__.startswith(("torchrl", "tensordict")) for m in mod.modules())
    with torch.no_grad():
        rows = torch.cat([mod(obs[i:i + 1]) for i in range(STEPS)])  # batch 1, as the rollout ran
    assert torch.equal(rows, act)  # bit-exact at the rollout's batch shape
    _check(exported["algo"], mod(obs), act)  # batched


@pytest.mark.slow
def test_torchscript_matches(exported):
    ts = torch.jit.load(str(exported["ts"]))
    obs, act = exported["obs"], exported["act"]
    with torch.no_grad():
        for i in range(STEPS):
            _check(exported["algo"], ts(obs[i:i + 1]), act[i:i + 1])
        _check(exported["algo"], ts(obs), act)  # batch > 1


@pytest.mark.slow
def test_onnx_matches(exported):
    import onnx

    from wcrl.export import OnnxPolicy

    model = onnx.load(str(exported["onnx"]))
    onnx.checker.check_model(model)
    assert max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")) >= 17
    pol = OnnxPolicy(exported["onnx"])
    obs, act = exported["obs"], exported["act"]
    for i in range(STEPS):
        _check(exported["algo"], pol(obs[i:i + 1].numpy()), act[i:i + 1])
    _check(exported["algo"], pol(obs.numpy()), act)  # batch > 1 (dynamic axis)
    _check(exported["algo"], pol(obs[:7]), act[:7])
    assert pol(obs[0]).shape == (2,)


@pytest.mark.slow
def test_io_json(exported):
    io = json.loads(exported["onnx"].with_name("policy_io.json").read_text())
    assert io == json.loads(exported["ts"].with_name("policy_io.json").read_text())
    entries = io["observation"]["entries"]
    assert [e["key"] for e in entries] == ["sonar", "velocity", "goal", "imu"]
    assert sum(e["size"] for e in entries) == io["observation"]["size"] == 16
    assert [e["start"] for e in entries] == [0, 11, 13, 15]
    assert entries[1]["high"] == pytest.approx([0.67, 1.3])  # resolved interpolations
    assert io["action"]["max_linear_speed"] == pytest.approx(0.67)
    assert io["action"]["max_angular_speed"] == pytest.approx(1.3)
    assert io["algo"] == exported["algo"]


@pytest.mark.slow
def test_latency(exported):
    from wcrl.export import OnnxPolicy, latency

    pol = OnnxPolicy(exported["onnx"])
    lat = latency(pol, exported["obs"][:1].numpy(), samples=50)
    assert lat["p99_ms"] >= lat["p50_ms"] > 0


def test_corrupt_checkpoint_raises(tmp_path):
    from wcrl.export import deterministic_actor_module, export_onnx

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError):
        deterministic_actor_module(bad)
    with pytest.raises(CheckpointError):
        export_onnx(bad, tmp_path / "p.onnx")
    with pytest.raises(CheckpointError):
        deterministic_actor_module(tmp_path / "missing.pt")


@pytest.mark.slow
def test_export_script(exported, tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("export_policy", Path(__file__).resolve().parents[1] / "scripts" / "export_policy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.main(["--checkpoint", str(exported["ckpt"]), "--out", str(tmp_path), "--samples", "30", "--check-steps", "10"])
    assert len(rows) == 3
    for name in ("policy.ts", "policy.onnx", "policy_io.json", "latency.md"):
        assert (tmp_path / name).is_file()
    assert "| runtime | p50 [ms] | p99 [ms] |" in capsys.readouterr().out
