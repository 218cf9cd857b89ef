# Issue 45, deliverable 3: the paper's feedback-budget ablation with the teacher of
# sweeps/compare-beta5.yaml. PL and BT-Kwise, K = 3, one ranking query per feedback iteration
# (M = 1), Drawer Open, seeds 0-4: 10 runs of 100,000 steps.
#
# Everything else is compare-beta5.yaml's (the `paper` preset as it is, 64x64 frames, the
# simulated teacher with teacher.beta = 5, reward.logit_scale = 10 for both losses; its header
# says why), and the runs go to the same directory, so one report holds the ablation beside the
# M = 4 cells it is compared with (the paper: PL at M = 1 against BT-Pairwise and RL-VLM-F at M = 4).
# Each run asks 182 queries of 1 call each: 200 iterations - 18 of warm-up, times M = 1. The paper's
# 182, 728 and 1,456 calls are PL (M = 1), BT-Pairwise (M = 4) and RL-VLM-F (M = 4, 2 calls a query).
#   rankrl sweep sweeps/ablation-m1-beta5.yaml --dry-run
#   rankrl sweep sweeps/ablation-m1-beta5.yaml --workers 2
#   rankrl report runs/compare-beta5 --out results/compare-beta5/report \
#       --compare "pl-k3-m1 vs bt-pairwise-m4 @ablation" --compare "pl-k3-m1 vs rl-vlm-f-m4 @ablation"
name: ablation-m1-beta5
description: "Drawer Open, K=3, M=1: PL and BT-Kwise, simulated teacher with beta=5, the paper preset, 100k steps, seeds 0-4"
preset: paper
out: runs/compare-beta5
overrides:
  teacher.kind: sim
  teacher.beta: 5
  env.image_size: 64
  reward.image_size: 64
  reward.logit_scale: 10
grid:
  tasks: [drawer-open]
  k: 3
  m: 1
  seeds: [0, 1, 2, 3, 4]
  methods: [pl, bt-kwise]
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
