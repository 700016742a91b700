"""Export a trained policy for the onboard computer (Sec. 4.6) and time it at batch 1.

    python scripts/export_policy.py --checkpoint policies/sac_wst/policy.pt --out exported/sac_wst

Writes ``DIR/policy.ts`` (TorchScript), ``DIR/policy.onnx`` (ONNX, opset 17, dynamic batch axis)
and ``DIR/policy_io.json`` (observation layout and action scaling), checks that both reproduce the
TorchRL deterministic policy on a short rollout, and prints the per-command latency (p50 / p99 at
batch 1) of the TorchRL policy, the TorchScript module and the onnxruntime session as a Markdown
table (also written to ``DIR/latency.md``).
"""
from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from wcrl.export import OnnxPolicy, latency, load_for_export, save_onnx, save_torchscript, write_io


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, default=1000, help="timed calls per runtime")
    ap.add_argument("--check-steps", type=int, default=50, help="rollout steps for the equivalence check (0: skip)")
    ap.add_argument("--threads", type=int, default=1, help="torch / onnxruntime threads")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    mod, env, policy, cfg = load_for_export(args.checkpoint)
    try:
        n = int(env.observation_spec["observation"].shape[-1])
        ts_path = save_torchscript(mod, out / "policy.ts")
        onnx_path = save_onnx(mod, n, out / "policy.onnx")
        write_io(env, cfg, out / "policy.onnx", out / "policy_io.json")
        ts = torch.jit.load(str(ts_path))
        ort = OnnxPolicy(onnx_path, threads=args.threads)

        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            if args.check_steps > 0:
                td = env.rollout(args.check_steps, policy, break_when_any_done=False)
                obs = td["observation"].reshape(-1, n)
                ref = mod(obs)
                err_ts = float((ts(obs) - ref).abs().max())
                err_onnx = float(np.abs(ort(obs) - ref.numpy()).max())
                print(f"equivalence on {obs.shape[0]} rollout observations: max |ts - torch| {err_ts:.2e}, "
                      f"max |onnx - torch| {err_onnx:.2e}")
            td1 = env.reset()
            obs1 = td1["observation"].reshape(1, n).clone()
            obs1_np = obs1.numpy()
            rows = {
                "TorchRL policy (TensorDict)": latency(lambda td: policy(td.clone(False)), td1, args.samples),
                "TorchScript": latency(ts, obs1, args.samples),
                "onnxruntime (CPU, %d thread)" % args.threads: latency(ort, obs1_np, args.samples),
            }
    finally:
        env.close()

    lines = [f"Policy `{args.checkpoint}` ({cfg.algo.name}, observation {n} values), batch 1, {args.samples} calls, "
             f"{args.threads} thread(s), {platform.processor() or platform.machine()}, torch {torch.__version__}:", "",
             "| runtime | p50 [ms] | p99 [ms] |", "|---|---|---|"]
    lines += [f"| {k} | {v['p50_ms']:.4f} | {v['p99_ms']:.4f} |" for k, v in rows.items()]
    table = "\n".join(lines)
    (out / "latency.md").write_text(table + "\n")
    print(table)
    print(f"wrote {ts_path}, {onnx_path}, {out / 'policy_io.json'}")
    return rows


if __name__ == "__main__":
    main()
