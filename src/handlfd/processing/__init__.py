"""Raw recording -> clean demonstration: alignment, reference frame, rotations, smoothing.

The chain of this stage with the mapping and the features is
:func:`handlfd.workflow.process`."""

from handlfd.processing.config import ProcessingConfig
from handlfd.processing.pipeline import (
    DEMONSTRATION_FILE,
    PROCESSING_FILE,
    Demonstration,
    Processed,
)

__all__ = [
    "DEMONSTRATION_FILE",
    "PROCESSING_FILE",
    "Demonstration",
    "Processed",
    "ProcessingConfig",
]
