# rankrl's SAC against Stable-Baselines3's without the paper's warm-up (docs/learning.md section 7):
# the Oracle from the fixed start, the reproduction's settings (paper sizes, 64^2 frames) but no
# warm-up iterations, 12,000 steps, 20 evaluation episodes every 2,000 steps (4 iterations), so
# that the first success is located to 2k steps rather than 10k.
#   rankrl sweep sweeps/fixed-nowarmup.yaml
#   python benchmarks/oracle_vs_sb3.py --ours runs/fixed-nowarmup/button-press/oracle/seed*
# The same runs with every SB3 option rankrl has, and SB3's 100 random first steps, go to
# runs/fixed-nowarmup-sb3-all; docs/learning.md section 7 gives the command with its --set flags.
name: fixed-nowarmup
description: "Oracle from the fixed start without warm-up, 12k steps, evaluated every 2k: SAC against SB3's"
preset: paper
out: runs/fixed-nowarmup
overrides:
  teacher.kind: sim
  env.image_size: 64
  reward.image_size: 64
  # the fixed start these runs were published with (the paper preset moved to varied starts)
  env.init_states: fixed
  env.hand_init: rl-vlm-f
  eval.starts: training
  loop.total_steps: 12000
  loop.warmup_iterations: 0
  eval.every_iterations: 4
grid:
  - {tasks: [button-press], methods: [oracle], seeds: [0, 1, 2, 3, 4, 5, 6, 7]}
  - {tasks: [drawer-open], methods: [oracle], seeds: [0, 1, 2, 3, 4, 5]}
resources:
  num_cpus: 1
  num_gpus: 0
