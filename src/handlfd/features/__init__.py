"""The per-sample features of the segmentation (thesis 3.6)."""

from handlfd.features.features import FEATURE_NAMES, FEATURE_UNITS, Features, compute_features

__all__ = ["FEATURE_NAMES", "FEATURE_UNITS", "Features", "compute_features"]
