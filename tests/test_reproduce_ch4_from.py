"""python -m wcrl.reproduce table4 --from: Chapter 4 from scratch in two commands (Tables 4.1-4.3 Sec. 4.6,
Fig. 4.7): the runs of a multirun mapped to their variants by their configs, every seed evaluated into a cells
folder named by its run, the rates pooled over the seeds with their spread, and the thesis's claims judged."""
from __future__ import annotations

import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wcrl.reproduce.__main__ import main
from wcrl.reproduce.runs import cache_key, discover, group, shared_control_variant
from wcrl.reproduce.stats import rate_ci

ROOT = Path(__file__).resolve().parents[1]


@functools.lru_cache(maxsize=None)
def _composed(overrides: tuple[str, ...]) -> str:
    from omegaconf import OmegaConf

    from wcrl.config import compose

    return OmegaConf.to_yaml(compose("train", list(overrides)))


def _config(*overrides: str) -> dict:
    """The plain (unresolved) ``train`` config, as a run's ``.hydra/config.yaml`` holds it."""
    return yaml.safe_load(_composed(overrides))


def _run(root: Path, rel: str, cfg: dict, overrides=(), checkpoint: bool = True) -> Path:
    """A run dir as ``python -m wcrl.train -m`` writes it (an empty checkpoint: enough where nothing loads it)."""
    run = root / rel
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(list(overrides)))
    (run / "checkpoints").mkdir()
    if checkpoint:
        (run / "checkpoints" / "best.pt").write_bytes(b"")
    return run


ASSIST = ("+experiment=assist", "user=laggy")


@pytest.mark.slow
def test_variant_of_a_run_from_its_config(tmp_path):
    """Every Chapter 4 variant, read from the config alone (no training): user, algo, risk discount,
    risk input, randomisation and world."""
    expected = {
        "laggy": ((), "uc_sac_laggy"),
        "shaky": (("user=shaky",), "uc_sac_shaky"),
        "agree": (("algo=sac_agreeability",), "sac_agreeability_laggy"),
        "dr": (("randomization=sim2real",), "uc_sac_laggy_dr"),
        "norisk_wst": (("algo.loss.risk_discount=false", "world=wst_train"), "uc_sac_laggy_norisk_wst"),
        "riskoff": (("task.risk.enabled=false",), "uc_sac_laggy_riskoff"),
        "footprint": (("task.risk.mode=footprint",), "uc_sac_laggy_footprint"),
        "norisk_footprint": (("algo.loss.risk_discount=false", "task.risk.mode=footprint"), "uc_sac_laggy_norisk_footprint"),
    }
    for name, (ov, _) in expected.items():
        _run(tmp_path, name, _config(*ASSIST, *ov))
    _run(tmp_path, "autonomous", _config())
    _run(tmp_path, "nockpt", _config(*ASSIST), checkpoint=False)
    found = {r.name: r for r in discover(tmp_path)}
    assert {n: shared_control_variant(r) for n, r in found.items()} == (
        {n: v for n, (_, v) in expected.items()} | {"autonomous": None, "nockpt": "uc_sac_laggy"})
    groups, skipped = group(list(found.values()), shared_control_variant, other="not a shared-control run (Chapter 3)")
    assert sorted(groups) == sorted(v for _, v in expected.values())
    assert sorted(skipped) == ["autonomous: not a shared-control run (Chapter 3)",
                               "nockpt: no checkpoints/best.pt or last.pt"]
    # the cache names a run by the --from folder's name and the run's path below it, wherever the folder lies
    assert cache_key(found["laggy"], tmp_path) == Path(tmp_path.name, "laggy")
    assert cache_key(found["laggy"], tmp_path / "laggy") == Path("laggy")
    with pytest.raises(ValueError, match="not below"):
        cache_key(found["laggy"], tmp_path / "shaky")


