#!/usr/bin/env bash
# The GPU checks of issue 7 in one call, on a machine with a CUDA GPU and rankrl installed:
# the CUDA tests (CUDA graphs = eager, no host sync), then every benchmark at full size,
# which rewrites benchmarks/results.md with the card's name and numbers.
#
#   bash benchmarks/gpu.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python - <<'PY'
import sys, torch
if not torch.cuda.is_available():
    sys.exit("benchmarks/gpu.sh: no CUDA GPU visible to torch (torch " + torch.__version__ + ")")
print("GPU:", torch.cuda.get_device_name(0), "| torch", torch.__version__, "| CUDA", torch.version.cuda)
PY
python -m pytest -q tests/rl/test_sac_cuda.py
python -m rankrl bench
