"""Crash-safe, sealed checkpoints: atomic writes, ``weights_only=True`` loads, a SHA-256, clear errors.

A checkpoint is a plain dict of tensors, numbers, strings and nested dicts/lists (state dicts,
optimizer states, counters, RNG states) so it loads with ``torch.load(..., weights_only=True)``:
loading one never runs code. :func:`save_atomic` writes to a temporary file in the same folder,
fsyncs it and renames it over the target, so a ``kill -9`` during a save leaves the previous
checkpoint intact; :func:`clean_temp_files` removes the temporary files such a kill leaves behind.

Format 2 (:data:`FORMAT`) seals the payload: :func:`save_checkpoint` stores ``sha256``, the SHA-256
of a canonical encoding of every other entry (:func:`payload_digest`: keys, types, tensor dtypes,
shapes and bytes), and :func:`load_checkpoint` recomputes it, so flipped bytes in a tensor do not
load silently. Every problem is a :class:`CheckpointError` naming the file and what is wrong:
missing, a directory, unreadable / corrupt, unknown format version, digest mismatch, a missing
entry, shapes that do not fit the run (:func:`load_module_state`). Format 1 files (written before
the digest) are refused; ``python -m wcrl.checkpoint seal FILE`` seals a file you trust.

The replay buffer is saved the same way (:func:`save_buffer` / :func:`load_buffer`: its tensors
in a sealed file, never pickle), and ``last.pt`` records which buffer file belongs to it.
"""
from __future__ import annotations

import hashlib
import os
import random
import re
import shutil
import struct
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import torch

FORMAT = 2
LEGACY_FORMATS = (1,)  # no digest: only ``seal`` reads them
DIGEST_KEY = "sha256"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or does not fit the run."""


# ---------------------------------------------------------------------------------- writing
def _replace_atomic(path: str | Path, write: Callable[[Any], None]) -> None:
    """Write through ``write(binary file)`` into a temp file beside ``path``, fsync, rename over it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_atomic(obj: Any, path: str | Path) -> None:
    """``torch.save`` through a temp file (no digest: use :func:`save_checkpoint` for checkpoints)."""
    _replace_atomic(path, lambda fh: torch.save(obj, fh))


def write_text_atomic(text: str, path: str | Path) -> None:
    """``path.write_text(text)`` such that a kill mid-write leaves the previous file whole."""
    _replace_atomic(path, lambda fh: fh.write(text.encode("utf-8")))


_TEMP_FILE = re.compile(r"^\..+\.[A-Za-z0-9_]{6,}\.tmp$")  # what _replace_atomic's mkstemp names


def clean_temp_files(folder: str | Path) -> list[Path]:
    """Remove what an interrupted save leaves in ``folder``: ``.<name>.<random>.tmp`` files and the
    ``buffer.tmp`` / ``buffer.old`` folders of the old buffer format. Returns what was removed."""
    folder = Path(folder)
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    for p in folder.iterdir():
        try:
            if p.is_file() and not p.is_symlink() and _TEMP_FILE.match(p.name):
                p.unlink()
                removed.append(p)
            elif p.is_dir() and not p.is_symlink() and p.name in ("buffer.tmp", "buffer.old"):
                shutil.rmtree(p)
                removed.append(p)
        except FileNotFoundError:
            pass
    return removed


# ---------------------------------------------------------------------------------- the digest
def _feed(h, obj: Any, depth: int = 0) -> None:
    if depth > 100:
        raise CheckpointError("nested deeper than 100 levels")
    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"B1" if obj else b"B0")
    elif isinstance(obj, int):
        s = str(obj).encode()
        h.update(b"I%d:" % len(s) + s)
    elif isinstance(obj, float):
        h.update(b"F" + struct.pack("<d", obj))
    elif isinstance(obj, str):
        b = obj.encode("utf-8", "surrogatepass")
        h.update(b"S%d:" % len(b) + b)
    elif isinstance(obj, (bytes, bytearray)):
        h.update(b"Y%d:" % len(obj) + bytes(obj))
    elif isinstance(obj, torch.Tensor):
        if obj.layout != torch.strided:
            raise CheckpointError(f"cannot seal a {obj.layout} tensor")
        t = obj.detach().cpu().contiguous().reshape(-1)
        head = f"T{t.dtype}:{tuple(obj.shape)}:".encode()
        h.update(head)
        if t.numel():
            h.update(t.view(torch.uint8).numpy().tobytes() if t.dtype != torch.uint8 else t.numpy().tobytes())
    elif isinstance(obj, torch.dtype):
        h.update(f"d{obj}".encode())
    elif isinstance(obj, torch.device):
        h.update(f"v{obj}".encode())
    elif isinstance(obj, Mapping):
        keys = sorted(obj, key=lambda k: (type(k).__name__, repr(k)))
        h.update(b"D%d:" % len(keys))
        for k in keys:
            _feed(h, k, depth + 1)
            _feed(h, obj[k], depth + 1)
    elif isinstance(obj, (list, tuple)):  # torch.Size is a tuple
        h.update(b"L%d:" % len(obj))
        for v in obj:
            _feed(h, v, depth + 1)
    else:
        raise CheckpointError(f"cannot seal an entry of type {type(obj).__name__}")


