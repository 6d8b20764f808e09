"""The workflow: one chain of stages, and what it does without an optional package."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from handlfd import workflow
from handlfd.errors import HandlfdError
from handlfd.extras import missing, require


def test_a_missing_package_is_one_sentence_naming_the_extra() -> None:
    with pytest.raises(HandlfdError) as caught:
        require("handlfd_no_such_module", "sim", "the thing")
    assert (
        str(caught.value) == "the thing needs handlfd_no_such_module: pip install 'handlfd[sim]'."
    )
    assert missing("numpy", "sim", "arrays") is None
    said = missing("yaml_no_such", None, "the importer")
    assert said == "the importer needs yaml_no_such: pip install yaml_no_such"


def test_without_the_dmp_package_the_planner_moves_the_arm(
    monkeypatch: pytest.MonkeyPatch, written_recording: Path
) -> None:
    """Without movement-primitives the program has no learned motions, said once; adapt
    with DMPs says how to get them; the planner runs the task."""
    monkeypatch.setitem(sys.modules, "movement_primitives", None)  # import fails
    notes: list[str] = []
    taught = workflow.teach(workflow.read(written_recording), say=notes.append)
    assert taught.dmps is None
    assert not any(s.motion is not None for s in taught.program.steps)  # type: ignore[union-attr]
    assert [n for n in notes if "movement-primitives" in n and "handlfd[sim]" in n]
    with pytest.raises(HandlfdError, match="no learned motions"):
        workflow.adapt(taught, {}, motion="dmp")
    result = workflow.run(workflow.adapt(taught, {}, motion="planner"))
    assert result.mode == "program" and result.success, result.objects


def test_the_web_application_gets_a_program_without_the_dmp_package(
    monkeypatch: pytest.MonkeyPatch, written_recording: Path, tmp_path: Path
) -> None:
    """Its session caught an ImportError that the DMP code never raised: without the
    package it had no program at all."""
    from handlfd.ui.session import Session

    monkeypatch.setitem(sys.modules, "movement_primitives", None)
    session = Session(written_recording, tmp_path / "ui")
    assert session.program is not None and session.program_problem is None
    assert any("movement-primitives" in n for n in session.notes)
