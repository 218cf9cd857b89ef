#!/usr/bin/env bash
# The one-factor diagnosis of docs/learning.md: the Drawer Open Oracle from the paper's SAC
# options towards Stable-Baselines3's, one change at a time, each in runs/diagnose/<factor>.
# Rerunning skips finished runs and resumes unfinished ones.
#   bash scripts/diagnose.sh            # all factors, one after another (about 15 min each on a free core)
#   bash scripts/diagnose.sh mse no-clip                # only these
#   bash scripts/diagnose.sh mt1-starts+alpha-sb3       # factors joined by + apply together
#   bash scripts/diagnose.sh --print mse                # print the sweep commands, run nothing
set -euo pipefail -o noglob  # the factors' [-20,2] is a value, not a file pattern
cd "$(dirname "$0")/.."
declare -A FACTORS=(
  [base]=""
  [scale-none]="--set loop.reward_scale=none"
  [random-starts]="--set env.init_states=random"
  [mt1-starts]="--set env.init_states=mt1"
  [no-clip]="--set sac.target_q_clip=1e9 --set loop.reward_scale=none"
  [mse]="--set sac.huber=false"
  [target-every-step]="--set sac.target_update_every=1"
  [alpha-sb3]="--set sac.init_alpha=1.0 --set sac.alpha_lr=3e-4"
  [no-critic-reset]="--set loop.critic_reset=false"
  [no-warmup]="--set loop.warmup_iterations=0"
  [step-updates]="--set loop.update_schedule=step"
  [no-grad-clip]="--set sac.grad_clip=1e9"
  [sb3-actor]="--set sac.log_std_squash=clamp --set sac.log_std_bounds=[-20,2]"
)
# every SB3 default at once: no clip on unscaled rewards, MSE, target every step, its alpha, no PEBBLE warm-up or reset
FACTORS[sb3-options]="${FACTORS[no-clip]} ${FACTORS[mse]} ${FACTORS[target-every-step]} ${FACTORS[alpha-sb3]} ${FACTORS[no-critic-reset]} ${FACTORS[no-warmup]}"
# and SB3's loop and actor too: an update after every step, no gradient clipping, its clamped log std
FACTORS[sb3-all]="${FACTORS[sb3-options]} ${FACTORS[step-updates]} ${FACTORS[no-grad-clip]} ${FACTORS[sb3-actor]}"
RUN=(python3 -m rankrl sweep sweeps/diagnose-drawer.yaml)
if [ "${1:-}" = --print ]; then RUN=(echo "${RUN[@]}"); shift; fi
ORDER=(base scale-none random-starts mt1-starts no-clip mse target-every-step alpha-sb3 no-critic-reset no-warmup
       step-updates no-grad-clip sb3-actor)
[ $# -gt 0 ] && ORDER=("$@")
for run in "${ORDER[@]}"; do
  sets=""
  IFS=+ read -ra parts <<< "$run"
  for factor in "${parts[@]}"; do
    [ -n "${FACTORS[$factor]+x}" ] || { echo "unknown factor $factor (choices: ${!FACTORS[*]})" >&2; exit 2; }
    sets="$sets ${FACTORS[$factor]}"
  done
  # shellcheck disable=SC2086
  "${RUN[@]}" --out "runs/diagnose/$run" $sets
done
