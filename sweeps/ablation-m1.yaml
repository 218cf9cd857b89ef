# The paper's feedback-budget ablation (Results, "Effects of Feedback Budget"):
# Drawer Open, K = 3, M in {1, 4}, PL and BT-Kwise, seeds 0-4 (20 runs).
# The M = 4 runs are the same runs as in paper.yaml (same ids, same output directory), so
# after the main sweep only the 10 M = 1 runs are new.
name: ablation-m1
description: "Drawer Open, K=3: one ranking query per iteration (M=1) against M=4"
preset: paper
out: runs/paper
overrides:
  teacher.kind: openai
  teacher.model: gpt-5.6-luna
  teacher.image_detail: original
grid:
  tasks: [drawer-open]
  k: 3
  m: [1, 4]
  seeds: [0, 1, 2, 3, 4]
  methods: [pl, bt-kwise]
resources:
  num_cpus: 2
  num_gpus: 0.25
max_retries: 2
