# Issue 45, deliverable 1: the paper's matched-budget comparison in RL, with a teacher that errs.
# PL (K = 4), BT-Kwise (K = 4) and BT-Pairwise, M = 4, on the paper's three tasks, 100,000 steps,
# seeds 0-4 (45 runs), plus RL-VLM-F on Drawer Open for seeds 0-2 (3 runs): 48 runs.
#
# * The `paper` preset as it is (varied starts: env.init_states = random, env.hand_init =
#   rl-vlm-f, eval.starts = varied, 20 graded evaluation episodes every 10,000 steps), with the
#   one CPU concession of sweeps/varied.yaml: 64x64 frames for the teacher and the reward CNN.
#   A default the preset changes later (say a faster one from benchmarks/paper_run.py) changes
#   the runs' config.json: runs already made then differ, and the sweep refuses to mix them.
# * Teacher: the simulated teacher that samples each answer from Plackett-Luce with
#   teacher.beta = 5 over true progress (the label-efficiency study's PL-stochastic teacher; it
#   agreed with the true order on about 80 % of pairs). It never ties, so prompt cues and
#   teacher.ties do not apply. Its agreement on the frames it was shown is each run's
#   summary.json label_pairwise_accuracy, and the report's "teacher's agreement" table.
# * reward.logit_scale = 10 for every method, not only PL: the scale multiplies the scores in
#   every likelihood, Bradley-Terry's too (reward.logit_scale's docstring, docs/reward.md,
#   rankrl.reward.trainer.query_loss), and the tanh bound that it relieves is the same for both
#   losses. The methods then differ only in their labels and loss, as in the paper.
# * RL-VLM-F on one task only: under this teacher its labels, reward and policy are
#   BT-Pairwise's at the same seed, with twice the requests (docs/teachers.md, "RL-VLM-F under the
#   simulated teacher"; tests/feedback/test_rlvlmf_vs_bt_pairwise.py). Its three runs show the
#   pipeline end to end, with 2 M = 8 requests per feedback iteration (1,456 per run), and should
#   reproduce drawer-open/bt-pairwise-m4/seed0-2 exactly.
# * Blocks are ordered so that seeds 0-2 of every cell come first (paired tests need matched seeds).
#   rankrl sweep sweeps/compare-beta5.yaml --dry-run        # the runs and their requests
#   rankrl sweep sweeps/compare-beta5.yaml --workers 2       # about 2 h per run on one core
#   rankrl report runs/compare-beta5 --out results/compare-beta5/report   # docs/report.md
name: compare-beta5
description: "PL vs BT-Kwise (K=4) vs BT-Pairwise, M=4, simulated teacher with beta=5, the paper preset, 100k steps, seeds 0-4"
preset: paper
out: runs/compare-beta5   # shared with ablation-m1-beta5.yaml: one report covers both
overrides:
  teacher.kind: sim
  teacher.beta: 5
  env.image_size: 64
  reward.image_size: 64
  reward.logit_scale: 10
grid:
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}, {method: bt-kwise, k: [4]}, bt-pairwise], m: 4, seeds: [0, 1, 2]}
  - {tasks: [drawer-open], methods: [rl-vlm-f], m: 4, seeds: [0, 1, 2]}
  - {tasks: [drawer-open, door-close, button-press], methods: [{method: pl, k: [4]}, {method: bt-kwise, k: [4]}, bt-pairwise], m: 4, seeds: [3, 4]}
resources:
  num_cpus: 1
  num_gpus: 0
max_retries: 2
