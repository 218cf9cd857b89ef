# Issue 44's parity test for bfloat16: the Drawer Open cells of sweeps/varied.yaml, seeds 0-2,
# with bfloat16 products in SAC (sac.matmul_precision = medium) and in relabelling
# (reward.inference_precision = bfloat16), everything else as there.  Each run pairs with the
# float32 run of the same id in results/varied; bfloat16 may become the default only where the
# success curves and the reward's tau agree within the float32 runs' seed-to-seed spread
# (docs/sac.md, "Matmul precision"; docs/performance.md).  benchmarks/paper_run.py projects
# these settings at 69 min (PL) and 32 min (Oracle) on 2 cores, against 101.5 and 85.1 at float32.
#   rankrl sweep sweeps/parity-bf16.yaml --workers 2
#   rankrl report results/parity-bf16 --out runs/parity-report   # then seed by seed against results/varied's report
name: parity-bf16
description: "Drawer Open Oracle and PL of sweeps/varied.yaml, seeds 0-2, with bfloat16 SAC products and relabelling"
preset: paper
out: runs/parity-bf16
overrides:
  teacher.kind: sim
  env.image_size: 64
  reward.image_size: 64
  sac.matmul_precision: medium
  reward.inference_precision: bfloat16
grid:
  - {tasks: [drawer-open], methods: [oracle], seeds: [0, 1, 2]}
  - {tasks: [drawer-open], methods: [{method: pl, k: [4]}], m: 4, seeds: [0, 1, 2], overrides: {reward.logit_scale: 10}}
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
