"""End-to-end training throughput: ``wcrl.train`` per collector mode and device against Stable-Baselines3 SAC.

The same work for every variant: N env steps of SAC on the WST track with ``--num-envs`` chairs,
``--init-random`` uniform-random warm-up steps, then ``--utd`` gradient updates per env step, batch
``--batch``, 2 x 256 ReLU actor and twin critics, Adam 3e-4, a ``--buffer`` replay buffer, ``--threads``
torch threads in the learner (1; SB3 gets the same).

* wcrl: ``wcrl.train.Trainer`` with ``train.collector=<mode>`` and ``train.device=<device>`` (the
  ``sync`` loop on the CPU is ``python -m wcrl.train``'s default); no checkpoints until the end; the
  in-training evaluation is skipped unless ``--eval`` (it is not training throughput).
* SB3: ``stable_baselines3.SAC`` on ``wcrl.envs.gym_wrapper.WheelchairGymEnv`` (the same simulator,
  task, reward and observation), ``--num-envs`` of them in a ``DummyVecEnv``, ``train_freq=1`` and
  ``gradient_steps = utd * num_envs`` (2 for 8 chairs at 0.25: the same UTD), ``learning_starts``
  the warm-up, the same networks, batch, buffer and learning rate (benchmark-only dependency:
  ``pip install 'wcrl[bench]'``).

Each variant runs in a fresh Python process (no shared state, threads or PyBullet clients between
them), one after the other. Reported per variant: ``wall`` = that process from start to exit
(interpreter, imports, env construction, worker start-up, training: what a researcher waits for);
over the learning phase (from the first gradient update to the end) env steps/s and updates/s; the CPU
seconds of the training process and of its collector workers (where the work goes, whatever else runs).
Ratios: each mode's learning-phase env steps/s over the ``sync`` loop's on the same device (target
>= 1.4 x for ``async`` on 2 cores), and SB3's wall over each wcrl variant's on the same device
(target >= 2 x on the CPU). ``--out`` also writes the table as Markdown (with the machine) for
docs/performance.md.

    python scripts/bench/bench_train.py [--steps 20000] [--modes sync,async,multi] [--devices cpu|cuda|auto]
                                  [--no-sb3] [--workers N] [--threads 1] [--eval] [--out docs/results/bench_train.md]
"""
from __future__ import annotations

from wcrl.machine import cpu_name as _cpu_name  # noqa: E402  (light: no torch)

import time

_T_START = time.perf_counter()  # before the heavy imports: a child's wall includes them

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]  # the repo root (this file is in scripts/bench/)
TAG = "BENCH_TRAIN_RESULT "
ASYNC_TARGET = 1.4  # async / sync learning-phase env steps/s, 2 cores
SB3_TARGET = 2.0  # SB3 wall / wcrl wall, CPU


# ------------------------------------------------------------------------------------ children
def _wcrl_overrides(a) -> list[str]:
    big = 10 ** 9
    return [f"train.total_steps={a.steps}", f"train.num_envs={a.num_envs}", f"train.frames_per_batch={a.frames}",
            f"train.init_random_steps={a.init_random}", f"train.utd_ratio={a.utd}", f"train.batch_size={a.batch}",
            f"train.buffer_size={a.buffer}", "algo.model.hidden=[256,256]", f"train.eval_every={big}",
            f"train.checkpoint_every={big}", "train.progress_bar=false", "train.resume=null", f"train.torch_threads={a.threads}",
            f"train.collector={a.mode}", f"train.device={a.device}", f"seed={a.seed}",
            *([f"train.collector_workers={a.workers}"] if a.workers else []), *a.overrides]


