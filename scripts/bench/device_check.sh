#!/usr/bin/env bash
# Issue 19's GPU update benchmark in one call of the device tool (docs/performance.md, "GPU").
#
#   bash scripts/bench/device_check.sh --fetch   # here, once per session: the cp312 wheels the device image lacks
#                                                #   (torchrl, tensordict, Stable-Baselines3, gymnasium, OmegaConf and
#                                                #   their small dependencies, ~6 MB) into .whl/ (git-ignored)
#   bash scripts/bench/device_check.sh           # on the device: run(command=..., carry=[".whl"], timeout_s=480)
#
# On the device machine (Python 3.12 with a CUDA PyTorch) it installs those wheels and wcrl itself into
# /tmp/site, prints the card and the versions, and runs scripts/bench/bench_sac.py --device cuda: SAC updates/s
# of wcrl's training step against Stable-Baselines3 on the same card, written to $OUT/bench_sac_cuda.md (copy it
# to docs/results/). bench_sac imports no simulator (tests/test_fast_sac.py checks it): PyBullet has only an 80 MB
# source archive for Python 3.12 in the registry, over the tool's 64 MiB carry, so the simulator-bound checks
# (bench_train.py, train.device=cuda end to end, the CUDA tests of tests/test_collection.py) are not in this script.
set -euo pipefail
cd "$(dirname "$0")/../.."
WHEELS=(torchrl==0.14.1 tensordict==0.14.3 stable-baselines3==2.9.2 gymnasium==1.4.0 farama-notifications==0.0.6
        pyvers==0.2.3 hoptorch==0.1.4 orjson==3.13.0 omegaconf==2.3.1)
if [[ "${1:-}" == "--fetch" ]]; then
    mkdir -p .whl
    grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
        --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
        -d .whl "${WHEELS[@]}"
    python3 -m pip wheel -q --no-deps -w .whl antlr4-python3-runtime==4.9.3  # OmegaConf's parser: a source archive, pure Python
    ls -l .whl
    exit 0
fi
ls .whl/*.whl > /dev/null || { echo "no .whl/: run 'bash scripts/bench/device_check.sh --fetch' here first and carry .whl" >&2; exit 2; }
OUT=${OUT:-/tmp/device_check}
mkdir -p "$OUT"
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl
python3 -m pip install -q --no-index --no-deps --no-build-isolation --no-compile --no-cache-dir --target /tmp/site .
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$OUT/gpu.txt"
python3 -c "import torch, torchrl, tensordict; print('torch', torch.__version__, 'torchrl', torchrl.__version__, \
'tensordict', tensordict.__version__, torch.cuda.get_device_name())" | tee -a "$OUT/gpu.txt"
python3 scripts/bench/bench_sac.py --device cuda --repeats 5 --out "$OUT/bench_sac_cuda.md" 2>&1 | tee "$OUT/bench_sac_cuda.log"
