# One factor at a time on Drawer Open (docs/learning.md): the Oracle at quickstart sizes
# (SAC 2x256, batch 256, 4 warm-up iterations), 40,000 steps, 10 evaluation episodes every
# 5,000 steps, seed 0.  scripts/diagnose.sh runs each factor into its own directory:
#   rankrl sweep sweeps/diagnose-drawer.yaml --out runs/diagnose/<factor> --set <field>=<value> ...
name: diagnose-drawer
description: "Drawer Open Oracle, quickstart sizes, 40k steps: the base of the one-factor diagnosis"
preset: quickstart
out: runs/diagnose/base
overrides:
  env.init_states: fixed
  env.hand_init: rl-vlm-f
  eval.starts: training
  loop.total_steps: 40000
  # the quickstart sizes these runs were published at (the preset has since moved to 2x128, scale 10)
  sac.hidden: [256, 256]
  reward.logit_scale: 1.0
grid:
  tasks: [drawer-open]
  methods: [oracle]
  seeds: [0]
resources:
  num_cpus: 1
  num_gpus: 0
