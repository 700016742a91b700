"""Issue 20, checkpoints: a loaded config is data, never code; the replay buffer is never unpickled;
every checkpoint is sealed with a SHA-256; every bad checkpoint is one clear CheckpointError."""
from __future__ import annotations

import pickle
import shutil
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from wcrl.checkpoint import (FORMAT, POLICY_KEYS, CheckpointError, clean_temp_files, load_checkpoint, payload_digest,
                             save_checkpoint, seal_file)
from wcrl.safe_config import UnsafeConfigError, check_targets, config_from_text, get_builder

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT / "policies" / "uc_sac_laggy_footprint" / "policy.pt"


def _copy_with_config(src: Path, dst: Path, change) -> Path:
    """``src`` with its stored config changed by ``change(cfg)`` and sealed again (an attacker can
    compute the digest too: the allowlist, not the digest, is what stops code)."""
    ckpt = load_checkpoint(src)
    cfg = OmegaConf.create(ckpt["config"])
    OmegaConf.set_struct(cfg, False)
    change(cfg)
    ckpt["config"] = OmegaConf.to_yaml(cfg)
    save_checkpoint(ckpt, dst)
    return dst


# ------------------------------------------------------------------------------ config is data
@pytest.mark.parametrize("target, kwargs", [
    ("builtins.open", {"file": "{marker}", "mode": "w"}),
    pytest.param("pathlib.Path.touch", {"_args_": ["{marker}"]}, marks=pytest.mark.slow),
    pytest.param("os.makedirs", {"name": "{marker}"}, marks=pytest.mark.slow),
])
def test_env_transforms_in_a_stored_config_cannot_run_code(target, kwargs, tiny_checkpoint, tmp_path):
    from wcrl.evaluate import load_policy

    marker = tmp_path / "created_by_the_checkpoint"
    entry = {"_target_": target, **{k: (v.format(marker=marker) if isinstance(v, str) else [a.format(marker=marker) for a in v])
                                   for k, v in kwargs.items()}}
    bad = _copy_with_config(tiny_checkpoint, tmp_path / "bad.pt", lambda c: c.algo.__setitem__("env_transforms", [entry]))
    with pytest.raises(UnsafeConfigError, match=rf"algo.env_transforms\[0\]._target_: '{target}' is not allowed"):
        load_policy(bad)
    assert not marker.exists()


def test_nested_target_and_loss_target_are_checked(tiny_checkpoint, tmp_path):
    from wcrl.evaluate import load_policy

    marker = tmp_path / "nested"
    bad = _copy_with_config(tiny_checkpoint, tmp_path / "nested.pt", lambda c: c.algo.loss.__setitem__(
        "loss_function", {"_target_": "builtins.open", "file": str(marker), "mode": "w"}))
    with pytest.raises(UnsafeConfigError, match=r"algo.loss.loss_function._target_: 'builtins.open' is not allowed"):
        load_policy(bad)
    assert not marker.exists()
    with pytest.raises(UnsafeConfigError, match="'os.system' is not allowed"):
        check_targets({"user": {"_target_": "os.system", "command": "true"}})


def test_builder_is_a_registered_name_never_an_import(tiny_checkpoint, tmp_path):
    from wcrl.evaluate import load_policy

    had_this = "this" in sys.modules
    bad = _copy_with_config(tiny_checkpoint, tmp_path / "builder.pt", lambda c: c.algo.__setitem__("builder", "this.s"))
    with pytest.raises(UnsafeConfigError, match=r"algo.builder: 'this.s' is not a known builder"):
        load_policy(bad)
    with pytest.raises(UnsafeConfigError, match="is not a known builder"):
        get_builder("os.system")
    assert had_this or "this" not in sys.modules  # the module was never imported
    assert get_builder("wcrl.algos.build_sac").__name__ == "build_sac"


def test_user_model_target_is_checked():
    from wcrl.envs.shared_control import make_user_noise

    with pytest.raises(UnsafeConfigError, match=r"user._target_: 'builtins.print' is not allowed"):
        make_user_noise({"_target_": "builtins.print", "name": "x"}, 0)


