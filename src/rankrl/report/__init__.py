"""Reports: tables, figures and statistics from finished runs or a results CSV.

See ``docs/report.md`` for the outputs and the statistics used.
"""

from rankrl.lazy import lazy_exports

_MODULES = {
    "rankrl.report.compare": ("Comparison", "default_comparisons", "parse_comparison", "run_comparisons"),
    "rankrl.report.build": ("Report", "build_report"),
    "rankrl.report.load": ("Results", "load_csv", "load_run_dirs", "read_results_csv"),
    "rankrl.report.stats": ("aggregate_with_ci", "holm", "iqm", "mean_sem", "paired_ttest", "performance_profile"),
    "rankrl.report.paper": ("compare_with_paper", "paper_results"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _MODULES)