def child_wcrl(a) -> dict:
    import torch

    import wcrl.train as wt
    from wcrl.config import compose

    cfg = compose("train", _wcrl_overrides(a))
    if not a.eval:  # the final evaluation is not training throughput
        wt.evaluate_policy = lambda *args, **kw: {"return": 0.0, "success": 0.0, "crash": 0.0, "length": 0.0}
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = wt.Trainer(cfg, Path(run_dir))
        t_built = time.perf_counter()
        marks: dict[str, float] = {}
        update = trainer._update

        def timed_update():  # the learning phase starts at the first gradient update
            if "first" not in marks:
                marks["first"], marks["step"] = time.perf_counter(), trainer.step
            return update()

        trainer._update = timed_update
        try:
            trainer.run()
            if trainer.device.type == "cuda":
                torch.cuda.synchronize()
            t_end = time.perf_counter()
        finally:
            trainer.close()
        steps, updates = trainer.step, trainer.updates
    t0 = marks.get("first", t_end)
    learn_s = max(1e-9, t_end - t0)
    return {"steps": steps, "updates": updates, "startup_s": t_built - _T_START, "learn_s": learn_s,
            "learn_steps_per_s": (steps - marks.get("step", steps)) / learn_s, "updates_per_s": updates / learn_s,
            "device_name": _device_name(trainer.device.type), **_cpu_seconds()}


def child_sb3(a) -> dict:
    import functools

    import torch

    torch.set_num_threads(a.threads)
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wcrl.config import compose
    from wcrl.envs.gym_wrapper import WheelchairGymEnv

    device = "cuda" if a.device == "auto" and torch.cuda.is_available() else ("cpu" if a.device == "auto" else a.device)
    cfg = compose("config", list(a.overrides))
    vec = DummyVecEnv([functools.partial(WheelchairGymEnv, cfg) for _ in range(a.num_envs)])
    grad_steps = max(1, round(a.utd * a.num_envs))
    model = SAC("MlpPolicy", vec, learning_rate=3e-4, buffer_size=a.buffer, learning_starts=a.init_random,
                batch_size=a.batch, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=grad_steps, ent_coef="auto",
                target_entropy="auto", policy_kwargs=dict(net_arch=[256, 256]), device=device, seed=a.seed)
    model.set_logger(configure(None, []))
    torch.set_num_threads(a.threads)
    marks: dict[str, float] = {}

    class Mark(BaseCallback):
        def _on_step(self) -> bool:
            if "first" not in marks and self.model._n_updates > 0:
                marks["first"], marks["step"] = time.perf_counter(), self.model.num_timesteps
            return True

    t_built = time.perf_counter()
    model.learn(total_timesteps=a.steps, callback=Mark())
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t_end = time.perf_counter()
    vec.close()
    t0 = marks.get("first", t_end)
    learn_s = max(1e-9, t_end - t0)
    steps, updates = int(model.num_timesteps), int(model._n_updates)
    return {"steps": steps, "updates": updates, "startup_s": t_built - _T_START, "learn_s": learn_s,
            "learn_steps_per_s": (steps - marks.get("step", steps)) / learn_s, "updates_per_s": updates / learn_s,
            "device_name": _device_name(device), "gradient_steps": grad_steps, **_cpu_seconds()}


def _cpu_seconds() -> dict:
    """CPU seconds (user + system) of this process and of its finished children (the collector's workers)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"cpu_s": own.ru_utime + own.ru_stime, "cpu_s_workers": kids.ru_utime + kids.ru_stime}


def _device_name(kind: str) -> str:
    import torch

    if str(kind).startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(kind))
    return _cpu_name()




def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


# ------------------------------------------------------------------------------------ parent
def _run_child(kind: str, mode: str, device: str, a) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", kind, "--mode", mode, "--device", device,
           "--steps", str(a.steps), "--num-envs", str(a.num_envs), "--frames", str(a.frames), "--init-random",
           str(a.init_random), "--utd", str(a.utd), "--batch", str(a.batch), "--buffer", str(a.buffer), "--seed",
           str(a.seed), "--threads", str(a.threads), *(["--workers", str(a.workers)] if a.workers else []), *(["--eval"] if a.eval else []),
           *a.overrides]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    wall = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(TAG)]
    if proc.returncode != 0 or not lines:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise RuntimeError(f"{kind} {mode} {device} failed (exit {proc.returncode}):\n{tail}")
    out = json.loads(lines[-1][len(TAG):])
    out.update(kind=kind, mode=mode, device=device, wall_s=wall)
    return out


def _label(r: dict) -> str:
    return "Stable-Baselines3 SAC" if r["kind"] == "sb3" else f"wcrl train.collector={r['mode']}"


def _fixed_s(r: dict) -> float:
    """Start-up + warm-up: the wall-clock outside the learning phase."""
    return r["wall_s"] - r["learn_s"]


def _rate_x(r: dict, ref: dict) -> float:
    """Learning-phase env steps/s of ``r`` over ``ref``'s."""
    return r["learn_steps_per_s"] / ref["learn_steps_per_s"]


