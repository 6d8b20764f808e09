"""handlfd: teach a robot table-top manipulation tasks by showing them with your hand.

The package is organised as the pipeline (see README): :mod:`handlfd.recording`
reads and writes the recording format, :mod:`handlfd.synth` is the virtual
demonstrator, and later stages build on them.
"""

from handlfd.errors import HandlfdError, LabelsError, RecordingError

__version__ = "0.1.0"

__all__ = ["HandlfdError", "LabelsError", "RecordingError", "__version__"]
