# Reproduce the paper's headline cells with the simulated teacher on a CPU (issue 11, results/reproduce):
# the Oracle and PL (rational simulated teacher, K = 4, M = 4) on the paper's three tasks,
# 100,000 steps each, with the paper's SAC (3x256, batch 512), 18 warm-up iterations and
# 20 evaluation episodes every 10,000 steps.  The one CPU concession: the reward CNN sees
# 64x64 frames (the paper: 300x300), rendered at that size, the same for every run.
# PL's likelihood sees the tanh scores times reward.logit_scale = 10 (the paper's formula: 1).
# With 1, a teacher that never errs drives every pressed-button frame to tanh's bound and
# the reward stops telling a half press from a full one (docs/reward.md, "The likelihood's
# scale"; docs/learning.md section 5).  The Oracle learns no reward, so its runs keep 1.
# Blocks are ordered by seed, so seed 0 of every cell finishes before seed 1 starts.
#   rankrl sweep sweeps/reproduce.yaml --workers 2        # about 1-2 h per run on one core
#   rankrl report runs/reproduce --out results/reproduce/report
name: reproduce
description: "Oracle and PL (sim teacher, K=4, M=4) on Drawer Open, Door Close, Button Press, 100k steps"
preset: paper
out: runs/reproduce
overrides:
  teacher.kind: sim
  env.image_size: 64
  reward.image_size: 64
  # the fixed start these runs were published with (the paper preset moved to varied starts)
  env.init_states: fixed
  env.hand_init: rl-vlm-f
  eval.starts: training
grid:
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [0]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [0], overrides: {reward.logit_scale: 10}}
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [1]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [1], overrides: {reward.logit_scale: 10}}
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [2]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [2], overrides: {reward.logit_scale: 10}}
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
