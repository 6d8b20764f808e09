"""The CSV reader's fast path (numpy's C reader) against its slow, line-by-line reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handlfd.recording import FRAME_FILE, HAND_FILE, OBJECT_FILE, read_recording
from handlfd.recording import format as fmt
from handlfd.recording.csvtable import _fast_parse, _slow_parse
from handlfd.recording.recording import nanmedian_rows

COLUMNS = {
    HAND_FILE: fmt.HAND_COLUMNS,
    OBJECT_FILE: fmt.OBJECT_COLUMNS,
    FRAME_FILE: fmt.FRAME_COLUMNS,
}


def _bits(values: np.ndarray) -> np.ndarray:
    return values.view(np.uint64)


def _both(text: str, n_columns: int) -> tuple[np.ndarray, np.ndarray]:
    fast = _fast_parse(text, n_columns)
    assert fast is not None, "the fast path refused a well-formed table"
    slow, _ = _slow_parse(text, n_columns, 1, "t.csv", str, "what")
    return fast, slow


@pytest.mark.parametrize("name", list(COLUMNS))
def test_fast_and_slow_parsers_agree_to_the_bit(written_recording: Path, name: str) -> None:
    text = (written_recording / name).read_text()
    fast, slow = _both(text, COLUMNS[name])
    assert fast.shape[0] == len(text.splitlines())
    np.testing.assert_array_equal(_bits(fast), _bits(slow))


def test_the_fields_both_parsers_read_give_the_same_bits() -> None:
    # Long mantissas, exponents, signs, infinities and every spelling of a missing value
    # the fast path reads (an empty field is written nan for its second try).
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 0.3, (40, 6))
    rows = [[repr(float(v)) for v in row] for row in x]
    rows[1][2], rows[2][0], rows[3][5] = "-nan", "", "  "
    rows[4][1], rows[5][3], rows[6][4] = "1e-320", "-inf", "Infinity"
    rows[7][0], rows[8][2], rows[9][1] = "+.5", "1.", "NAN"
    text = "\r\n".join(",".join(r) for r in rows) + "\r\n"
    fast, slow = _both(text, 6)
    np.testing.assert_array_equal(_bits(fast), _bits(slow))
    nan = np.isnan(fast)
    assert {(1, 2), (2, 0), (3, 5), (9, 1)} == set(zip(*np.nonzero(nan), strict=True))
    assert not np.signbit(fast[nan]).any(), "one NaN for a missing value, whatever its sign"


def test_the_slow_parser_reads_what_the_fast_one_refuses() -> None:
    text = '0.5,NA,"0.25"\n1,NULL,#N/A\n'
    assert _fast_parse(text, 3) is None
    values, lines = _slow_parse(text, 3, 1, "t.csv", str, "what")
    np.testing.assert_array_equal(values[:, [0, 2]], [[0.5, 0.25], [1.0, np.nan]])
    assert np.isnan(values[:, 1]).all()
    np.testing.assert_array_equal(lines, [1, 2])


def test_classic_mac_line_ends_are_read(written_recording: Path) -> None:
    before = read_recording(written_recording)
    for name in COLUMNS:
        path = written_recording / name
        path.write_bytes(path.read_bytes().replace(b"\n", b"\r"))
    after = read_recording(written_recording)
    np.testing.assert_array_equal(after.hand_t, before.hand_t)
    np.testing.assert_array_equal(after.keypoints, before.keypoints)
    np.testing.assert_array_equal(after.frame_q, before.frame_q)


def test_nanmedian_rows_is_numpys_nanmedian_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    x = rng.normal(0.0, 1.0, (500, 21)) * 10.0 ** rng.integers(-3, 3, (500, 1))
    x[rng.random(x.shape) < 0.3] = np.nan
    x[:20] = np.nan  # rows without a value
    x[20:30, :3] = np.inf
    x[30:40, 3:5] = -np.inf
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        expected = np.nanmedian(x, axis=1)
    np.testing.assert_array_equal(_bits(nanmedian_rows(x)), _bits(expected))
