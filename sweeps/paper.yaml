# The paper's main grid (Results, "Primary Method Comparison at M=4"):
# 3 tasks x ({PL, BT-Kwise} x K in {3, 4, 5} + BT-Pairwise + RL-VLM-F + Oracle), M = 4, seeds 0-4
# = 135 runs of 100,000 environment steps with GPT-5.6 Luna as the teacher.
#   rankrl sweep sweeps/paper.yaml --dry-run                      # runs, requests, tokens, cost
#   rankrl sweep sweeps/paper.yaml --backend ray --address auto   # on a Ray cluster
#   rankrl sweep sweeps/paper.yaml --set teacher.kind=sim --out runs/paper-sim   # simulated teacher
name: paper
description: "Primary comparison: PL vs BT-Kwise at K in {3,4,5}, pairwise baselines and Oracle, M=4"
preset: paper
out: runs/paper          # shared with ablation-m1.yaml and state-diverse.yaml: common runs are trained once
overrides:
  teacher.kind: openai
  teacher.model: gpt-5.6-luna
  teacher.image_detail: original
grid:
  tasks: [drawer-open, door-close, button-press]
  m: 4
  seeds: [0, 1, 2, 3, 4]
  methods:
    - {method: pl, k: [3, 4, 5]}
    - {method: bt-kwise, k: [3, 4, 5]}
    - bt-pairwise
    - rl-vlm-f
    - oracle
resources:
  num_cpus: 2
  num_gpus: 0.25         # four runs share one GPU (the paper used one RTX 3090); --num-gpus 0 on CPU-only machines
max_retries: 2