def payload_digest(payload: Mapping) -> str:
    """SHA-256 (hex) of a canonical encoding of ``payload`` without its ``sha256`` entry."""
    h = hashlib.sha256(b"wcrl-checkpoint-v2\n")
    _feed(h, {k: v for k, v in payload.items() if k != DIGEST_KEY})
    return h.hexdigest()


def seal(payload: Mapping) -> dict:
    """``payload`` as a format-2 checkpoint: ``format`` set, ``sha256`` added."""
    out = {k: v for k, v in payload.items() if k != DIGEST_KEY}
    out["format"] = FORMAT
    out[DIGEST_KEY] = payload_digest(out)
    return out


def save_checkpoint(payload: Mapping, path: str | Path) -> str:
    """Seal ``payload`` and save it atomically; returns its digest."""
    sealed = seal(payload)
    save_atomic(sealed, path)
    return sealed[DIGEST_KEY]


# ---------------------------------------------------------------------------------- reading
def _read(path: Path, what: str) -> dict:
    if path.is_dir():
        raise CheckpointError(f"{what} {str(path)!r} is a directory, not a checkpoint file")
    if not path.exists():
        raise CheckpointError(f"{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise CheckpointError(f"{what} {str(path)!r} is not a regular file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated, corrupt, not a torch file, or a pickle that wants code
        msg = " ".join(str(exc).split())[:300]
        raise CheckpointError(f"{what} {str(path)!r} is corrupt or not a wcrl checkpoint: {msg}") from None
    if not isinstance(ckpt, dict):
        raise CheckpointError(f"{what} {str(path)!r} is not a wcrl checkpoint (a {type(ckpt).__name__}, not a dict)")
    if "format" not in ckpt:
        raise CheckpointError(f"{what} {str(path)!r} is not a wcrl checkpoint (no 'format' entry)")
    return ckpt


def load_checkpoint(path: str | Path, required: Iterable[str] = (), what: str = "checkpoint") -> dict:
    """The sealed checkpoint at ``path``, its digest checked and the ``required`` entries present."""
    path = Path(path)
    ckpt = _read(path, what)
    fmt = ckpt["format"]
    if isinstance(fmt, bool) or not isinstance(fmt, int):
        raise CheckpointError(f"{what} {str(path)!r} has unknown format version {fmt!r}; this wcrl reads format {FORMAT}")
    if fmt in LEGACY_FORMATS:
        raise CheckpointError(f"{what} {str(path)!r} is format {fmt}, written before checkpoints carried a SHA-256: "
                              f"if you trust it, seal it with `python -m wcrl.checkpoint seal {path}`")
    if fmt != FORMAT:
        raise CheckpointError(f"{what} {str(path)!r} has unknown format version {fmt!r}; this wcrl reads format {FORMAT}")
    stored = ckpt.get(DIGEST_KEY)
    if not isinstance(stored, str):
        raise CheckpointError(f"{what} {str(path)!r} has no SHA-256 entry ({DIGEST_KEY!r}): corrupt or not sealed")
    try:
        actual = payload_digest(ckpt)
    except CheckpointError as exc:
        raise CheckpointError(f"{what} {str(path)!r} is corrupt: {exc}") from None
    if actual != stored:
        raise CheckpointError(f"{what} {str(path)!r} is corrupt: the SHA-256 of its payload is {actual[:16]}..., "
                              f"the file records {stored[:16]}...")
    require(ckpt, path, required, what)
    return ckpt


def require(ckpt: Mapping, path: str | Path, keys: Iterable[str], what: str = "checkpoint") -> None:
    """:class:`CheckpointError` naming the first of ``keys`` missing from ``ckpt``."""
    missing = [k for k in keys if k not in ckpt]
    if missing:
        raise CheckpointError(f"{what} {str(path)!r} has no {missing[0]!r} entry" + (f" (nor {missing[1:]})" if missing[1:] else ""))


POLICY_KEYS = ("config", "loss", "algo")  # what rebuilds a policy (wcrl.evaluate.load_policy)


def load_module_state(module: torch.nn.Module, saved: Any, path: str | Path, what: str = "loss") -> None:
    """``module.load_state_dict(saved)``, after checking names and shapes: a :class:`CheckpointError`
    naming the file and the first entry that does not fit (e.g. other ``algo.model.hidden`` sizes)."""
    if not isinstance(saved, Mapping):
        raise CheckpointError(f"checkpoint {str(path)!r}: {what!r} is a {type(saved).__name__}, not a state dict")
    own = module.state_dict()
    missing = [k for k in own if k not in saved]
    extra = [k for k in saved if k not in own]
    if missing or extra:
        raise CheckpointError(f"checkpoint {str(path)!r} does not fit this run's networks: "
                              + (f"missing {missing[:3]}{' ...' if len(missing) > 3 else ''}" if missing else "")
                              + ("; " if missing and extra else "")
                              + (f"unexpected {extra[:3]}{' ...' if len(extra) > 3 else ''}" if extra else "")
                              + " (model config changed?)")
    for k, v in own.items():
        s = saved[k]
        if isinstance(v, torch.Tensor):
            if not isinstance(s, torch.Tensor):
                raise CheckpointError(f"checkpoint {str(path)!r}: {what} entry {k!r} is a {type(s).__name__}, not a tensor")
            if tuple(s.shape) != tuple(v.shape):
                raise CheckpointError(f"checkpoint {str(path)!r} does not fit this run's networks: {k} has shape "
                                      f"{tuple(s.shape)} in the checkpoint, {tuple(v.shape)} here (model config changed? "
                                      "e.g. algo.model.hidden)")
    try:
        module.load_state_dict(saved)
    except Exception as exc:  # noqa: BLE001
        msg = " ".join(str(exc).split())[:300]
        raise CheckpointError(f"checkpoint {str(path)!r} does not fit this run's networks: {msg}") from None


# ---------------------------------------------------------------------------------- replay buffer
BUFFER_PREFIX = "buffer_"


def save_buffer(buffer, folder: str | Path, step: int) -> dict:
    """Save a ``ReplayBuffer`` on a ``LazyTensorStorage`` (round-robin writer) as a sealed tensor file
    ``<folder>/buffer_<step>.pt``; returns the reference that ``last.pt`` records (file, digest, size)."""
    storage, writer = buffer._storage, buffer._writer
    n = len(storage)
    data = storage._storage[:n].clone() if n else None
    payload = {
        "kind": "replay_buffer", "step": int(step), "transitions": int(n), "capacity": int(storage.max_size),
        "cursor": int(writer._cursor), "write_count": int(getattr(writer, "_write_count", n) or 0),
        "data": data.to_dict() if data is not None else {},
    }
    name = f"{BUFFER_PREFIX}{int(step)}.pt"
    digest = save_checkpoint(payload, Path(folder) / name)
    return {"file": name, "sha256": digest, "transitions": int(n), "step": int(step)}


def remove_stale_buffers(folder: str | Path, keep: str | None) -> None:
    """Remove the buffer files of ``folder`` other than ``keep`` and the old TorchRL ``buffer/`` folder."""
    folder = Path(folder)
    for p in folder.glob(f"{BUFFER_PREFIX}*.pt"):
        if p.name != keep:
            p.unlink(missing_ok=True)
    legacy = folder / "buffer"
    if legacy.is_dir() and not legacy.is_symlink():
        shutil.rmtree(legacy, ignore_errors=True)


def load_buffer(buffer, ckpt: Mapping, ckpt_path: str | Path) -> str:
    """Fill ``buffer`` with the replay buffer saved with ``ckpt`` (read from ``ckpt_path``), if it is there
    and is the one ``ckpt`` records. Returns one line saying what happened (loaded, or why not); a
    corrupt buffer file raises :class:`CheckpointError`."""
    from tensordict import TensorDict

    folder = Path(ckpt_path).parent
    ref = ckpt.get("buffer")
    legacy = folder / "buffer"
    if not isinstance(ref, Mapping) or not isinstance(ref.get("file"), str):
        note = (f"; {legacy} is in TorchRL's pickle format and is never loaded (it could run code)"
                if legacy.exists() else "")
        return f"{ckpt_path} records no saved replay buffer: starting with an empty buffer{note}"
    name = ref["file"]
    if "/" in name or "\\" in name or not name.startswith(BUFFER_PREFIX) or not name.endswith(".pt"):
        raise CheckpointError(f"checkpoint {str(ckpt_path)!r}: bad replay-buffer file name {name!r}")
    path = folder / name
    if not path.exists():
        return (f"the replay buffer saved with {ckpt_path} ({name}) is missing: starting with an empty buffer, "
                "not consistent with the checkpoint")
    saved = load_checkpoint(path, ("kind", "transitions", "capacity", "cursor", "data"), what="replay buffer")
    if saved.get(DIGEST_KEY) != ref.get("sha256"):
        return (f"{path} is not the replay buffer saved with {ckpt_path} (its SHA-256 differs): starting with an "
                "empty buffer, not consistent with the checkpoint")
    if saved["kind"] != "replay_buffer":
        raise CheckpointError(f"replay buffer {str(path)!r} is a {saved['kind']!r} file")
    n, cap = int(saved["transitions"]), int(buffer._storage.max_size)
    if n > cap:
        raise CheckpointError(f"replay buffer {str(path)!r} holds {n} transitions, more than train.buffer_size={cap}")
    if n:
        try:
            data = TensorDict(saved["data"], batch_size=[n])
        except Exception as exc:  # noqa: BLE001
            raise CheckpointError(f"replay buffer {str(path)!r} is malformed: {' '.join(str(exc).split())[:200]}") from None
        buffer.extend(data)
        if cap == int(saved["capacity"]):
            buffer._writer.load_state_dict({"_cursor": int(saved["cursor"]) % cap, "_write_count": int(saved.get("write_count", n))})
    return f"replay buffer: {n} transitions from {path}"


# ---------------------------------------------------------------------------------- misc
def replace_dir_atomic(src: Path, dst: Path) -> None:
    """Move a freshly written folder over ``dst`` (the old one is removed only afterwards)."""
    old = dst.with_name(dst.name + ".old")
    if old.exists():
        shutil.rmtree(old)
    if dst.exists():
        os.replace(dst, old)
    os.replace(src, dst)
    if old.exists():
        shutil.rmtree(old)


def rng_state() -> dict:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state()[1].tolist(),
        "numpy_pos": int(np.random.get_state()[2]),
        "python": repr(random.getstate()),
    }


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(("MT19937", np.asarray(state["numpy"], dtype=np.uint32), state["numpy_pos"], 0, 0.0))
    import ast

    version, internal, gauss = ast.literal_eval(state["python"])
    random.setstate((version, tuple(internal), gauss))


