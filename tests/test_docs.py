"""The README and docs/ cannot go stale: result blocks equal the files the measuring commands wrote,
the constants table equals the composed configs, every repository path they name exists, and the
README stays a front door (the two commands, at most 300 lines)."""
from __future__ import annotations

from pathlib import Path

import pytest

from wcrl import docs_sync

ROOT = Path(__file__).resolve().parents[1]
FIX = "rerun the command that measures it, then: python -m wcrl.docs_sync"


def test_generated_blocks_equal_their_files():
    problems = docs_sync.stale(ROOT)
    assert not problems, "stale generated blocks (" + FIX + "):\n" + "\n".join(problems)


@pytest.mark.slow
def test_constants_table_equals_the_configs():
    path = ROOT / docs_sync.CONSTANTS
    assert path.is_file() and path.read_text() == docs_sync.constants_table(), \
        f"{docs_sync.CONSTANTS} is not what conf/ composes to: python -m wcrl.docs_sync"
    assert any(b.path == docs_sync.CONSTANTS for b in docs_sync.blocks(ROOT / "docs" / "thesis_notes.md"))


def test_every_repository_path_the_docs_name_exists():
    missing = docs_sync.missing_paths(ROOT)
    assert not missing, "paths named in README.md / docs/ that do not exist:\n" + "\n".join(missing)


def test_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    assert "bash scripts/setup.sh && .venv/bin/python -m wcrl.showcase" in text
    assert "bash scripts/setup.sh && .venv/bin/python -m pytest" in text
    assert any(b.path.startswith("docs/results/showcase/") for b in docs_sync.blocks(ROOT / "README.md"))


def test_sync_check_and_paths_on_a_scratch_repo(tmp_path):
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "scripts").mkdir()
    (tmp_path / "scripts" / "a.py").write_text("")
    (tmp_path / "docs" / "results" / "t.md").write_text("| a |\n|---|\n| 2 |\n\n")
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- generated: docs/results/t.md -->\n| a |\n|---|\n| 1 |\n<!-- end generated -->\n\n"
                      "Run `python scripts/a.py` and `scripts/{a,b}.py`, see [t](docs/results/t.md), `policies/<name>/x.pt`.\n")
    assert docs_sync.stale(tmp_path) == ["README.md:3: differs from docs/results/t.md"]
    assert docs_sync.sync(tmp_path) == [readme]
    assert docs_sync.stale(tmp_path) == [] and "| 2 |\n<!-- end generated -->" in readme.read_text()
    assert docs_sync.sync(tmp_path) == []  # idempotent
    assert docs_sync.missing_paths(tmp_path) == ["README.md: scripts/{a,b}.py", "README.md: policies/<name>/x.pt"]
    (tmp_path / "docs" / "results" / "t.md").unlink()
    assert docs_sync.stale(tmp_path) == ["README.md:3: docs/results/t.md does not exist"]
    with pytest.raises(FileNotFoundError, match="t.md does not exist"):
        docs_sync.sync(tmp_path)
    (tmp_path / "docs" / "bad.md").write_text("<!-- generated: docs/x.md -->\nno end\n")
    with pytest.raises(ValueError, match="never closed"):
        docs_sync.stale(tmp_path)
