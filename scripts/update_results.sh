#!/usr/bin/env bash
# Publish the small files of every finished run and rebuild the reports in results/:
#   runs/<sweep>/...  ->  results/<sweep>/... (config.json, eval.csv, summary.json)
#   results/<sweep>/report      rankrl report, success at any step (Meta-World's and the paper's measure)
#   results/<sweep>/report-end  the same with success at the episode's last step
# and copy the reproduction's learning curves to docs/img/ for the README.
#   bash scripts/update_results.sh [SWEEP ...]     (default: reproduce mt1 cartpole diagnose)
set -euo pipefail
cd "$(dirname "$0")/.."
sweeps=("$@")
[ ${#sweeps[@]} -gt 0 ] || sweeps=(reproduce mt1 cartpole diagnose)
for sweep in "${sweeps[@]}"; do
  [ -d "runs/$sweep" ] || continue
  python3 scripts/publish_results.py "runs/$sweep" "results/$sweep" > /dev/null
  case $sweep in   # short diagnostic runs: their tables are in docs/learning.md, a report would compare them with the paper's 100k
    diagnose|fixed-nowarmup*) continue ;;
  esac
  [ -n "$(find "results/$sweep" -name summary.json -print -quit)" ] || continue
  python3 -m rankrl report "results/$sweep" --out "results/$sweep/report" > /dev/null
  python3 -m rankrl report "results/$sweep" --metric final_success_rate_final --out "results/$sweep/report-end" > /dev/null
done
if [ -f results/reproduce/report/figures/learning_curves.png ]; then
  cp results/reproduce/report/figures/learning_curves.png docs/img/reproduce-curves.png
fi
