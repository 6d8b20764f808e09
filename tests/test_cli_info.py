"""What exists, asked of the command: --version, skills, scenarios, shell completion."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from handlfd.cli import main
from handlfd.synth import SCENARIOS, parse_sequence
from handlfd.vocabulary import default_skill_config

SRC = Path(__file__).resolve().parents[1] / "src"

# What the console script ``handlfd`` runs (argv[0] is the script, so click calls it handlfd).
CONSOLE_SCRIPT = (
    "import sys; sys.argv[0] = 'handlfd'; from handlfd.cli import main; sys.exit(main())"
)


def _console(*args: str, **extra_env: str) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
        **extra_env,
    }
    env.pop("_HANDLFD_COMPLETE", None)
    return subprocess.run(
        [sys.executable, "-c", CONSOLE_SCRIPT, *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )


def test_version(capsys) -> None:
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"handlfd {version('handlfd')}"


def test_version_is_listed_in_help(capsys) -> None:
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--version", "--install-completion", "--show-completion"):
        assert option in text
    for verb in ("skills", "scenarios"):
        assert verb in text


def test_skills_lists_every_skill_with_its_definition(capsys) -> None:
    assert main(["skills"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # the table wraps long definitions
    config = default_skill_config()
    for skill in config.skills.values():
        assert skill.name in text
        assert " ".join(skill.description.split()[:4]) in text
    assert "a task starts with locate, move_to, pick_up, push" in text


def test_skills_json_has_the_grammar(capsys) -> None:
    assert main(["skills", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    config = default_skill_config()
    assert list(data["skills"]) == list(config.names)
    assert data["skills"]["pick_up"]["then"] == ["move_with"]
    assert data["skills"]["move_with"]["held"] is True
    assert data["skills"]["push"]["held"] is False
    assert data["start"] == sorted(config.grammar["start"])


def test_skills_reads_a_user_config(tmp_path: Path, capsys) -> None:
    from importlib import resources

    text = resources.files("handlfd.vocabulary").joinpath("default_skills.toml").read_text()
    text = text.replace(
        "[grammar]",
        '[skills.wipe]\ndescription = "Wipe the [table] clean."\nheld = "no"\n\n[grammar]',
    )
    path = tmp_path / "my-skills.toml"
    path.write_text(text)
    assert main(["skills", "--skills", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["skills"]["wipe"]["description"] == "Wipe the [table] clean."
    assert data["source"] == str(path)
    assert main(["skills", "--skills", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Wipe the [table] clean." in out  # brackets are text, not console markup
    assert "(nothing: ends a task)" in out  # wipe has no grammar entry


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        (None, "does not exist"),
        ("[skills\n", "is not valid TOML"),
        ("x = 1\n", "define at least one skill"),
    ],
)
def test_skills_refuses_a_bad_config(tmp_path: Path, capsys, content, fragment) -> None:
    path = tmp_path / "skills.toml"
    if content is not None:
        path.write_text(content)
    assert main(["skills", "--skills", str(path)]) == 2
    captured = capsys.readouterr()
    assert fragment in captured.err
    assert "handlfd: error:" in captured.err
    assert "Traceback" not in captured.err
    assert captured.out == ""


def test_scenarios_one_line_each(capsys) -> None:
    assert main(["scenarios"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    for name, sequence in SCENARIOS.items():
        (line,) = [line for line in lines if line.startswith(name + " ")]
        assert sequence in line
        assert f"{len(parse_sequence(name))} segments" in line
    assert any(line.startswith("reach_cycles ") and "20 x touch@A" in line for line in lines)
    assert "skill[@OBJECT[:ONTO]]" in captured.err  # how to write one's own, on stderr


def test_scenarios_json_can_be_synthesized(capsys) -> None:
    assert main(["scenarios", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(SCENARIOS) <= set(data)
    assert data["scenario3"]["sequence"] == SCENARIOS["scenario3"]
    assert data["scenario3"]["skills"] == [
        "pick_up",
        "move_with",
        "stack",
        "move_to",
        "push",
        "move_to",
    ]
    for name, row in data.items():
        assert [s.skill for s in parse_sequence(name)] == row["skills"]


def test_show_completion_prints_a_bash_script() -> None:
    # The shell named, not detected from the process tree (a CI runner's is sh).
    done = _console("--show-completion", "bash", _TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION="1")
    assert done.returncode == 0, done.stderr
    script = done.stdout
    assert "_HANDLFD_COMPLETE=complete_bash" in script
    assert "complete -o default -F _handlfd_completion handlfd" in script


def test_completion_completes_verbs_and_options() -> None:
    # What bash asks the command when TAB is pressed after "handlfd sc".
    env = {
        **os.environ,
        "PYTHONPATH": str(SRC),
        "_HANDLFD_COMPLETE": "complete_bash",
        "COMP_WORDS": "handlfd sc",
        "COMP_CWORD": "1",
    }
    done = subprocess.run(
        [sys.executable, "-c", CONSOLE_SCRIPT],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["scenarios"]
    env["COMP_WORDS"] = "handlfd skills --"
    env["COMP_CWORD"] = "2"
    done = subprocess.run(
        [sys.executable, "-c", CONSOLE_SCRIPT], capture_output=True, text=True, env=env, timeout=60
    )
    assert {"--skills", "--json", "--help"} <= set(done.stdout.split())
