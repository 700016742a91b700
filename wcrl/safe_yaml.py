"""Reading YAML that someone else wrote (world files, the config stored in a checkpoint) safely.

``yaml.safe_load`` runs no code, but it still hangs or overflows on hostile input: an alias
("billion laughs") bomb expands exponentially when the value is turned into a string, megabytes
of valid YAML take minutes in the pure-Python parser, deep nesting overflows Python's recursion
limit later, and a duplicate key silently replaces the first one. :func:`check_yaml_text` scans
the event stream (libyaml's parser, no node graph is built) and refuses, with one line:

* anchors and aliases (``&a`` / ``*a``): never needed by the project's files;
* nesting deeper than ``max_depth`` and more than ``max_nodes`` nodes;
* text longer than ``max_bytes`` (checked by the readers below, before parsing).

:func:`safe_load` adds a duplicate-key check; :func:`read_regular_file` reads a regular file only
(no directory, FIFO, device such as ``/dev/urandom``), at most ``max_bytes``, as UTF-8.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 256 * 1024  # the shipped world files are < 8 KB, a stored training config < 20 KB
MAX_DEPTH = 32
MAX_NODES = 200_000

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YAMLInputError(ValueError):
    """YAML text (or the file holding it) that is refused before it is parsed."""


def read_regular_file(path: str | os.PathLike, max_bytes: int = MAX_BYTES, what: str = "file") -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``max_bytes``); one-line errors."""
    p = Path(path)
    try:
        st = os.stat(p)  # follows symlinks: a link to /dev/urandom is a device
    except FileNotFoundError:
        raise YAMLInputError(f"{what} {str(p)!r} does not exist") from None
    except OSError as exc:
        raise YAMLInputError(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise YAMLInputError(f"{what} {str(p)!r} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise YAMLInputError(f"{what} {str(p)!r} is not a regular file (a FIFO, socket or device)")
    if st.st_size > max_bytes:
        raise YAMLInputError(f"{what} {str(p)!r} is {st.st_size} bytes, more than the {max_bytes}-byte limit")
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # swapped after the stat
                raise YAMLInputError(f"{what} {str(p)!r} is not a regular file")
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise YAMLInputError(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    return decode_text(data, str(p), max_bytes, what)


def decode_text(data: bytes, source: str, max_bytes: int = MAX_BYTES, what: str = "file") -> str:
    if len(data) > max_bytes:
        raise YAMLInputError(f"{what} {source!r} is larger than the {max_bytes}-byte limit")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YAMLInputError(f"{what} {source!r} is not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})") from None


def _mark(event) -> str:
    m = getattr(event, "start_mark", None)
    return f"line {m.line + 1}, column {m.column + 1}" if m is not None else "?"


def check_yaml_text(text: str, source: str, *, max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH,
                    max_nodes: int = MAX_NODES) -> None:
    """Refuse (:class:`YAMLInputError`) oversized text, anchors/aliases, deep nesting, too many nodes;
    a syntax error is re-raised as ``yaml.YAMLError``."""
    if not isinstance(text, str):
        raise YAMLInputError(f"{source}: expected YAML text, got {type(text).__name__}")
    if len(text.encode("utf-8", "surrogatepass")) > max_bytes:
        raise YAMLInputError(f"{source}: larger than the {max_bytes}-byte limit")
    depth = nodes = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, yaml.AliasEvent):
            raise YAMLInputError(f"{source}: YAML aliases (*{ev.anchor}) are not allowed ({_mark(ev)})")
        if isinstance(ev, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if ev.anchor is not None:
                raise YAMLInputError(f"{source}: YAML anchors (&{ev.anchor}) are not allowed ({_mark(ev)})")
            tag = getattr(ev, "tag", None)
            if tag is not None and (tag.startswith("!") or tag.startswith("tag:yaml.org,2002:python")):
                raise YAMLInputError(f"{source}: YAML tag {tag!r} is not allowed ({_mark(ev)})")
            nodes += 1
            if nodes > max_nodes:
                raise YAMLInputError(f"{source}: more than {max_nodes} YAML nodes")
        if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            if depth > max_depth:
                raise YAMLInputError(f"{source}: nested deeper than {max_depth} levels ({_mark(ev)})")
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1


class _NoDuplicatesLoader(_Loader):  # type: ignore[misc, valid-type]
    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError("while constructing a mapping", node.start_mark,
                                                        "found an unhashable key", key_node.start_mark) from None
            if dup:
                raise yaml.constructor.ConstructorError("while constructing a mapping", node.start_mark,
                                                        f"found duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def safe_load(text: str, source: str, **limits) -> Any:
    """``yaml.safe_load`` after :func:`check_yaml_text`, refusing duplicate keys."""
    check_yaml_text(text, source, **limits)
    return yaml.load(text, Loader=_NoDuplicatesLoader)  # noqa: S506 (a SafeLoader subclass)


def one_line(exc: BaseException) -> str:
    """A YAML error as one line: the problem and where."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        return f"{exc.problem or exc.context or 'invalid YAML'}{where}"
    return " ".join(str(exc).split())
