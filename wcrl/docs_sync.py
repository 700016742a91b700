"""Keep the figures in README.md and docs/ equal to the files that the measuring commands write.

A result block in a Markdown page names the file it shows::

    <!-- generated: docs/results/showcase/comparison.md -->
    ...the file's text, copied here by this module...
    <!-- end generated -->

``python -m wcrl.docs_sync`` copies every named file into its blocks (and rewrites
``docs/generated/constants.md``, the table of the constants the code uses, from the composed
configs); ``python -m wcrl.docs_sync --check`` changes nothing and exits 1 listing the stale blocks,
the files they name that do not exist, a stale constants table and the repository paths the pages
name that do not exist. ``tests/test_docs.py`` runs the same checks.

To refresh a figure: rerun the command that measures it into its folder under ``docs/results/``
(each page says which), then ``python -m wcrl.docs_sync``.
"""
from __future__ import annotations

import argparse
import glob
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN = re.compile(r"^<!-- generated: (?P<path>\S+) -->\s*$")
END = "<!-- end generated -->"
#: repository folders whose paths the pages may name (checked to exist)
PREFIXES = ("wcrl", "scripts", "docs", "policies", "conf", "envs", "losses", "tests")
CONSTANTS = "docs/generated/constants.md"


@dataclass
class Block:
    doc: Path     # the page
    path: str     # the generated file it shows, relative to the repository root
    begin: int    # line index of the opening marker
    end: int      # line index of the closing marker
    body: str     # the text between the markers


def pages(root: Path = ROOT) -> list[Path]:
    """README.md and every Markdown page under docs/."""
    out = [root / "README.md"] if (root / "README.md").is_file() else []
    return out + sorted((root / "docs").rglob("*.md"))


def blocks(doc: Path) -> list[Block]:
    """The generated blocks of a page; an unclosed or nested block is a ValueError naming the line."""
    lines = doc.read_text().splitlines()
    out, open_at, path = [], None, None
    for i, line in enumerate(lines):
        m = BEGIN.match(line)
        if m:
            if open_at is not None:
                raise ValueError(f"{doc}:{i + 1}: generated block opened inside the one of line {open_at + 1}")
            open_at, path = i, m.group("path")
        elif line.strip() == END:
            if open_at is None:
                raise ValueError(f"{doc}:{i + 1}: '{END}' without an opening marker")
            out.append(Block(doc, path, open_at, i, "\n".join(lines[open_at + 1:i])))
            open_at = None
    if open_at is not None:
        raise ValueError(f"{doc}:{open_at + 1}: generated block of {path} is never closed ('{END}')")
    return out


def expected(block: Block, root: Path = ROOT) -> str | None:
    """What the block should hold: the named file's text without trailing blank lines (None: missing)."""
    f = root / block.path
    return f.read_text().rstrip() if f.is_file() else None


def stale(root: Path = ROOT) -> list[str]:
    """One line per block that differs from its file or names a missing file."""
    problems = []
    for doc in pages(root):
        for b in blocks(doc):
            want = expected(b, root)
            where = f"{doc.relative_to(root)}:{b.begin + 1}"
            if want is None:
                problems.append(f"{where}: {b.path} does not exist")
            elif b.body.rstrip() != want:
                problems.append(f"{where}: differs from {b.path}")
    return problems


def sync(root: Path = ROOT) -> list[Path]:
    """Copy every named file into its blocks; returns the pages that changed. Missing files raise."""
    changed = []
    for doc in pages(root):
        found = blocks(doc)
        if not found:
            continue
        lines = doc.read_text().splitlines()
        for b in reversed(found):  # from the end, so earlier line numbers stay valid
            want = expected(b, root)
            if want is None:
                raise FileNotFoundError(f"{doc.relative_to(root)}:{b.begin + 1}: {b.path} does not exist")
            lines[b.begin + 1:b.end] = want.splitlines()
        text = "\n".join(lines) + "\n"
        if text != doc.read_text():
            doc.write_text(text)
            changed.append(doc)
    return changed


# ---------------------------------------------------------------------------------------------
# repository paths named by the pages
# ---------------------------------------------------------------------------------------------
_FENCE = re.compile(r"```.*?```", re.S)
_SHELL_FENCE = re.compile(r"```(?:bash|sh|shell|console|python)\n.*?```", re.S)  # commands; other fences are prose
_TICKS = re.compile(r"`([^`\n]+)`")
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_PATH = re.compile(r"(?<![\w./-])((?:%s)/[\w./{}*<>,+-]*)" % "|".join(PREFIXES))
_COMMENT = re.compile(r"<!--.*?-->", re.S)