def table(results: list[dict], a) -> str:
    import torch

    sync = {r["device"]: r for r in results if r["kind"] == "wcrl" and r["mode"] == "sync"}
    sb3 = {r["device"]: r for r in results if r["kind"] == "sb3"}
    names = sorted({r["device_name"] for r in results})
    lines = [
        f"`python scripts/bench/bench_train.py --steps {a.steps}{' --eval' if a.eval else ''}"
        f"{' --workers ' + str(a.workers) if a.workers else ''}{' --threads ' + str(a.threads) if a.threads != 1 else ''}`: "
        f"{a.steps} env steps, {a.num_envs} chairs, "
        f"{a.init_random} random warm-up steps, UTD {a.utd}, batch {a.batch}, 2 x 256 networks, "
        f"{'one torch thread' if a.threads == 1 else str(a.threads) + ' torch threads'} in "
        f"the learner (wcrl and SB3); machine: {_cpu_name()}, {_cores()} cores{', ' + ', '.join(n for n in names if n != _cpu_name()) if len(names) > 1 else ''}; "
        f"torch {torch.__version__}, Python {platform.python_version()}. wall = the whole process (start-up included); "
        "start-up + warm-up = wall less the learning phase; "
        "steps/s and updates/s over the learning phase (first update to the end), x SB3 steps/s their ratio to SB3's; CPU s of the training "
        "process and of the collector's worker processes (less disturbed by other load than wall-clock).",
        "",
        *([f"**{a.note}**", ""] if a.note else []),
        "| variant | device | wall s | start-up + warm-up s | env steps/s | updates/s | x sync steps/s | SB3 wall / wall "
        "| x SB3 steps/s | CPU s: learner + workers |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        base, ref = sync.get(r["device"]), sb3.get(r["device"])
        x_sync = f"{_rate_x(r, base):.2f}" if base and r["kind"] == "wcrl" else "-"
        x_sb3 = f"{ref['wall_s'] / r['wall_s']:.2f}" if ref else "-"
        x_sb3_rate = f"{_rate_x(r, ref):.2f}" if ref and r["kind"] == "wcrl" else "-"
        dev = r["device"] if r["device"] == "cpu" else f"{r['device']} ({r['device_name']})"
        cpu = f"{r['cpu_s']:.0f}" + (f" + {r['cpu_s_workers']:.0f}" if r.get("cpu_s_workers", 0) >= 0.5 else "")
        lines.append(f"| {_label(r)} | {dev} | {r['wall_s']:.1f} | {_fixed_s(r):.1f} | {r['learn_steps_per_s']:.0f} "
                     f"| {r['updates_per_s']:.1f} | {x_sync} | {x_sb3} | {x_sb3_rate} | {cpu} |")
    return "\n".join(lines) + "\n"


def verdicts(results: list[dict]) -> list[str]:
    out = []
    by = {(r["kind"], r["mode"], r["device"]): r for r in results}
    for (kind, mode, device), r in by.items():
        base = by.get(("wcrl", "sync", device))
        if kind == "wcrl" and mode == "async" and base:
            x = _rate_x(r, base)
            ok = "PASS" if x >= ASYNC_TARGET else "FAIL"
            out.append(f"{ok}: async on {device} at {x:.2f} x the sync loop's env steps/s (target >= {ASYNC_TARGET} x on 2 cores; "
                       f"this machine has {_cores()})")
        ref = by.get(("sb3", "sb3", device))
        if kind == "wcrl" and ref:
            x = ref["wall_s"] / r["wall_s"]
            target = f" (target >= {SB3_TARGET} x)" if device == "cpu" else ""
            ok = ("PASS: " if x >= SB3_TARGET else "FAIL: ") if device == "cpu" else ""
            out.append(f"{ok}{mode} on {device}: SB3 takes {x:.2f} x the wall-clock{target}; over the learning phase "
                       f"{_rate_x(r, ref):.2f} x SB3's env steps/s (start-up and warm-up "
                       f"{_fixed_s(r):.0f} s against SB3's {_fixed_s(ref):.0f} s)")
    return out


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20_000, help="env steps per variant")
    ap.add_argument("--modes", default="sync,async,multi", help="comma-separated train.collector modes")
    ap.add_argument("--devices", default="cpu", help="comma-separated: cpu, cuda, cuda:N, auto (= cpu, and cuda when present)")
    ap.add_argument("--no-sb3", action="store_true", help="skip Stable-Baselines3")
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--frames", type=int, default=64, help="train.frames_per_batch")
    ap.add_argument("--init-random", type=int, default=5000)
    ap.add_argument("--utd", type=float, default=0.25)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--buffer", type=int, default=1_000_000)
    ap.add_argument("--workers", type=int, default=None, help="train.collector_workers for multi (default: the cores less one)")
    ap.add_argument("--eval", action="store_true", help="keep wcrl's final in-training evaluation")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads of the learner: train.torch_threads for wcrl, torch.set_num_threads for SB3")
    ap.add_argument("--out", type=Path, default=None, help="also write the table as Markdown here")
    ap.add_argument("--note", default=None, help="a sentence written under the table (e.g. what else ran on the machine)")
    ap.add_argument("--child", choices=("wcrl", "sb3"), help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="sync", help=argparse.SUPPRESS)
    ap.add_argument("--device", default="cpu", help=argparse.SUPPRESS)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for the env (and wcrl), e.g. world=arena")
    a = ap.parse_args(argv)

    if a.child:
        res = child_wcrl(a) if a.child == "wcrl" else child_sb3(a)
        print(TAG + json.dumps(res), flush=True)
        return [res]

    import torch

    devices: list[str] = []
    for d in a.devices.split(","):
        d = d.strip()
        if d == "auto":
            devices += ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
        elif d:
            devices.append(d)
    devices = list(dict.fromkeys(devices))
    if any(d.startswith("cuda") for d in devices) and not torch.cuda.is_available():
        raise SystemExit("--devices names cuda but PyTorch sees no GPU")
    sb3 = not a.no_sb3
    if sb3:
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            print("stable-baselines3 not installed (pip install 'wcrl[bench]'): skipping SB3")
            sb3 = False
    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    results = []
    for device in devices:
        for mode in modes:
            r = _run_child("wcrl", mode, device, a)
            results.append(r)
            print(f"wcrl {mode:5s} {device}: wall {r['wall_s']:.1f} s, {r['learn_steps_per_s']:.0f} env steps/s, "
                  f"{r['updates_per_s']:.1f} updates/s ({r['updates']} updates)", flush=True)
        if sb3:
            r = _run_child("sb3", "sb3", device, a)
            results.append(r)
            print(f"SB3        {device}: wall {r['wall_s']:.1f} s, {r['learn_steps_per_s']:.0f} env steps/s, "
                  f"{r['updates_per_s']:.1f} updates/s ({r['updates']} updates)", flush=True)
    md = table(results, a)
    print()
    print(md)
    for line in verdicts(results):
        print(line)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(md)
        print(f"wrote {a.out}")
    return results


if __name__ == "__main__":
    main()