def seal_file(path: str | Path) -> str:
    """Seal a format-1 checkpoint in place (a format-2 one is only verified); returns its digest. Only for
    files you trust: sealing records their current content as the good one."""
    path = Path(path)
    ckpt = _read(path, "checkpoint")
    fmt = ckpt["format"]
    if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt not in (*LEGACY_FORMATS, FORMAT):
        raise CheckpointError(f"checkpoint {str(path)!r} has unknown format version {fmt!r}")
    if fmt == FORMAT:  # already sealed: verified, never re-sealed (that would bless a corrupt file)
        return load_checkpoint(path)[DIGEST_KEY]
    return save_checkpoint(ckpt, path)


def main(argv: list[str] | None = None) -> int:
    """``python -m wcrl.checkpoint verify FILE...`` / ``seal FILE...``."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m wcrl.checkpoint", description="verify or seal wcrl checkpoints")
    ap.add_argument("command", choices=["verify", "seal"])
    ap.add_argument("files", nargs="+")
    args = ap.parse_args(argv)
    rc = 0
    for f in args.files:
        try:
            if args.command == "seal":
                print(f"sealed {f}: sha256 {seal_file(f)}")
            else:
                print(f"ok {f}: sha256 {load_checkpoint(f)[DIGEST_KEY]}")
        except CheckpointError as exc:
            print(f"error: {exc}")
            rc = 2
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