def test_stored_config_yaml_limits():
    bomb = "a: &a [x, x, x]\nb: [*a, *a, *a]\n"
    with pytest.raises(UnsafeConfigError, match="anchors"):
        config_from_text(bomb, "ck.pt")
    with pytest.raises(UnsafeConfigError, match="not a mapping|expected YAML text"):
        config_from_text(["a"], "ck.pt")
    with pytest.raises(UnsafeConfigError, match="byte limit"):
        config_from_text("a: " + "x" * (1024 * 1024 + 10), "ck.pt")


# ------------------------------------------------------------------------------ sealed files
def test_flipped_bytes_in_tensor_data_are_detected(tiny_checkpoint, tmp_path):
    """16 flipped bytes in a critic weight (the -0.063 -> 63.6 case) fail the SHA-256 check."""
    ckpt = load_checkpoint(tiny_checkpoint)
    key = next(k for k, v in ckpt["loss"].items() if "qvalue" in k and k.endswith("weight") and v.numel() >= 4)
    raw = ckpt["loss"][key].contiguous().numpy().tobytes()[:16]
    data = bytearray(tiny_checkpoint.read_bytes())
    at = data.find(raw)
    assert at > 0 and data.find(raw, at + 1) < 0, "the weight's bytes are not unique in the file"
    data[at:at + 16] = bytes(b ^ 0x5A for b in raw)
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(bytes(data))
    assert not torch.equal(torch.load(bad, weights_only=True)["loss"][key], ckpt["loss"][key])  # torch alone loads it
    with pytest.raises(CheckpointError, match=r"flipped.pt' is corrupt: the SHA-256 of its payload"):
        load_checkpoint(bad)


def test_missing_key_unknown_format_and_legacy_format(tiny_checkpoint, tmp_path):
    from wcrl.evaluate import load_policy

    ckpt = load_checkpoint(tiny_checkpoint)
    assert ckpt["format"] == FORMAT and ckpt["sha256"] == payload_digest(ckpt)
    no_cfg = {k: v for k, v in ckpt.items() if k != "config"}
    save_checkpoint(no_cfg, tmp_path / "no_config.pt")
    with pytest.raises(CheckpointError, match=r"no_config.pt' has no 'config' entry"):
        load_checkpoint(tmp_path / "no_config.pt", POLICY_KEYS)
    with pytest.raises(CheckpointError, match="has no 'config' entry"):
        load_policy(tmp_path / "no_config.pt")
    torch.save({**ckpt, "format": 99}, tmp_path / "f99.pt")
    with pytest.raises(CheckpointError, match=r"f99.pt' has unknown format version 99"):
        load_checkpoint(tmp_path / "f99.pt")
    legacy = {k: v for k, v in ckpt.items() if k != "sha256"}
    legacy["format"] = 1
    torch.save(legacy, tmp_path / "old.pt")
    with pytest.raises(CheckpointError, match=r"format 1, written before checkpoints carried a SHA-256.*seal"):
        load_checkpoint(tmp_path / "old.pt")
    seal_file(tmp_path / "old.pt")  # the owner vouches for it
    assert load_checkpoint(tmp_path / "old.pt")["format"] == FORMAT
    torch.save({**ckpt, "sha256": "0" * 64}, tmp_path / "unsealed.pt")
    with pytest.raises(CheckpointError, match="is corrupt"):
        seal_file(tmp_path / "unsealed.pt")  # a sealed file that fails its check is never re-sealed


def test_a_directory_is_not_reported_as_missing(tmp_path):
    from wcrl.envs.autonomous_user import resolve_checkpoint_path

    with pytest.raises(CheckpointError, match="is a directory, not a checkpoint file"):
        load_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match="is a directory, not a checkpoint file"):
        resolve_checkpoint_path(tmp_path)


@pytest.mark.slow
def test_shipped_checkpoints_are_sealed_and_their_configs_allowed():
    shipped = sorted(ROOT.glob("policies/*/*.pt"))
    assert shipped
    for p in shipped:
        ckpt = load_checkpoint(p, POLICY_KEYS)
        config_from_text(ckpt["config"], str(p))


@pytest.mark.slow
def test_evaluate_refuses_a_shared_control_model():
    from wcrl.config import compose
    from wcrl.evaluate import evaluate

    cfg = compose("evaluate", [f"checkpoint={SHARED}", "eval.episodes=1"])
    with pytest.raises(ValueError, match=r"shared-control model.*python -m wcrl.evaluate_shared assist="):
        evaluate(cfg, Path("/nonexistent/never/written"))


