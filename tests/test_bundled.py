"""The recording shipped in the package (a golden file made by `make bundle`)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from handlfd.cli import bundled_demo_path
from handlfd.recording import read_recording, validate_recording
from handlfd.synth import SCENARIOS, TRUTH_FILE, Truth, parse_sequence, synthesize

REPO = Path(__file__).resolve().parents[1]


def _bundle_args() -> dict[str, str]:
    """The synth options of the Makefile's `bundle` target."""
    text = (REPO / "Makefile").read_text()
    line = text[text.index("bundle:") :].split("--out")[0]
    return dict(re.findall(r"--([a-z-]+) (\S+)", line))


def test_bundled_recording_is_scenario_1_and_usable() -> None:
    rec = validate_recording(read_recording(bundled_demo_path()))
    assert rec.meta["scenario"] == "scenario1"
    assert list(rec.labels.skills) == [s.skill for s in parse_sequence("scenario1")]
    assert "scenario1" in SCENARIOS
    assert rec.meta["noise"] == "realistic"
    assert (bundled_demo_path() / TRUTH_FILE).is_file()


def test_bundled_recording_is_what_make_bundle_makes() -> None:
    args = _bundle_args()
    rec = read_recording(bundled_demo_path())
    assert int(args["seed"]) == rec.meta["seed"]
    fresh = synthesize(
        "scenario1",
        seed=int(args["seed"]),
        noise=args["noise"],
        hand_rate_hz=float(args["hand-rate"]),
    )
    np.testing.assert_allclose(
        rec.keypoints,
        fresh.recording.keypoints,
        atol=1e-6,
        rtol=0,
        err_msg="the synthesizer changed: run `make bundle` and commit",
    )
    np.testing.assert_allclose(rec.frame_p, fresh.recording.frame_p, atol=1e-6, rtol=0)
    truth = Truth.load(bundled_demo_path() / TRUTH_FILE)
    np.testing.assert_allclose(truth.p_ref_tcp, fresh.truth.p_ref_tcp, atol=1e-9, rtol=0)
