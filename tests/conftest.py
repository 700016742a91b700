"""Shared fixtures of the test suite.

* ``tiny_overrides`` / ``tiny_cfg``: the tiny training budget every training test starts from (a run
  takes a couple of seconds on one core); ``tiny_cfg(*overrides)`` composes ``train`` with it, later
  overrides win.
* ``tiny_run(algo)`` / ``tiny_checkpoint``: one tiny training run per algo, trained once per test
  session and shared (tests copy what they change); ``tiny_checkpoint`` is the SAC run's ``best.pt``.

The ``slow`` marker (``pyproject.toml``) tags tests that train, drive whole scenarios, build a wheel
or start subprocesses, the further options of a parametrized quick case (other worlds, algos, users,
bad values: one stays quick) and most tests of more than ~0.5 s of CPU: ``pytest -m "not slow"`` is
the quick subset (under a minute on two idle cores; it trains ``tiny_run("sac")`` once), ``pytest``
the whole suite (what the README and CI run). A test file keeps at least one quick test where it
can; measure a change with ``pytest -m "not slow" --durations=30``.
"""
from __future__ import annotations

from pathlib import Path

import pytest

#: tiny budgets for wcrl.train (Hydra overrides of the ``train`` config)
TINY_TRAIN = (
    "train.total_steps=200", "train.init_random_steps=60", "train.batch_size=32", "train.buffer_size=1000",
    "train.num_envs=2", "train.frames_per_batch=20", "train.eval_every=200", "train.eval_episodes=1",
    "train.checkpoint_every=100", "train.utd_ratio=0.1", "world.max_steps=60", "train.progress_bar=false",
    "algo.model.hidden=[32,32]",
)
#: the shared run of ``tiny_run``: default networks and update ratio, a longer random warm-up
TINY_RUN = ("train.init_random_steps=100", "train.checkpoint_every=200", "world.max_steps=50", "train.utd_ratio=0.25",
            "algo.model.hidden=[256,256]")


def compose_tiny(*overrides: str, config: str = "train"):
    """``compose(config, TINY_TRAIN + overrides)``."""
    from wcrl.config import compose

    return compose(config, [*TINY_TRAIN, *overrides])


@pytest.fixture(scope="session")
def tiny_overrides() -> list[str]:
    """The tiny-budget overrides (a fresh list: for command lines such as ``python -m wcrl.train``)."""
    return list(TINY_TRAIN)


@pytest.fixture(scope="session")
def tiny_cfg():
    """``tiny_cfg(*overrides)``: the ``train`` config on the tiny budget plus ``overrides``."""
    return compose_tiny


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """``tiny_run(algo="sac") -> run dir`` of a tiny training run, trained once per session and algo.
    Shared: copy a checkpoint before changing it, write only into your own ``tmp_path``."""
    runs: dict[str, Path] = {}

    def get(algo: str = "sac") -> Path:
        if algo not in runs:
            from wcrl.train import train

            run = tmp_path_factory.mktemp(f"tiny_{algo}")
            train(compose_tiny(*TINY_RUN, f"algo={algo}"), run)
            runs[algo] = run
        return runs[algo]

    return get


@pytest.fixture(scope="session")
def tiny_checkpoint(tiny_run) -> Path:
    """``checkpoints/best.pt`` of the session's tiny SAC run."""
    return tiny_run("sac") / "checkpoints" / "best.pt"