def _fake_evaluation(monkeypatch, quality: dict[str, float]) -> list:
    """``evaluate_user`` replaced: 10 episodes whose goals, crashes and clearance follow ``quality[<the run
    dir name or the assist>]`` (0..1), each episode a little apart; returns the list of (assist, user) calls.
    The evaluation config is not composed (the slow test below composes it), no picture is drawn."""
    from omegaconf import OmegaConf

    from wcrl import config, evaluate_shared
    from wcrl.evaluate_shared import _fresh, _row, summarise

    real = config.compose

    def compose(name, overrides=()):
        if overrides and overrides[0].startswith("assist="):  # the evaluation's assist and its simulated user
            return OmegaConf.create({"assist": overrides[0][7:], "task": {"user_model": {"checkpoint": user_model}}})
        return real(name, overrides)

    user_model = real("evaluate_shared").task.user_model.checkpoint

    calls = []

    def fake(cfg, user, label=None):
        assist = str(cfg.assist)
        q = next(v for k, v in quality.items() if k in assist)
        calls.append((assist, user))
        rows = []
        for i in range(10):
            s = _fresh() | {"steps": 100, "psi": 50.0, "clear": 100 * (0.2 + 0.2 * q + 0.01 * (i % 3)), "reward": 1.0}
            row = _row(i, s, round(11 * q) - i % 2, 11, i >= round(10 * q), 200, 0.05)
            rows.append(row | {"user": user, "assist": "fake"})
        return summarise(rows, "fake", user), rows

    monkeypatch.setattr(evaluate_shared, "evaluate_user", fake)
    monkeypatch.setattr(config, "compose", compose)
    monkeypatch.setattr(evaluate_shared, "draw_trajectories", lambda *a, **k: None)
    monkeypatch.setattr("wcrl.reproduce.chapter4.plot_risk", lambda *a, **k: None)
    return calls


