# A tiny sweep for tests and smoke checks: 2 very short runs (PL and BT-Pairwise) on CartPole
# with the simulated teacher, a few seconds each on a CPU.
#   rankrl sweep sweeps/ci-tiny.yaml --backend local --workers 2 --out /tmp/ci-tiny
name: ci-tiny
preset: quickstart
out: runs/ci-tiny
overrides:
  teacher.kind: sim
  loop.total_steps: 1000
  loop.steps_per_iteration: 250
  loop.warmup_iterations: 1
  loop.buffer_capacity: 2000
  loop.candidate_pool: 64
  env.image_size: 48
  reward.image_size: 48
  reward.epochs: 2
  reward.ensemble_size: 1
  sac.batch_size: 64
  sac.updates_per_step: 0.1
  sac.hidden: [64, 64]
  eval.every_iterations: 2
  eval.episodes: 1
  log.checkpoint_every: 2
  log.video_every: 0
  log.tensorboard: false
  sac.device: cpu
  reward.device: cpu
grid:
  tasks: [cartpole]
  m: 2
  seeds: [0]
  methods:
    - {method: pl, k: 3}
    - bt-pairwise
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 1
