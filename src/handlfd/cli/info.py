"""Verbs that say what exists: the skills, the synthesizer's scenarios, the version."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from handlfd.cli.common import app, err_console, out_console

AsJson = Annotated[bool, typer.Option("--json", help="Print it as JSON.")]


def package_version() -> str:
    """The installed package's version (``handlfd.__version__`` when run from a source tree
    that is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("handlfd")
    except PackageNotFoundError:
        from handlfd import __version__

        return __version__


def _print_version(value: bool) -> None:
    if value:
        out_console.print(f"handlfd {package_version()}", highlight=False)
        raise typer.Exit(0)


def root_options(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_version,
            is_eager=True,
            help="Print the version of handlfd and exit.",
        ),
    ] = False,
) -> None:
    """Teach a robot table-top manipulation by showing it with your hand."""


@app.command("skills")
def skills_cmd(
    skills: Annotated[
        Path | None,
        typer.Option(help="Skill config (TOML) to list instead of the default one."),
    ] = None,
    as_json: AsJson = False,
) -> None:
    """The skills handlfd knows, with their definitions and which may follow which.

    The default skill config, or the one of --skills (a copy of it with skills added).
    """
    from handlfd.vocabulary import START, load_skill_config

    config = load_skill_config(skills)
    follow = {name: sorted(config.grammar.get(name, ())) for name in config.names}
    if as_json:
        data = {
            "source": config.source,
            "start": sorted(config.grammar.get(START, ())),
            "skills": {
                s.name: {
                    "description": s.description,
                    "held": s.held == "yes",
                    "then": follow[s.name],
                }
                for s in config.skills.values()
            },
        }
        out_console.print_json(json.dumps(data))
        return
    table = Table(title=f"skills of {config.source}")
    for col in ("skill", "held", "then", "definition"):
        table.add_column(col)
    for s in config.skills.values():
        table.add_row(
            s.name,
            "yes" if s.held == "yes" else "no",
            ", ".join(follow[s.name]) or "(nothing: ends a task)",
            s.description,
        )
    out_console.print(table)
    out_console.print(
        "a task starts with " + ", ".join(sorted(config.grammar.get(START, ()))),
        highlight=False,
    )


def _compact(sequence: str) -> str:
    """A sequence with its repeated items counted: ``touch@A,touch@A`` -> ``2 x touch@A``."""
    items = sequence.split(",")
    if len(items) > 3 and len(set(items)) == 1:
        return f"{len(items)} x {items[0]}"
    return sequence


@app.command("scenarios")
def scenarios_cmd(as_json: AsJson = False) -> None:
    """The scenarios and named skill sequences that handlfd synth NAME knows.

    The four benchmark scenarios (thesis chapter 4) and the named sequences beyond them.
    """
    from handlfd.synth import SCENARIO_TITLES, SCENARIOS, parse_sequence
    from handlfd.synth.scenarios import SEQUENCES

    named = {**SCENARIOS, **SEQUENCES}
    rows = {
        name: {
            "title": SCENARIO_TITLES.get(name, "named sequence"),
            "sequence": text,
            "skills": [step.skill for step in parse_sequence(text)],
        }
        for name, text in named.items()
    }
    if as_json:
        out_console.print_json(json.dumps(rows))
        return
    out_console.print("scenarios and named sequences (handlfd synth NAME):", highlight=False)
    table = Table.grid(padding=(0, 2))
    for _ in range(3):
        table.add_column(no_wrap=True)
    table.add_column()
    for name, row in rows.items():
        table.add_row(
            name,
            _compact(row["sequence"]),
            f"{len(row['skills'])} segments",
            row["title"],
        )
    out_console.print(table, highlight=False)
    err_console.print(
        "sequence: skill[@OBJECT[:ONTO]],... with OBJECT a marker id (1..7) or a role "
        "letter (A, B, C: distinct objects drawn per seed); the rises (move_with, "
        "move_to) are inserted when none is written. handlfd skills lists the skills.",
        highlight=False,
    )
