"""Parse and write the plain numeric CSV tables of a recording.

The fast path hands the text to numpy's C reader (``np.loadtxt``), which
refuses any row of another length and any field that is not a number; what
it refuses goes to a slow, line-by-line parser whose job is to name the
first bad row and column in a sentence (or, if it finds nothing wrong, to
parse the file itself: it also reads empty fields, the words other tools
write for a missing value, and quoted numbers). Both turn text into numbers
the way Python's ``float`` does (correctly rounded), so they agree to the
bit; a test checks it. No input reaches the caller as anything but an array
or a :class:`~handlfd.errors.RecordingError`.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError
from handlfd.recording.format import SEE_FORMAT

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Table:
    """A parsed CSV table.

    Attributes
    ----------
    values : ndarray, shape (rows, columns)
        The numbers; empty fields are NaN.
    line_numbers : ndarray, shape (rows,)
        1-based line number of each row in the file (for error messages).
    header_skipped : bool
        Whether a first non-numeric row was ignored.
    """

    values: FloatArray
    line_numbers: NDArray[np.int64]
    header_skipped: bool


#: Besides an empty field and ``nan``: what other tools write for a missing value (the
#: words pandas' reader takes), read as NaN.
MISSING_WORDS = frozenset(
    {
        "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN",
        "<NA>", "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null",
    }
)  # fmt: skip

#: An empty (or blank) field: after a comma up to the next one or the line's end, or at a
#: line's start before a comma.
_EMPTY_FIELD = re.compile(r"(?m)(?<=,)[ \t]*(?=,|\r?$)|^[ \t]*(?=,)")


def _parses(field: str) -> bool:
    field = field.strip()
    if not field:
        return True
    try:
        float(field)
    except ValueError:
        return False
    return True


def _fields(line: str) -> list[str]:
    return line.split(",")


def read_table(path: Path, n_columns: int, describe: Callable[[int], str], *, what: str) -> Table:
    """Read one numeric CSV table with exactly ``n_columns`` fields per row.

    Parameters
    ----------
    path : Path
        The file.
    n_columns : int
        Required number of fields in every row.
    describe : callable
        Maps a 0-based column index to a human description for messages.
    what : str
        What a row is, for messages (e.g. ``"21 blocks x 5: t, k, x, y, z"``).

    Raises
    ------
    RecordingError
        Missing, empty, binary or malformed file; the message names the line
        and column and says how to fix it.
    """
    name = path.name
    if not path.is_file():
        raise RecordingError(
            f"{path} does not exist; a recording folder needs hand_trajectory.csv, "
            f"object_trajectory.csv and coordinate_frame.csv ({SEE_FORMAT})."
        )
    data = path.read_bytes()
    if b"\x00" in data:
        raise RecordingError(f"{path} is a binary file, not a CSV text file; re-export it as text.")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{path} is not UTF-8 text (byte {exc.start} cannot be decoded); "
            "re-export it as a plain CSV text file."
        ) from None
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if b"\r" in data and b"\n" not in data:  # classic Mac line ends
        data = data.replace(b"\r", b"\n")
    if not data.strip():
        raise RecordingError(f"{path} is empty; record again or copy the complete file.")

    # Header: a first non-blank row whose fields mostly do not parse as numbers.
    header_skipped = False
    first_line_no = 1
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        line = data[pos:] if end < 0 else data[pos:end]
        if line.strip():
            break
        first_line_no += 1
        pos = end + 1
    fields = _fields(line.decode("utf-8"))
    if sum(not _parses(f) for f in fields) * 2 > len(fields):
        header_skipped = True
        body_offset = len(data) if end < 0 else end + 1
        first_line_no += 1
    else:
        body_offset = pos
    body = data[body_offset:]
    if not body.strip():
        raise RecordingError(f"{path} has a header row but no data rows; record again.")
    text = body.decode("utf-8")
    values = _fast_parse(text, n_columns)
    if values is not None:
        # Line numbers: only blank lines can shift them.
        lines_total = text.count("\n") + (0 if text.endswith("\n") else 1)
        if lines_total == values.shape[0]:
            line_numbers = np.arange(first_line_no, first_line_no + values.shape[0])
        else:
            line_numbers = _line_numbers(text, first_line_no)
        return Table(values, line_numbers, header_skipped)
    values, line_numbers = _slow_parse(text, n_columns, first_line_no, name, describe, what)
    return Table(values, line_numbers, header_skipped)


def _fast_parse(body: str, n_columns: int) -> FloatArray | None:
    """numpy's C reader, or None when the slow parser must look (and explain).

    ``np.loadtxt`` skips blank lines, raises on a row of another length and on any
    field ``float`` would not read (it reads a subset of what ``float`` reads, to the
    same bits); empty fields, which it refuses, are written ``nan`` for a second try.
    """
    values = _loadtxt(body)
    if values is None and _EMPTY_FIELD.search(body):
        values = _loadtxt(_EMPTY_FIELD.sub("nan", body))
    if values is None or values.ndim != 2 or values.shape[1] != n_columns:
        return None
    missing = np.isnan(values)
    if missing.any():  # "-nan" reads as a NaN with the sign bit set: one NaN for missing
        values[missing] = np.nan
    return values


def _loadtxt(body: str) -> FloatArray | None:
    try:
        return np.loadtxt(
            io.StringIO(body),
            delimiter=",",
            comments=None,
            quotechar=None,
            dtype=np.float64,
            ndmin=2,
        )
    except Exception:  # any refusal of the fast parser: let the slow one explain
        return None


def _line_numbers(body: str, first_line_no: int) -> NDArray[np.int64]:
    numbers = [first_line_no + i for i, line in enumerate(body.split("\n")) if line.strip()]
    return np.asarray(numbers, dtype=np.int64)


def _number(field: str) -> float:
    """One field as a number: empty or a missing-value word is NaN, a quoted one its
    inside; ValueError when it is none."""
    if len(field) >= 2 and field[0] == field[-1] == '"' and '"' not in field[1:-1]:
        field = field[1:-1]
    if field in MISSING_WORDS:
        return np.nan
    field = field.strip()
    if not field:
        return np.nan
    value = float(field)
    return np.nan if value != value else value


def _slow_parse(
    body: str,
    n_columns: int,
    first_line_no: int,
    name: str,
    describe: Callable[[int], str],
    what: str,
) -> tuple[FloatArray, NDArray[np.int64]]:
    rows: list[list[float]] = []
    numbers: list[int] = []
    lines = body.split("\n")
    last_data = max((i for i, line in enumerate(lines) if line.strip()), default=-1)
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        line_no = first_line_no + i
        fields = _fields(line.rstrip("\r"))
        if len(fields) != n_columns:
            hint = (
                "the file looks truncated: delete the incomplete last row or export it again"
                if i == last_data and len(fields) < n_columns
                else "fix or delete that row, or export the file again"
            )
            raise RecordingError(
                f"{name} line {line_no} has {len(fields)} columns, expected {n_columns} "
                f"({what}); {hint}."
            )
        row = []
        for c, field in enumerate(fields):
            try:
                row.append(_number(field))
            except ValueError:
                field = field.strip()
                shown = field if len(field) <= 20 else field[:20] + "..."
                raise RecordingError(
                    f"{name} line {line_no}, {describe(c)}: {shown!r} is not a number; "
                    "every field must be a number written with '.' as decimal point "
                    "(empty or nan for a missing value)."
                ) from None
        rows.append(row)
        numbers.append(line_no)
    return np.asarray(rows, dtype=np.float64).reshape(-1, n_columns), np.asarray(
        numbers, dtype=np.int64
    )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def default_mode(directory: bool = False) -> int:
    """Permissions a plain ``open``/``mkdir`` would give (temp files default to private)."""
    return (0o777 if directory else 0o666) & ~_umask()


def write_table(path: Path, values: FloatArray, fmt: list[str]) -> None:
    """Write a numeric table as CSV (no header) atomically: temporary file, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, default_mode())
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            if len(values):
                np.savetxt(fh, values, fmt=fmt, delimiter=",")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file atomically (temporary file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, default_mode())
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_npz_atomic(path: Path, arrays: dict[str, object], *, compress: bool = True) -> None:
    """Write arrays as an ``.npz`` (plain arrays, no pickles) atomically, compressed unless
    ``compress`` is False (floats barely compress: deflating them costs more than it saves)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
    os.fchmod(fd, default_mode())
    os.close(fd)
    try:
        save = np.savez_compressed if compress else np.savez
        save(tmp, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
