"""Command-line entry points: a bad value or override ends with one line and exit status 2.

    if __name__ == "__main__":
        run(main)          # main: a @hydra.main function

:func:`run` calls the Hydra app with Hydra's own error printing off (``HYDRA_FULL_ERROR=1`` for the
call, so that the exception reaches us) and turns the errors a user can cause into one line on
stderr, ``error: <key>: <what is allowed>``, and ``sys.exit(2)``: unknown keys and config options,
override syntax, missing mandatory values, :class:`wcrl.validation.ConfigError`, world-file,
checkpoint and allowlist errors, and any ``ValueError`` raised while checking the settings. Other
exceptions (bugs) keep their traceback. With ``HYDRA_FULL_ERROR=1`` set by the user, nothing is
caught: the full traceback as Hydra prints it.
"""
from __future__ import annotations

import os
import re
import sys
from contextlib import contextmanager
from typing import Callable

EXIT_USAGE = 2


def _squash(text: str) -> str:
    return " ".join(str(text).split())


def describe(exc: BaseException) -> str | None:
    """The one-line message of a user error, or None (a bug: keep the traceback)."""
    from hydra.errors import ConfigCompositionException, HydraException, MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException

    from .checkpoint import CheckpointError

    if isinstance(exc, MissingConfigException):
        msg = str(exc)
        m = re.search(r"Could not find '([^']+)'", msg) or re.search(r"In '[^']+': Could not find '([^']+)'", msg)
        missing = m.group(1) if m else (exc.missing_cfg_file or "config")
        group, _, name = missing.rpartition("/")
        opts = list(exc.options or [])
        if group and opts:
            return f"{group}: unknown option {name!r}; allowed: {', '.join(sorted(opts))}"
        return _squash(msg.split("\n\n")[0])
    if isinstance(exc, OverrideParseException):
        return f"{exc.override}: not a valid override ({_squash(exc.message.splitlines()[0] if exc.message else exc)}); " \
               "the form is key=value"
    if isinstance(exc, ConfigCompositionException):
        cause = exc.__cause__
        first = _squash(str(exc).splitlines()[0]) if str(exc) else "cannot compose the config"
        m = re.search(r"Could not override '([^']+)'", str(exc))
        if m and isinstance(cause, (ConfigKeyError, ConfigAttributeError)) and "not in struct" in str(cause):
            key = m.group(1)
            return f"{key}: not a known key (to add a new key use +{key}=...)"
        if m and cause is not None:
            return f"{m.group(1)}: {_squash(str(cause)).split(' full_key:')[0]}"
        m = re.search(r"Could not append to config. An item is already at '([^']+)'", str(exc))
        if m:
            return f"{m.group(1)}: already set (override it without the +)"
        return first + (f": {_squash(str(cause)).split(' full_key:')[0]}" if cause is not None else "")
    if isinstance(exc, MissingMandatoryValue):
        key = getattr(exc, "full_key", None) or "value"
        return f"{key}: a value is required (e.g. {key}=...)"
    if isinstance(exc, OmegaConfBaseException):
        key = getattr(exc, "full_key", None)
        msg = _squash(str(exc)).split(" full_key:")[0]
        return f"{key}: {msg}" if key else msg
    if isinstance(exc, HydraException):
        return _squash(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    if isinstance(exc, (CheckpointError, ValueError, FileNotFoundError, ImportError)):
        text = str(exc)
        return _squash(text.split("\n")[0] if "\n" in text.strip() else text) or type(exc).__name__
    return None


_state = {"user_full_error": None}  # None: not under run(); else whether the user set HYDRA_FULL_ERROR=1


def _full_error() -> bool:
    user = _state["user_full_error"]
    return bool(user) if user is not None else os.environ.get("HYDRA_FULL_ERROR") == "1"


def _fail(exc: BaseException) -> None:
    line = describe(exc)
    if line is None:
        return
    sys.stderr.write(f"error: {line}\n")
    sys.stderr.flush()
    raise SystemExit(EXIT_USAGE) from None


@contextmanager
def one_line_errors():
    """Inside a Hydra task function: a user error (see :func:`describe`) becomes one ``error:`` line and
    ``SystemExit(2)`` (before Hydra adds its "Error executing job" line); with ``HYDRA_FULL_ERROR=1``
    set by the user, the exception goes on as it is."""
    try:
        yield
    except Exception as exc:  # noqa: BLE001
        if _full_error():
            raise
        _fail(exc)
        raise


def run(main: Callable[[], object]) -> None:
    """Run a Hydra ``main`` with one-line errors (see the module docstring)."""
    user = os.environ.get("HYDRA_FULL_ERROR") == "1"
    _state["user_full_error"] = user
    if user:
        main()
        return
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises instead of printing its own traceback
    try:
        main()
    except Exception as exc:  # noqa: BLE001
        _fail(exc)
        raise
    finally:
        os.environ.pop("HYDRA_FULL_ERROR", None)
        _state["user_full_error"] = None
