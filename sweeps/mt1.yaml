# Beyond the paper: Meta-World's own randomised starts (its MT1 benchmark: every episode starts
# from one of 50 object positions drawn with the run's seed) instead of the paper preset's
# fixed start.  The same cells as sweeps/reproduce.yaml: the Oracle and PL (simulated
# rational teacher, K = 4, M = 4), 100,000 steps, paper SAC, reward CNN at 64x64, and
# PL's reward.logit_scale = 10 as there (docs/learning.md section 5).
#   rankrl sweep sweeps/mt1.yaml --workers 2
name: mt1
description: "Oracle and PL (sim, K=4, M=4) from Meta-World's MT1 starts, 100k steps"
preset: paper
out: runs/mt1
overrides:
  teacher.kind: sim
  env.init_states: mt1
  env.hand_init: metaworld
  eval.starts: training   # as published: evaluated from the same MT1 pool
  env.image_size: 64
  reward.image_size: 64
grid:
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [0]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [0], overrides: {reward.logit_scale: 10}}
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [1]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [1], overrides: {reward.logit_scale: 10}}
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [2]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [2], overrides: {reward.logit_scale: 10}}
  # a fourth and fifth Oracle seed where it and SB3 are closest to chance (docs/learning.md section 6)
  - {tasks: [drawer-open], methods: [oracle], seeds: [3, 4]}
  # a fourth Oracle seed on Door Close, where the preset's ratio to SB3 was 0.88x over three
  - {tasks: [door-close], methods: [oracle], seeds: [3]}
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
