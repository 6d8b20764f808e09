"""What handlfd prints shows its text as written: bracketed units survive in help, tables,
notes and error sentences (rich would take "[m]" or "[x, y, z]" for markup and drop it)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
import typer

from handlfd.cli import app, main
from handlfd.cli.common import _note

BRACKETED = re.compile(r"\[[^\]]+\]")


def _flat(text: str) -> str:
    """Rendered help without its panel borders, every run of whitespace one space: a help text
    wrapped over several lines of its column reads as one line again."""
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", text).split())


def _commands() -> list[tuple[tuple[str, ...], Any]]:
    """Every verb and subverb of the command tree (walked, not listed), with its command."""
    found: list[tuple[tuple[str, ...], Any]] = []

    def walk(path: tuple[str, ...], command: Any) -> None:
        found.append((path, command))
        for name, sub in getattr(command, "commands", {}).items():
            walk((*path, name), sub)

    walk((), typer.main.get_command(app))
    return found


COMMANDS = _commands()


def _declared_units(command: Any) -> set[str]:
    """The bracketed units ("[m]", "[deg]", "[x, y, z]") in the help texts of a command and
    its parameters, as written in the source (spaces normalized as help renders them)."""
    texts = [command.help or "", *(getattr(p, "help", None) or "" for p in command.params)]
    return {" ".join(unit.split()) for text in texts for unit in BRACKETED.findall(text)}


def test_the_tree_is_walked_and_has_units() -> None:
    paths = {path for path, _ in COMMANDS}
    assert {("synth",), ("segment",), ("simulate",), ("adapt",)} <= paths
    assert any(len(path) == 2 for path in paths)  # subverbs (import, export, templates, bench)
    units = set().union(*(_declared_units(c) for _, c in COMMANDS))
    assert {"[m]", "[deg]", "[Hz]"} <= units


@pytest.mark.parametrize(
    ("path", "command"),
    [pytest.param(path, command, id=" ".join(("handlfd", *path))) for path, command in COMMANDS],
)
def test_help_shows_every_declared_unit(path, command, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    assert main([*path, "--help"]) == 0
    text = _flat(capsys.readouterr().out)
    missing = [unit for unit in sorted(_declared_units(command)) if unit not in text]
    assert not missing, f"{' '.join(path)} --help lost {missing}"
    # The help texts are not shown escaped either.
    assert "\\[" not in text
    # Flags show their names, not a type: no "--help <bool>"; a repeatable value its
    # element's type, not "<list[Path]>".
    assert "<bool>" not in text
    assert "list[" not in text
    assert re.search(r"--help Show this message and exit\.", text)


def test_notes_keep_brackets(capsys) -> None:
    _note("marker 3 seen from 1.5 [s] on; its side [m] from meta.json")
    assert "1.5 [s] on; its side [m] from" in capsys.readouterr().err


@pytest.fixture(scope="module")
def taught(tmp_path_factory) -> tuple[Path, Path]:
    """A small synthesized recording and its task program."""
    folder = tmp_path_factory.mktemp("text")
    rec, program = folder / "rec", folder / "program.json"
    args = ["synth", "pick_up@3,place", "--out", str(rec), "--seed", "31", "--objects", "3,5"]
    assert main([*args, "--hand-rate", "8"]) == 0
    labels = str(rec / "labels.json")
    assert main(["program", str(rec), "--out", str(program), "--segments", labels]) == 0
    return rec, program


def _table_header(text: str) -> str:
    return next(line for line in text.splitlines() if "┃" in line)


def test_segment_table_shows_its_units(taught, tmp_path: Path, capsys) -> None:
    rec, _ = taught
    capsys.readouterr()
    assert main(["segment", str(rec), "--out", str(tmp_path / "segments.json")]) == 0
    header = _table_header(capsys.readouterr().out)
    for column in ("start [s]", "end [s]"):
        assert column in header


def test_simulate_table_shows_its_units(taught, tmp_path: Path, capsys) -> None:
    pytest.importorskip("mujoco", reason="needs the sim extra")
    _, program = taught
    capsys.readouterr()
    status = main(["simulate", str(program), "--out", str(tmp_path / "run"), "--motion", "planner"])
    assert status in (0, 3)
    out = capsys.readouterr().out
    header = _table_header(out)
    for column in ("final [m]", "expected [m]", "error [mm]"):
        assert column in header
    assert "execution -> " in out and ("success" in out or "failed" in out)


def test_error_sentence_keeps_its_brackets(taught, tmp_path: Path, capsys) -> None:
    _, program = taught
    data = json.loads(program.read_text())
    del data["steps"][0]["grasp"]["position"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["simulate", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert err.startswith("handlfd: error: ")
    assert "needs 'position' [x, y, z] and 'quaternion' [x, y, z, w]." in err
    assert not (tmp_path / "run").exists()


def test_every_printed_text_goes_through_the_two_markup_free_consoles() -> None:
    """One path for all output: no cli module makes a console of its own or prints past
    them, and a table header with a unit keeps it through that path."""
    import ast
    import io

    from rich.console import Console
    from rich.table import Table

    from handlfd.cli import common

    cli_dir = Path(common.__file__).parent
    for path in sorted(cli_dir.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name | ast.Attribute):
                name = node.func.id if isinstance(node.func, ast.Name) else node.func.attr
                made_here = name == "Console" and path.name == "common.py"
                assert name != "Console" or made_here, f"{path.name}:{node.lineno} a console"
                assert name != "print" or isinstance(node.func, ast.Attribute), (
                    f"{path.name}:{node.lineno} print() past the consoles"
                )
    for console in (common.out_console, common.err_console):
        assert console._markup is False
    buffer = io.StringIO()
    probe = Console(file=buffer, markup=common.out_console._markup, width=80)
    table = Table()
    for header in ("final [m]", "error [mm]", "turn [deg]", "start [s]"):
        table.add_column(header)
    probe.print(table)
    for header in ("final [m]", "error [mm]", "turn [deg]", "start [s]"):
        assert header in buffer.getvalue()