# ------------------------------------------------------------------------------ resume and buffer
@pytest.fixture(scope="module")
def buffered_run(tmp_path_factory):
    """A tiny run with train.save_buffer=true: last.pt at step 200 and the buffer saved with it."""
    from conftest import compose_tiny

    from wcrl.train import train

    run = tmp_path_factory.mktemp("buffered")
    train(compose_tiny("train.save_buffer=true"), run)
    return run


def _resume(run: Path, *overrides: str):
    from conftest import compose_tiny

    from wcrl.train import Trainer

    return Trainer(compose_tiny("train.save_buffer=true", *overrides), run)


@pytest.mark.slow
def test_buffer_round_trip_without_pickle(buffered_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(buffered_run, run)
    ck = run / "checkpoints"
    last = load_checkpoint(ck / "last.pt")
    assert last["buffer"]["file"] == "buffer_200.pt" and not (ck / "buffer").exists()
    saved = load_checkpoint(ck / "buffer_200.pt")
    assert saved["kind"] == "replay_buffer" and saved["transitions"] == 200
    t = _resume(run)
    try:
        assert len(t.buffer) == 200
        assert "replay buffer: 200 transitions" in capsys.readouterr().out
        got = t.buffer._storage._storage[:200]
        for k, v in saved["data"].items():
            if isinstance(v, torch.Tensor):
                assert torch.equal(got[k], v), k
        assert int(t.buffer._writer._cursor) == saved["cursor"]
    finally:
        t.close()


@pytest.mark.slow
def test_legacy_pickle_buffer_is_never_loaded(buffered_run, tmp_path, capsys):
    """A crafted buffer/prefetch.pkl (TorchRL's pickle) next to last.pt: resuming never unpickles it."""
    run = tmp_path / "run"
    shutil.copytree(buffered_run, run)
    ck = run / "checkpoints"
    marker = tmp_path / "pickle_ran"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))

    (ck / "buffer").mkdir()
    (ck / "buffer" / "prefetch.pkl").write_bytes(pickle.dumps(Evil()))
    last = load_checkpoint(ck / "last.pt")
    last["buffer"] = None  # as a last.pt of an older run: no sealed buffer recorded
    save_checkpoint(last, ck / "last.pt")
    t = _resume(run)
    try:
        assert len(t.buffer) == 0 and not marker.exists()
        out = capsys.readouterr().out
        assert "records no saved replay buffer" in out and "pickle format and is never loaded" in out
    finally:
        t.close()


@pytest.mark.slow
def test_buffer_inconsistent_with_last_pt_is_said_and_orphans_are_removed(buffered_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(buffered_run, run)
    ck = run / "checkpoints"
    # a kill during the next buffer write: its temp file and last.pt's temp file are left behind
    (ck / ".buffer_300.pt.a1b2c3d4.tmp").write_bytes(b"partial")
    (ck / ".last.pt.zz99yy88.tmp").write_bytes(b"partial")
    t = _resume(run)
    t.close()
    out = capsys.readouterr().out
    assert "removed 2 orphan temporary file(s)" in out and not list(ck.glob(".*.tmp"))
    assert "replay buffer: 200 transitions" in out  # last.pt and its buffer are still the consistent pair
    # a buffer that is not the one saved with last.pt (e.g. an older one copied over it)
    buf = load_checkpoint(ck / "buffer_200.pt")
    buf["step"] = 100
    save_checkpoint(buf, ck / "buffer_200.pt")
    t = _resume(run)
    try:
        assert len(t.buffer) == 0
        assert "is not the replay buffer saved with" in capsys.readouterr().out
    finally:
        t.close()
    (ck / "buffer_200.pt").unlink()
    t = _resume(run)
    try:
        assert len(t.buffer) == 0
        assert "buffer_200.pt) is missing: starting with an empty buffer, not consistent" in capsys.readouterr().out
    finally:
        t.close()
    assert clean_temp_files(tmp_path / "nowhere") == []


@pytest.mark.slow
def test_resume_with_other_network_sizes_is_one_checkpoint_error(buffered_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(buffered_run, run)
    with pytest.raises(CheckpointError) as info:
        _resume(run, "algo.model.hidden=[16,16]")
    msg = str(info.value)
    assert "\n" not in msg and "last.pt" in msg and "does not fit this run's networks" in msg and "shape" in msg
