#!/usr/bin/env bash
# The GPU checks of issues 7 and 44 in one call, on a machine with a CUDA GPU and rankrl installed:
# the CUDA tests (CUDA graphs = eager, no host sync), the paper run at the paper's 300x300
# reward on the GPU (benchmarks/paper_run.py), then every benchmark at full size, which
# rewrites benchmarks/results.md with the card's name and numbers; last, the paper run's projection.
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
paper_run="$(mktemp)"
trap 'rm -f "$paper_run"' EXIT
python benchmarks/paper_run.py --quick --device cuda --reward-size 300 | tee "$paper_run"
python -m rankrl bench
echo "paper run on one GPU, 300x300 reward: $(tail -n 1 "$paper_run")"
