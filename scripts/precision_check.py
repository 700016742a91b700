"""How far bf16 matmuls (``train.matmul_precision=medium``) move the SAC gradients, next to minibatch noise.

On a real run's state and replay buffer (a checkpoints folder holding ``last.pt`` and ``buffer/``,
written with ``train.save_buffer=true``), for a few pairs of minibatches (X, Y): the losses and the
per-group gradients of X at ``highest`` (fp32) and ``medium`` (bf16 matmuls, fp32 accumulation), same
noise draws; prints the relative error and cosine of medium vs highest, and, for scale, the same
figures between the fp32 gradients of X and of another minibatch Y. The run folder is not touched
(the checkpoint and buffer are copied to a temp folder first).

    python scripts/precision_check.py outputs/train/<run>/checkpoints [--pairs 8]
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
from pathlib import Path

import torch
from omegaconf import OmegaConf

from wcrl.algos import param_groups
from wcrl.checkpoint import load_checkpoint
from wcrl.train import Trainer


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoints", type=Path, help="a run's checkpoints folder with last.pt and buffer/")
    ap.add_argument("--pairs", type=int, default=8)
    args = ap.parse_args(argv)
    src = args.checkpoints
    if not (src / "last.pt").exists() or not (src / "buffer").is_dir():
        raise SystemExit(f"{src}: needs last.pt and buffer/ (train with train.save_buffer=true)")
    tmp = Path(tempfile.mkdtemp())
    (tmp / "checkpoints").mkdir()
    shutil.copy(src / "last.pt", tmp / "checkpoints" / "last.pt")
    shutil.copytree(src / "buffer", tmp / "checkpoints" / "buffer")
    cfg = OmegaConf.create(load_checkpoint(tmp / "checkpoints" / "last.pt")["config"])
    cfg.train.save_buffer, cfg.train.resume, cfg.train.num_envs = True, "auto", 1
    tr = Trainer(cfg, tmp)
    loss, groups = tr.loss, param_groups(tr.loss)

    def grads(batch, precision):
        torch.set_float32_matmul_precision(precision)
        torch.manual_seed(0)  # same noise draws for both precisions
        out = loss(batch.clone())
        for p in loss.parameters():
            p.grad = None
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        g = {n: torch.cat([p.grad.reshape(-1) for p in ps if p.grad is not None]) for n, ps in groups.items()}
        return g, {k: float(v.detach()) for k, v in out.items() if k.startswith("loss_")}

    def rel(a, b):
        return float((a - b).norm() / b.norm())

    def cos(a, b):
        return float(torch.nn.functional.cosine_similarity(a, b, 0))

    try:
        torch.manual_seed(123)
        pairs = [(tr.buffer.sample(), tr.buffer.sample()) for _ in range(args.pairs)]
        rows, dq = [], []
        for x, y in pairs:
            gh, lh = grads(x, "highest")
            gm, lm = grads(x, "medium")
            gy, _ = grads(y, "highest")
            dq.append(lm["loss_qvalue"] / lh["loss_qvalue"] - 1)
            rows += [(n, rel(gm[n], gh[n]), cos(gm[n], gh[n]), rel(gy[n], gh[n]), cos(gy[n], gh[n])) for n in gh]
    finally:
        torch.set_float32_matmul_precision("highest")
        tr.close()
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"step {tr.step}, buffer {len(tr.buffer)}, {args.pairs} minibatch pairs of {cfg.train.batch_size} (medians)")
    print(f"loss_qvalue medium / highest - 1: {statistics.median(dq):+.3%}")
    out = {}
    for n in groups:
        r = [x[1:] for x in rows if x[0] == n]
        med = [statistics.median(c[i] for c in r) for i in range(4)]
        out[n] = med
        print(f"{n:24s} medium vs highest: rel err {med[0]:.3f}, cos {med[1]:.4f} | another minibatch: "
              f"rel diff {med[2]:.3f}, cos {med[3]:.3f}")
    return out


if __name__ == "__main__":
    main()
