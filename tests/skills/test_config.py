"""The skill config: the default matches the spec; users add skills and edges as data."""

from __future__ import annotations

from pathlib import Path

import pytest

from handlfd.errors import ConfigError
from handlfd.recording import DEFAULT_SKILLS
from handlfd.skills import default_skill_config, load_skill_config

SPEC_GRAMMAR = {
    "start": {"pick_up", "push", "locate", "move_to"},
    "pick_up": {"move_with"},
    "move_with": {"place", "stack"},
    "place": {"move_to", "pick_up", "push", "locate"},
    "stack": {"move_to", "pick_up", "push", "locate"},
    "move_to": {"pick_up", "push", "locate"},
    "push": {"move_to", "pick_up", "push", "locate"},
    "locate": {"move_to", "pick_up", "push", "locate"},
}


def test_default_config_is_the_spec() -> None:
    config = default_skill_config()
    assert set(config.names) == set(DEFAULT_SKILLS)
    assert {k: set(v) for k, v in config.grammar.items()} == SPEC_GRAMMAR
    held = {n for n, s in config.skills.items() if s.held == "yes"}
    assert held == {"move_with", "place", "stack"}


def test_user_skill_and_edges(tmp_path: Path) -> None:
    from importlib import resources

    text = resources.files("handlfd.vocabulary").joinpath("default_skills.toml").read_text()
    text = text.replace(
        'push = ["move_to", "pick_up", "push", "locate"]',
        'push = ["move_to", "pick_up", "push", "locate", "poke"]',
    )
    text += '\n[skills.poke]\ndescription = "Tap the object once."\nheld = "no"\n'
    text = text.replace("[grammar]\n", '[grammar]\npoke = ["move_to"]\n')
    path = tmp_path / "skills.toml"
    path.write_text(text)
    config = load_skill_config(path)
    assert "poke" in config.names
    assert config.sequence_problem(["push", "poke", "move_to"]) is None
    assert "may not come after 'poke'" in config.sequence_problem(["push", "poke", "push"])


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[skills.a]\nheld='maybe'\n[grammar]\nstart=['a']\n", 'held = "yes" or "no"'),
        ("[skills.a]\nheld='no'\n[grammar]\nstart=['b']\n", "unknown skill 'b'"),
        ("[skills.a]\nheld='no'\n", "needs a [grammar] table"),
        ("not toml ===", "not valid TOML"),
    ],
)
def test_bad_config(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        load_skill_config(path)
