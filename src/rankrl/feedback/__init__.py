"""Which frames to ask about (sampling) and how answers become labels (labels)."""

from rankrl.feedback.labels import LabelStats, build_queries, store_labels
from rankrl.feedback.sampling import sample_queries

__all__ = ["LabelStats", "build_queries", "sample_queries", "store_labels"]
