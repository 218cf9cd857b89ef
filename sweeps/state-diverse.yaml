# The paper's appendix on query sampling ("Effect of State-Diverse Sampling" and
# "Effect of Increasing the Number of Feedback Groups"), PL with K = 3, seeds 0-2:
#   Drawer Open, M = 1: uniform vs state-diverse sampling;
#   Door Close, state-diverse sampling: M = 1 vs M = 5.
# The uniform Drawer Open runs are ablation-m1.yaml's PL M = 1 runs (same ids, same directory).
name: state-diverse
description: "PL K=3: state-diverse vs uniform sampling (Drawer Open, M=1); M=1 vs M=5 (Door Close, state-diverse)"
preset: paper
out: runs/paper
overrides:
  teacher.kind: openai
  teacher.model: gpt-5.6-luna
  teacher.image_detail: original
grid:
  - tasks: [drawer-open]
    seeds: [0, 1, 2]
    methods:
      - {method: pl, k: 3, m: 1, sampling: [uniform, state-diverse]}
  - tasks: [door-close]
    seeds: [0, 1, 2]
    methods:
      - {method: pl, k: 3, m: [1, 5], sampling: state-diverse}
resources:
  num_cpus: 2
  num_gpus: 0.25
max_retries: 2
