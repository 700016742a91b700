"""Crash-safe checkpoints: atomic writes, ``weights_only=True`` loads, clear errors.

A checkpoint is a plain dict of tensors, numbers, strings and nested dicts/lists (state dicts,
optimizer states, counters, RNG states) so it loads with ``torch.load(..., weights_only=True)``.
:func:`save_atomic` writes to a temporary file in the same folder, fsyncs it and renames it over
the target, so a ``kill -9`` during a save leaves the previous checkpoint intact.
"""
from __future__ import annotations

import os
import random
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or does not fit the run."""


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
    _replace_atomic(path, lambda fh: torch.save(obj, fh))


def write_text_atomic(text: str, path: str | Path) -> None:
    """``path.write_text(text)`` such that a kill mid-write leaves the previous file whole."""
    _replace_atomic(path, lambda fh: fh.write(text.encode("utf-8")))


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated, corrupt, or not a torch file
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupt or not a wcrl checkpoint: {exc}") from exc
    if not isinstance(ckpt, dict) or "format" not in ckpt:
        raise CheckpointError(f"checkpoint {str(path)!r} is not a wcrl checkpoint (no 'format' entry)")
    return ckpt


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
