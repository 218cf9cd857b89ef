"""Reports: tables, figures and statistics from finished runs or a results CSV.

See ``docs/report.md`` for the outputs and the statistics used.
"""

from rankrl.report.build import Report, build_report
from rankrl.report.compare import Comparison, default_comparisons, parse_comparison, run_comparisons
from rankrl.report.load import Results, load_csv, load_run_dirs, read_results_csv
from rankrl.report.paper import compare_with_paper, paper_results
from rankrl.report.stats import aggregate_with_ci, holm, iqm, mean_sem, paired_ttest, performance_profile

__all__ = [
    "Comparison",
    "Report",
    "Results",
    "aggregate_with_ci",
    "build_report",
    "compare_with_paper",
    "default_comparisons",
    "holm",
    "iqm",
    "load_csv",
    "load_run_dirs",
    "mean_sem",
    "paired_ttest",
    "paper_results",
    "parse_comparison",
    "performance_profile",
    "read_results_csv",
    "run_comparisons",
]