def _expand_braces(p: str) -> list[str]:
    m = re.search(r"\{([^{}]*)\}", p)
    if not m:
        return [p]
    return [x for alt in m.group(1).split(",") for x in _expand_braces(p[:m.start()] + alt + p[m.end():])]


def _exists(p: str, base: Path) -> bool:
    p = re.sub(r"<[^>]*>", "*", p)  # placeholders (policies/<name>) match anything
    for q in _expand_braces(p):
        if "*" in q:
            if not glob.glob(str(base / q)):
                return False
        elif not (base / q).exists():
            return False
    return True


def named_paths(doc: Path, root: Path = ROOT) -> list[tuple[str, Path]]:
    """(path, base) for every repository path a page names: in backticks and in bash / python code
    blocks (relative to the repository root, when it starts with one of PREFIXES) and in relative
    links and images (relative to the page)."""
    text = _COMMENT.sub("", doc.read_text())
    code = [m.group(0) for m in _SHELL_FENCE.finditer(text)] + [m.group(1) for m in _TICKS.finditer(_FENCE.sub("", text))]
    out = []
    for span in code:
        for m in _PATH.finditer(span):
            out.append((m.group(1).rstrip(".,:;"), root))
    for m in _LINK.finditer(text):
        target = m.group(1).split("#")[0]
        if target and not re.match(r"^[a-z]+:", target):
            out.append((target, doc.parent))
    return out


def missing_paths(root: Path = ROOT) -> list[str]:
    """One line per path a page names that does not exist."""
    out = []
    for doc in pages(root):
        for p, base in named_paths(doc, root):
            if not _exists(p, base):
                out.append(f"{doc.relative_to(root)}: {p}")
    return out


# ---------------------------------------------------------------------------------------------
# the constants the code uses (docs/thesis_notes.md shows this table)
# ---------------------------------------------------------------------------------------------
#: (quantity, the thesis's value, composed config, keys): the value column is read from the config
CONSTANT_ROWS = [
    ("chair length / width / wheel radius / axle track (m)", "~1.10 / ~0.64 / ~0.17 / ~0.56", "autonomous",
     ["robot.length", "robot.width", "robot.wheel_radius", "robot.axle_track"]),
    ("chassis / user mass (kg)", "~120 / ~80", "autonomous", ["robot.chassis_mass", "robot.user_mass"]),
    ("max v (m/s) / max w (rad/s)", "0.67 / 1.3", "autonomous", ["robot.max_linear_speed", "robot.max_angular_speed"]),
    ("accel limits (m/s^2, rad/s^2)", "not given", "autonomous", ["robot.max_linear_accel", "robot.max_angular_accel"]),
    ("control period / physics step (s)", "0.05 / -", "autonomous", ["physics.control_period", "physics.time_step"]),
    ("sonar cone (deg) / range (m)", "50 / 3", "autonomous",
     ["sensors.range_sensors.sonar.fov_deg", "sensors.range_sensors.sonar.max_range"]),
    ("LiDAR field (deg) / beams / range (m)", "180 / - / -", "lidar",
     ["sensors.range_sensors.lidar.fov_deg", "sensors.range_sensors.lidar.n_beams", "sensors.range_sensors.lidar.max_range"]),
    ("crash range from the chassis (m)", "s_min = 0.5 (erratum)", "autonomous", ["task.crash_range"]),
    ("overturn (deg) / stuck steps", "not given", "autonomous", ["task.overturn_deg", "task.stuck_steps"]),
    ("l_d / l_s / l_g", "not given", "autonomous", ["task.reward.l_d", "task.reward.l_s", "task.reward.l_g"]),
    ("alpha / d_min (m) over steps", "-0.25 / 0.1 (one step: erratum)", "autonomous",
     ["task.reward.alpha", "task.reward.d_min", "task.reward.d_min_window"]),
    ("beta1 / beta2 / s_min (m)", "-0.25 / -0.125 / 0.5", "autonomous", ["task.reward.beta1", "task.reward.beta2", "task.reward.s_min"]),
    ("goal reward / time penalty / crash reward", "100 / -0.1 / 100 (sign: erratum)", "autonomous",
     ["task.reward.goal_reward", "task.reward.time_penalty", "task.reward.crash_reward"]),
    ("SAC lr / gamma / tau", "3e-4 / 0.99 / -", "autonomous", ["algo.lr", "algo.gamma", "algo.tau"]),
    ("hidden layers / batch / buffer", "2 x 256 / 256 / 1e6 (printed 10e6)", "autonomous",
     ["algo.model.hidden", "train.batch_size", "train.buffer_size"]),
    ("DQN actions (linear x angular)", "3 x 5", "dqn", ["algo.env_transforms.0.n_linear", "algo.env_transforms.0.n_angular"]),
    ("laggy p / shaky sigma / twitchy p", "0.55 / 0.6 / 0.45", "users", ["laggy.p", "shaky.sigma", "twitchy.p"]),
    ("target divergence delta: shaky / laggy / twitchy", "0.3 / 0.5 / 1.2", "users",
     ["shaky.target_divergence", "laggy.target_divergence", "twitchy.target_divergence"]),
    ("user prior scale (Eq. 4.1)", "not given", "shared", ["task.prior.scale"]),
    ("shared-control t_r / l_p / k / l_v", "not given", "shared",
     ["task.reward.survival", "task.reward.l_p", "task.reward.k", "task.reward.l_v"]),
    ("minSafetyRange (m) / crash reward", "not given", "shared", ["task.reward.min_safety_range", "task.reward.crash_reward"]),
    ("DR: sonar noise (m) / mass range (kg) / every N episodes", "0.015 / not given / not given", "sim2real",
     ["sensors.range_sensors.sonar.noise_std", "randomization.mass_range", "randomization.resample_every"]),
    ("DR: control-period jitter, Exp mean (s)", "'rate 1/100' (read as 0.01)", "sim2real", ["randomization.period_jitter_mean"]),
]


