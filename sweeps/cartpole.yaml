# The paper's sanity check (appendix "CartPole"): PL and BT-Kwise with K = 4 and M = 3,
# 7,500 warm-up steps (15 iterations) then 42,500 steps of feedback, here with the
# simulated teacher and the reward CNN at 64x64.  The paper reports 100 % success for both.
#   rankrl sweep sweeps/cartpole.yaml --workers 2
name: cartpole
description: "CartPole sanity check: PL and BT-Kwise, K=4, M=3, 50k steps (15 warm-up iterations)"
preset: paper
out: runs/cartpole
overrides:
  teacher.kind: sim
  env.init_states: random     # CartPole's classic initial-state distribution
  env.image_size: 64
  reward.image_size: 64
  loop.total_steps: 50000
  loop.warmup_iterations: 15
grid:
  tasks: [cartpole]
  methods: [{method: pl, k: [4]}, {method: bt-kwise, k: [4]}]
  m: 3
  seeds: [0, 1]
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
