"""Build a config dataclass from a mapping, naming any unknown key (bad config -> clear error)."""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


def dataclass_from_mapping(cls: type[T], cfg: Mapping[str, Any] | None, what: str) -> T:
    """``cls(**cfg)``, raising ``ValueError("unknown <what> option(s) [...]; known: [...]")``."""
    cfg = dict(cfg or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ValueError(f"unknown {what} option(s) {unknown}; known: {sorted(known)}")
    return cls(**cfg)
