# The paper's headline cells from varied starts (issue 43, results/varied): the Oracle and PL
# (rational simulated teacher, K = 4, M = 4) on the paper's three tasks, 100,000 steps, the
# paper preset as it is: its SAC (3x256, batch 512), 18 warm-up iterations, a fresh object
# position from Meta-World's range at every reset with RL-VLM-F's hand start, and 20
# evaluation episodes every 10,000 steps, each from its own start (eval.starts = varied), so an
# evaluation can say 90 %.  The one CPU concession, as in sweeps/reproduce.yaml: the reward CNN
# sees 64x64 frames (the paper: 300x300).  PL's likelihood uses reward.logit_scale = 10 as in the
# published PL runs (docs/learning.md section 5).  Blocks are ordered so that the Drawer Open
# Oracle, the protocol's open question, comes first, then seed by seed.
#   rankrl sweep sweeps/varied.yaml --workers 2        # about 1.5-2.5 h per run on one core
#   rankrl report results/varied --out results/varied/report
name: varied
description: "Oracle and PL (sim teacher, K=4, M=4) from varied starts, the paper preset, 100k steps, seeds 0-4"
preset: paper
out: runs/varied
overrides:
  teacher.kind: sim
  env.image_size: 64
  reward.image_size: 64
grid:
  - {tasks: [drawer-open], methods: [oracle], seeds: [0, 1, 2]}
  - {tasks: [drawer-open], methods: [{method: pl, k: [4]}], m: 4, seeds: [0, 1, 2], overrides: {reward.logit_scale: 10}}
  - {tasks: [door-close, button-press], methods: [oracle], seeds: [0, 1, 2]}
  - {tasks: [door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [0, 1, 2], overrides: {reward.logit_scale: 10}}
  - {tasks: [drawer-open, door-close, button-press], methods: [oracle], seeds: [3, 4]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}], m: 4, seeds: [3, 4], overrides: {reward.logit_scale: 10}}
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