@pytest.mark.slow
def test_table4_from_pools_seeds_marks_missing_and_judges_the_claims(tmp_path, monkeypatch):
    """Two seeds of the risk-aware model and one of the no-risk model (evaluations faked): one cell per seed
    below ``<out>/runs/<run path>/cells``, the rates pooled with their spread over seeds, the Fig. 4.7 claims
    held; a cached cell is reused, one with other settings rerun; a variant the folder lacks is missing unless
    --shipped-fallback evaluates its shipped checkpoint."""
    from wcrl.reproduce import chapter4

    monkeypatch.chdir(tmp_path)
    sweep = Path("multirun") / "assist"
    _run(sweep, "0_seed0", _config(*ASSIST) | {"seed": 0}, ["seed=0"])
    _run(sweep, "1_seed1", _config(*ASSIST) | {"seed": 1}, ["seed=1"])
    _run(sweep, "2_seed0", _config(*ASSIST, "algo.loss.risk_discount=false") | {"seed": 0}, ["seed=0"])
    _run(sweep, "3_seed0", _config())  # an autonomous run: skipped
    calls = _fake_evaluation(monkeypatch, {"0_seed0": 0.9, "1_seed1": 0.8, "2_seed0": 0.3, "none": 0.2, "shipped": 0.5})
    args = ["table4", "--from", "multirun", "--episodes", "10", "--num-envs", "1", "--out", "out"]
    texts = main([*args, "--only", "fig4_7_literal"])
    for run, variant in (("0_seed0", "uc_sac_laggy"), ("1_seed1", "uc_sac_laggy"), ("2_seed0", "uc_sac_laggy_norisk")):
        for u in chapter4.USERS:
            c = json.loads((Path("out/runs/multirun/assist") / run / "cells" / f"{variant}__{u}.json").read_text())
            assert c["settings"]["episodes"] == 10 and c["checkpoint"].endswith(f"{run}/checkpoints/best.pt")
            assert c["settings"]["user_model"] == "policies/generalist/policy.pt"  # conf/task/shared_control.yaml
    assert len(calls) == 12 and not Path("out/cells").exists()
    md = Path("out/fig4_7_literal.md").read_text()
    assert md.endswith(texts["fig4_7_literal"])
    assert "Seeds: uc_sac_laggy: 0_seed0 (seed 0), 1_seed1 (seed 1); uc_sac_laggy_norisk: 2_seed0 (seed 0)" in md
    assert "3_seed0: not a shared-control run (Chapter 3)" in md
    laggy = [line for line in md.splitlines() if line.startswith("| laggy |")]
    # pooled: (10 + 9) x 5 + (9 + 8) x 5 of 220 goals; the seeds' own rates 86.4 and 77.3 %
    assert laggy[0].startswith(f"| laggy | risk-aware | {rate_ci(180, 220)}, seeds 81.8 ± 6.4 % (n=2), per seed 86.4 / "
                               f"77.3 | {rate_ci(3, 20)}, seeds 15.0 ± 7.1 % (n=2), per seed 10.0 / 20.0 | 0.379, seeds "
                               "0.379 ± 0.014 (n=2) |")
    assert laggy[1].startswith(f"| laggy | no risk | {rate_ci(25, 110)}, seeds 22.7 ± - % (n=1) |")
    claims = {line.split(": ", 1)[1].split(" (")[0]: line.split("**")[1] for line in md.splitlines()
              if line.startswith("- **")}
    assert claims == {"risk awareness: more than 5 points more success": "held",
                      "risk awareness: a lower crash rate": "held", "risk awareness: more clearance": "held"}
    main([*args, "--only", "fig4_7_literal"])
    assert len(calls) == 12  # cached
    cell = Path("out/runs/multirun/assist/0_seed0/cells/uc_sac_laggy__laggy.json")
    stale = json.loads(cell.read_text())
    stale["settings"]["user_model"] = "policies/sac_wst/policy.pt"  # a cell of another simulated user
    cell.write_text(json.dumps(stale))
    main([*args, "--only", "fig4_7_literal"])
    assert len(calls) == 13 and json.loads(cell.read_text())["settings"]["user_model"] == "policies/generalist/policy.pt"
    assert json.loads(cell.read_text())["settings"]["user_model_sha256"] == chapter4.file_sha256(
        ROOT / "policies/generalist/policy.pt")
    (sweep / "0_seed0" / "checkpoints" / "best.pt").write_bytes(b"retrained")  # the same path, another model
    main([*args, "--only", "fig4_7_literal"])
    assert len(calls) == 17  # its four cells rerun, the other runs' cached
    main([*args[:4], "5", *args[5:], "--variants", "uc_sac_laggy_norisk"])
    assert len(calls) == 21  # other settings: rerun
    main([*args[:4], "7", *args[5:], "--variants", "uc_sac_laggy_norisk", "--users", "laggy"])
    assert len(calls) == 22 and calls[-1][1] == "laggy"  # --users: only that column's cell
    with pytest.raises(SystemExit, match="--users"):
        main([*args, "--only", "fig4_7_literal", "--users", "wobbly"])

    texts = main([*args, "--only", "table4_2"])
    row = next(line for line in texts["table4_2"].splitlines() if line.startswith("| original SAC + agreeability |"))
    assert "missing (54 % / 12 % / 0.88)" in row  # the thesis's own row stays, missing
    main_row = next(line for line in texts["table4_2"].splitlines() if line.startswith("| user-compliant SAC |"))
    assert "missing (96 % / 10 % / 0.70)" in main_row  # the thesis's row: the footprint-risk model, not in the folder
    assert any(line.startswith("| user-compliant SAC, literal risk (Eq. 4.10-4.11) | ") and "seeds" in line
               for line in texts["table4_2"].splitlines())  # the literal-risk runs have their own row
    # a variant row with no run in the folder is left out and named (the imminent risk has none here)
    assert "Rows without any cell, not shown: user-compliant SAC, imminent risk.\n" in texts["table4_2"]
    none_row = next(line for line in texts["table4_2"].splitlines() if line.startswith("| no assistance |"))
    assert "seeds" not in none_row and Path("out/cells/none__laggy.json").is_file()  # built in: one cell, no seeds
    assert ("Missing (not in the folder; --shipped-fallback evaluates the shipped ones): sac_agreeability_laggy, "
            "uc_sac_laggy_footprint, uc_sac_laggy_footprint_h0.25_m0.05.") in Path("out/table4_2.md").read_text()

    pol = tmp_path / "shipped"
    pol.mkdir()
    (pol / "policy.pt").write_bytes(b"")  # read for its digest only (the evaluation is faked)
    monkeypatch.setattr(chapter4, "load_manifest", lambda path: {"sac_agreeability_laggy": str(pol / "policy.pt")})
    texts = main([*args, "--only", "table4_2", "--shipped-fallback"])
    row = next(line for line in texts["table4_2"].splitlines() if line.startswith("| original SAC + agreeability |"))
    assert row.startswith(f"| original SAC + agreeability | {rate_ci(55, 110)} / ") and "seeds" not in row
    assert "--shipped-fallback: not in the folder): sac_agreeability_laggy" in Path("out/table4_2.md").read_text()
    with pytest.raises(SystemExit):
        main(["table4", "--from", "manifest", "--shipped-fallback", "--only", "fig4_7"])  # goes with a folder only


