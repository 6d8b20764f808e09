"""Getting demonstrations in: importers of foreign files (and, with the capture extra,
recording from a camera). Everything here writes the recording format of
``shared/spec/recording-format.md``.

- :func:`import_fpha`: FPHA hand skeletons (no objects).
- :func:`~handlfd.capture.mocap.import_mocap`: Qualisys TSV + a YAML marker mapping.
"""

from handlfd.capture.fpha import import_fpha
from handlfd.capture.mocap import import_mocap, load_mapping, read_qualisys_tsv

__all__ = ["import_fpha", "import_mocap", "load_mapping", "read_qualisys_tsv"]
