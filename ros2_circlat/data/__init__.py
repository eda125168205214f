"""Datasets: the processed pose-set format, the paper's builders and procedural/synthetic data."""
from .poseset import PoseSet, load_poseset  # noqa: F401
