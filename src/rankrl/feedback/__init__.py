"""Which frames to ask about (sampling) and how answers become labels (methods)."""

from rankrl.feedback.methods import (
    LabelStats,
    build_queries,
    calls_per_query,
    group_size,
    store_labels,
    uses_teacher,
)
from rankrl.feedback.sampling import sample_queries

__all__ = [
    "LabelStats",
    "build_queries",
    "calls_per_query",
    "group_size",
    "sample_queries",
    "store_labels",
    "uses_teacher",
]
