"""Raw recording -> clean demonstration: alignment, reference frame, rotations, smoothing."""

from handlfd.processing.config import ProcessingConfig
from handlfd.processing.pipeline import DEMONSTRATION_FILE, Demonstration, Processed, process

__all__ = ["DEMONSTRATION_FILE", "Demonstration", "Processed", "ProcessingConfig", "process"]
