"""The exceptions that handlfd raises for bad input.

Every one carries a single sentence naming what is wrong (file, row, column
or parameter) and what would fix it. The CLI prints that sentence and exits
with status 2; anything else escaping is an internal error (status 1).
"""

from __future__ import annotations


class HandlfdError(Exception):
    """Bad input or an impossible request; the message says what to change."""


class RecordingError(HandlfdError):
    """A recording folder or one of its files cannot be used."""


class LabelsError(RecordingError):
    """A ``labels.json`` / ``segments.json`` file is malformed or inconsistent."""


class ConfigError(HandlfdError):
    """A configuration file (skills, grammar) is malformed."""


class OutputExistsError(HandlfdError):
    """An output folder exists already and would be mixed with old results."""