@pytest.mark.slow
def test_two_commands_from_scratch(tmp_path, tiny_overrides, monkeypatch):
    """The two commands for real on a tiny budget: a multirun of the risk-aware (footprint) and the no-risk
    model (one choice of the assist_variant group each), then
    ``table4 --only fig4_7 --from`` it (one episode of 5 steps per cell); a copy of the first run stands in
    for its second seed."""
    sweep = tmp_path / "multirun" / "assist"
    subprocess.run([sys.executable, "-m", "wcrl.train", "-m", *ASSIST, "+assist_variant=footprint,norisk", "seed=0",
                    *tiny_overrides, f"hydra.sweep.dir={sweep}"], cwd=tmp_path, check=True, capture_output=True, timeout=600)
    shutil.copytree(sweep / "0_seed0", sweep / "2_seed1")
    cfg_path = sweep / "2_seed1" / ".hydra" / "config.yaml"
    cfg_path.write_text(yaml.safe_dump(yaml.safe_load(cfg_path.read_text()) | {"seed": 1}))
    groups, _ = group(discover(sweep), shared_control_variant)
    assert {v: [(r.name, r.seed) for r in rs] for v, rs in groups.items()} == {
        "uc_sac_laggy_footprint": [("0_seed0", 0), ("2_seed1", 1)], "uc_sac_laggy_norisk": [("1_seed0", 0)]}

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("wcrl.render.save_world_png", lambda *a, **k: None)
    texts = main(["table4", "--only", "fig4_7", "--from", "multirun", "--episodes", "1", "--max-steps", "5",
                  "--num-envs", "1", "--out", "out"])
    cells = tmp_path / "out" / "runs" / "multirun" / "assist"  # <out>/runs/<the run's path>/cells
    for run, variant in (("0_seed0", "uc_sac_laggy_footprint"), ("2_seed1", "uc_sac_laggy_footprint"), ("1_seed0", "uc_sac_laggy_norisk")):
        for u in ("optimal", "shaky", "laggy", "twitchy"):
            c = json.loads((cells / run / "cells" / f"{variant}__{u}.json").read_text())
            assert c["summary"]["episodes"] == 1 and c["settings"]["max_steps"] == 5
    assert not (tmp_path / "out" / "cells").exists()  # nothing shipped, nothing built in
    text = texts["fig4_7"]
    assert "| laggy | risk-aware |" in text and ", seeds " in text and "(n=2)" in text and "(n=1)" in text
    assert "Seeds: uc_sac_laggy_footprint: 0_seed0 (seed 0), 2_seed1 (seed 1); uc_sac_laggy_norisk: 1_seed0 (seed 0)" in \
        (tmp_path / "out" / "fig4_7.md").read_text()
    verdicts = [line.split("**")[1] for line in text.splitlines() if line.startswith("- **")]
    assert len(verdicts) == 3 and set(verdicts) <= {"held", "not held", "undecided"}


def test_cached_cell_found_by_digest_at_another_path():
    """A cell cached from a run's training folder is reused for its committed copy (same SHA-256, another
    path), and not for another checkpoint or another user model."""
    from wcrl.reproduce.chapter4 import same_settings

    cached = {"checkpoint": "outputs/ch4/a/checkpoints/best.pt", "checkpoint_sha256": "ab", "episodes": 100,
              "user_model": "policies/generalist/policy.pt", "user_model_sha256": "cd"}
    assert same_settings(cached, cached | {"checkpoint": "policies/ch4/a/checkpoints/best.pt"})
    assert not same_settings(cached, cached | {"checkpoint": "policies/ch4/a/checkpoints/best.pt", "checkpoint_sha256": "ef"})
    assert not same_settings(cached, cached | {"user_model_sha256": "ef"})
    assert not same_settings(cached, cached | {"episodes": 10})
    no_digest = {k: v for k, v in cached.items() if k != "checkpoint_sha256"}
    assert not same_settings(no_digest, no_digest | {"checkpoint": "elsewhere.pt"})


