# The one-factor diagnosis from varied starts (issue 43, docs/learning.md section 9): Drawer Open at
# quickstart sizes (SAC 2x256, batch 256, 4 warm-up iterations), 40,000 steps, 10 evaluation
# episodes every 5,000 steps, each from its own object start (eval.starts = varied).  The base is
# a fresh object position from Meta-World's range at every reset with RL-VLM-F's hand start next
# to the handle; each factor is one --set on top of it, into its own --out directory:
#   rankrl sweep sweeps/diagnose-varied.yaml --only 'drawer-open/oracle/seed0' --out runs/diagnose-varied/base
#   rankrl sweep sweeps/diagnose-varied.yaml --out runs/diagnose-varied/metaworld-hand --set env.hand_init=metaworld
name: diagnose-varied
description: "Drawer Open from varied starts, quickstart sizes, 40k steps: Oracle and PL (sim, K=4, M=4)"
preset: quickstart
out: runs/diagnose-varied/base
overrides:
  env.init_states: random
  env.hand_init: rl-vlm-f
  eval.starts: varied
  loop.total_steps: 40000
  # the quickstart sizes these runs were published at (the preset has since moved to 2x128, scale 10)
  sac.hidden: [256, 256]
  reward.logit_scale: 1.0
  loop.buffer_capacity: 40000
grid:
  - {tasks: [drawer-open], methods: [oracle], seeds: [0, 1, 2]}
  - {tasks: [drawer-open], methods: [{method: pl, k: [4]}], m: 4, seeds: [0, 1, 2], overrides: {reward.logit_scale: 10}}
resources:
  num_cpus: 1
  num_gpus: 0
