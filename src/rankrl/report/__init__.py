"""Reports: tables, figures and statistics from finished runs or a results CSV.

See ``docs/report.md`` for the outputs and the statistics used.
"""

from rankrl.lazy import lazy_exports

_EXPORTS = {
    "Comparison": "rankrl.report.compare",
    "Report": "rankrl.report.build",
    "Results": "rankrl.report.load",
    "aggregate_with_ci": "rankrl.report.stats",
    "build_report": "rankrl.report.build",
    "compare_with_paper": "rankrl.report.paper",
    "default_comparisons": "rankrl.report.compare",
    "holm": "rankrl.report.stats",
    "iqm": "rankrl.report.stats",
    "load_csv": "rankrl.report.load",
    "load_run_dirs": "rankrl.report.load",
    "mean_sem": "rankrl.report.stats",
    "paired_ttest": "rankrl.report.stats",
    "paper_results": "rankrl.report.paper",
    "parse_comparison": "rankrl.report.compare",
    "performance_profile": "rankrl.report.stats",
    "read_results_csv": "rankrl.report.load",
    "run_comparisons": "rankrl.report.compare",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