def test_committed_tables_regenerate_from_committed_cells(tmp_path, monkeypatch):
    """``python -m wcrl.reproduce table4`` (its defaults: the runs of policies/ch4_u4650k, their cells cached
    in docs/results/ch4/user4650k) evaluates nothing: every cell the committed tables show is in git."""
    import shutil

    from wcrl import evaluate_shared
    from wcrl.reproduce.__main__ import CH4_OUT
    from wcrl.reproduce.common import RESULTS

    def no_eval(*a, **k):
        raise AssertionError("a cell was evaluated: its cache is missing or stale")

    monkeypatch.setattr(evaluate_shared, "evaluate_user", no_eval)
    out = tmp_path / "out"
    shutil.copytree(RESULTS / "ch4" / CH4_OUT, out, ignore=shutil.ignore_patterns("*.png"))
    monkeypatch.setattr("wcrl.evaluate_shared.draw_trajectories", lambda *a, **k: None)
    monkeypatch.setattr("wcrl.reproduce.chapter4.plot_risk", lambda *a, **k: None)
    texts = main(["table4", "--episodes", "100", "--num-envs", "10", "--out", str(out)])
    assert set(texts) == {"table4_1", "table4_2", "table4_3", "fig4_7", "fig4_7_imminent", "fig4_7_literal"}
    for name, text in texts.items():
        committed = (RESULTS / "ch4" / CH4_OUT / f"{name}.md").read_text()
        assert (out / f"{name}.md").read_text() == committed, name
        assert text in committed and "Runs under `policies/ch4_u4650k`" in committed


def test_assist_variant_group_names_each_table_row():
    """``+assist_variant=<choice>`` (conf/assist_variant/) trains the model of each row, so one multirun
    sweeps a table's rows; table4 --from names the runs by their config as the tables expect."""
    from omegaconf import OmegaConf

    from wcrl.config import compose
    from wcrl.reproduce.chapter4 import TABLES
    from wcrl.reproduce.runs import Run

    names = {}
    for choice in ("footprint", "imminent", "literal", "norisk", "agreeability"):
        ov = [*ASSIST, f"+assist_variant={choice}"]
        cfg = OmegaConf.to_container(compose("train", ov), resolve=False)
        names[choice] = shared_control_variant(Run(Path("x"), "x", cfg, ov))
    assert names == {"footprint": "uc_sac_laggy_footprint", "imminent": "uc_sac_laggy_footprint_h0.25_m0.05",
                     "literal": "uc_sac_laggy", "norisk": "uc_sac_laggy_norisk", "agreeability": "sac_agreeability_laggy"}
    assert set(names.values()) == set(TABLES["table4_2"].values()) - {"none"}
    assert TABLES["fig4_7"] == {"risk-aware": names["footprint"], "no risk": names["norisk"]}
    assert TABLES["fig4_7_imminent"] == {"risk-aware": names["imminent"], "no risk": names["norisk"]}


def test_a_footprint_risk_with_other_parameters_is_its_own_variant():
    """A footprint-risk run whose ``task.risk`` parameters differ from the defaults gets their suffix
    (:func:`wcrl.reproduce.runs.risk_parameters`), so it is never pooled with the default footprint runs."""
    from omegaconf import OmegaConf

    from wcrl.config import compose
    from wcrl.reproduce.runs import Run

    def name(*extra):
        ov = [*ASSIST, "+assist_variant=footprint", *extra]
        return shared_control_variant(Run(Path("x"), "x", OmegaConf.to_container(compose("train", ov), resolve=False), ov))

    assert name() == "uc_sac_laggy_footprint"
    assert name("task.risk.horizon=0.5", "task.risk.min_safety_range=0.1") == "uc_sac_laggy_footprint"
    assert name("task.risk.horizon=0.25", "task.risk.min_safety_range=0.05") == "uc_sac_laggy_footprint_h0.25_m0.05"
    assert name("task.risk.scale=0.02", "task.risk.reach=2.0") == "uc_sac_laggy_footprint_s0.02_r2"