#: the override each composed config adds to ``train``
OVERRIDES = {"autonomous": "", "lidar": "sensors=lidar", "dqn": "algo=dqn", "shared": "task=shared_control",
             "sim2real": "randomization=sim2real"}


def _configs() -> dict:
    from omegaconf import OmegaConf

    from .config import compose

    out = {name: compose("train", [o] if o else []) for name, o in OVERRIDES.items()}
    out["users"] = OmegaConf.create({u: OmegaConf.to_container(compose("train", ["task=shared_control", f"user={u}"]).user)
                                     for u in ("shaky", "laggy", "twitchy")})
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def constants_table() -> str:
    """The constants table (Markdown) from the configs as composed now."""
    from omegaconf import OmegaConf

    cfgs = _configs()
    lines = ["Composed from `conf/` by `python -m wcrl.docs_sync` (do not edit by hand).", "",
             "| quantity | thesis | wcrl | config keys |", "|---|---|---|---|"]
    for label, thesis, which, keys in CONSTANT_ROWS:
        vals = []
        for k in keys:
            v = OmegaConf.select(cfgs[which], k, throw_on_missing=True)
            vals.append(_fmt(OmegaConf.to_container(v) if OmegaConf.is_config(v) else v))
        if which == "users":  # laggy.p: user.p of the config composed with user=laggy
            names = [f"user.{k.split('.', 1)[1]} (user={k.split('.', 1)[0]})" for k in keys]
        else:
            names = list(keys)
            if OVERRIDES[which]:
                names[-1] += f" ({OVERRIDES[which]})"
        lines.append(f"| {label} | {thesis} | {' / '.join(vals)} | {', '.join(names)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wcrl.docs_sync", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 listing stale blocks and missing paths")
    ap.add_argument("--root", type=Path, default=ROOT, help="repository root (default: this checkout)")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    table = constants_table()
    const = root / CONSTANTS
    if args.check:
        problems = stale(root) + missing_paths(root)
        if not const.is_file() or const.read_text() != table:
            problems.append(f"{CONSTANTS}: differs from the composed configs")
        for p in problems:
            print(p)
        if problems:
            print(f"{len(problems)} problem(s); run python -m wcrl.docs_sync (after rerunning the measuring commands)")
            return 1
        print("docs in sync")
        return 0
    const.parent.mkdir(parents=True, exist_ok=True)
    if not const.is_file() or const.read_text() != table:
        const.write_text(table)
        print(f"wrote {CONSTANTS}")
    for doc in sync(root):
        print(f"updated {doc.relative_to(root)}")
    for p in missing_paths(root):
        print(f"missing path: {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
