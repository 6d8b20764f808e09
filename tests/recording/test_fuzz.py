"""No input crashes the reader with anything but a RecordingError (hypothesis fuzzing)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handlfd.errors import RecordingError
from handlfd.recording import FRAME_FILE, HAND_FILE, LABELS_FILE, OBJECT_FILE, read_recording
from handlfd.synth import synthesize

FILES = (HAND_FILE, OBJECT_FILE, FRAME_FILE, LABELS_FILE)
NUMBERISH = st.sampled_from(
    [
        "0",
        "1",
        "-1",
        "0.5",
        "nan",
        "NaN",
        "inf",
        "-inf",
        "",
        " ",
        "1e308",
        "1e-320",
        "abc",
        "0x10",
        "1_0",
        '"1"',
        "1,2",
        "\t",
        "\r",
        "é",
        "\x00",
    ]
)


@pytest.fixture(scope="session")
def fuzz_base(tmp_path_factory) -> Path:
    """A short valid recording to mutate (small, so that each example is fast)."""
    folder = tmp_path_factory.mktemp("fuzz_base") / "rec"
    synthesize("push@1", seed=5, hand_rate_hz=8).write(folder)
    return folder


def _copy(base: Path, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(base, folder, dirs_exist_ok=True)
    return folder


def _try(folder: Path) -> None:
    try:
        read_recording(folder)
    except RecordingError:
        pass


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(which=st.sampled_from(FILES), data=st.binary(max_size=600))
def test_random_bytes(tmp_path_factory, fuzz_base, which: str, data: bytes) -> None:
    folder = _copy(fuzz_base, tmp_path_factory)
    (folder / which).write_bytes(data)
    _try(folder)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    which=st.sampled_from(FILES[:3]),
    cut=st.floats(0.0, 1.0),
    edits=st.lists(st.tuples(st.floats(0.0, 1.0), NUMBERISH), max_size=6),
    line_ops=st.lists(
        st.tuples(st.floats(0.0, 1.0), st.sampled_from(["dup", "drop", "swap", "blank"])),
        max_size=4,
    ),
)
def test_mutated_valid_files(tmp_path_factory, fuzz_base, which, cut, edits, line_ops) -> None:
    folder = _copy(fuzz_base, tmp_path_factory)
    path = folder / which
    lines = path.read_text().splitlines()
    for pos, op in line_ops:
        i = int(pos * (len(lines) - 1))
        if op == "dup":
            lines.insert(i, lines[i])
        elif op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "swap" and i + 1 < len(lines):
            lines[i], lines[i + 1] = lines[i + 1], lines[i]
        elif op == "blank":
            lines.insert(i, "")
    for pos, token in edits:
        i = int(pos * (len(lines) - 1))
        fields = lines[i].split(",")
        fields[int(pos * 997) % len(fields)] = token
        lines[i] = ",".join(fields)
    text = "\n".join(lines)
    path.write_text(text[: max(1, int(cut * len(text)))] if cut < 0.98 else text, encoding="utf-8")
    _try(folder)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=st.text(max_size=300))
def test_random_labels_text(tmp_path_factory, fuzz_base, text: str) -> None:
    folder = _copy(fuzz_base, tmp_path_factory)
    (folder / LABELS_FILE).write_text(text, encoding="utf-8")
    _try(folder)
