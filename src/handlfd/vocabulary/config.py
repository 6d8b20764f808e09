"""Skill definitions and the grammar, loaded from a readable TOML file.

The default file ships with the package (``default_skills.toml``); users
add skills and grammar edges in a copy of it.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from handlfd.errors import ConfigError

START = "start"


@dataclass(frozen=True)
class Skill:
    """One skill of the config."""

    name: str
    description: str
    held: Literal["yes", "no"]
    grasps: bool = False
    releases: bool = False
    rises: bool = False
    features: tuple[str, ...] = ()


@dataclass(frozen=True)
class SkillConfig:
    """The skills and which may follow which (``"start"`` is the state before the first)."""

    skills: Mapping[str, Skill]
    grammar: Mapping[str, frozenset[str]]
    source: str = "default_skills.toml"
    features: tuple[str, ...] = ()
    selected_weight: float = 1.0
    other_weight: float = 0.25

    def feature_weights(self, skill: str) -> tuple[float, ...]:
        """Weight of each segmentation feature (in ``features`` order) for a skill."""
        chosen = set(self.skills[skill].features)
        return tuple(
            self.selected_weight if f in chosen else self.other_weight for f in self.features
        )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.skills)

    def may_follow(self, previous: str | None, skill: str) -> bool:
        """Whether ``skill`` may come after ``previous`` (None: at the start)."""
        return skill in self.grammar.get(previous or START, frozenset())

    def sequence_problem(self, sequence: Sequence[str]) -> str | None:
        """The first grammar violation of a skill sequence as a sentence, or None."""
        if not sequence:
            return "the skill sequence is empty"
        problems = self.sequence_problems(sequence)
        return problems[0] if problems else None

    def sequence_problems(self, sequence: Sequence[str]) -> list[str]:
        """Every grammar violation of a skill sequence, each as a sentence (each skill is
        checked against the one before it, as written)."""
        problems = []
        previous: str | None = None
        for i, skill in enumerate(sequence):
            if skill not in self.skills:
                problems.append(
                    f"skill {i + 1} {skill!r} is unknown; known skills are {', '.join(self.names)}"
                )
            elif not self.may_follow(previous, skill):
                allowed = sorted(self.grammar.get(previous or START, frozenset()))
                after = f"after {previous!r}" if previous else "at the start"
                problems.append(
                    f"skill {i + 1} {skill!r} may not come {after} "
                    f"(allowed: {', '.join(allowed) or 'nothing'})"
                )
            previous = skill
        return problems


def _parse(data: Mapping[str, Any], source: str) -> SkillConfig:
    raw_skills = data.get("skills")
    if not isinstance(raw_skills, dict) or not raw_skills:
        raise ConfigError(f"{source} has no [skills.NAME] tables; define at least one skill.")
    skills: dict[str, Skill] = {}
    for name, item in raw_skills.items():
        if not isinstance(item, dict):
            raise ConfigError(f"{source}: [skills.{name}] must be a table.")
        held = item.get("held")
        if held not in ("yes", "no"):
            raise ConfigError(f'{source}: skill {name!r} needs held = "yes" or "no".')
        skills[name] = Skill(
            name=name,
            description=str(item.get("description", "")),
            held=held,
            grasps=bool(item.get("grasps", False)),
            releases=bool(item.get("releases", False)),
            rises=bool(item.get("rises", False)),
            features=tuple(str(f) for f in item.get("features", ())),
        )
    raw_grammar = data.get("grammar")
    if not isinstance(raw_grammar, dict) or START not in raw_grammar:
        raise ConfigError(f"{source} needs a [grammar] table with a 'start' entry.")
    grammar: dict[str, frozenset[str]] = {}
    for key, targets in raw_grammar.items():
        if key != START and key not in skills:
            raise ConfigError(f"{source}: grammar entry {key!r} is not a defined skill.")
        if not isinstance(targets, list) or not all(isinstance(t, str) for t in targets):
            raise ConfigError(f"{source}: grammar entry {key!r} must be a list of skill names.")
        for target in targets:
            if target not in skills:
                raise ConfigError(
                    f"{source}: grammar entry {key!r} names unknown skill {target!r}."
                )
        grammar[key] = frozenset(targets)
    seg = data.get("segmentation", {})
    features = tuple(str(f) for f in seg.get("features", ()))
    for skill in skills.values():
        unknown = [f for f in skill.features if f not in features]
        if unknown:
            raise ConfigError(
                f"{source}: skill {skill.name!r} names feature(s) {', '.join(unknown)} that "
                f"[segmentation] features does not list ({', '.join(features)})."
            )
    return SkillConfig(
        skills,
        grammar,
        source,
        features,
        float(seg.get("selected_weight", 1.0)),
        float(seg.get("other_weight", 0.25)),
    )


@cache
def default_skill_config() -> SkillConfig:
    """The skills and grammar of ``shared/spec/skills.md``."""
    text = resources.files("handlfd.vocabulary").joinpath("default_skills.toml").read_text("utf-8")
    return _parse(tomllib.loads(text), "default_skills.toml")


def load_skill_config(path: str | Path | None = None) -> SkillConfig:
    """Load a skill config file, or the default one when ``path`` is None."""
    if path is None:
        return default_skill_config()
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"skill config {path} does not exist; check the path.")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path} is not valid TOML ({exc}).") from None
    return _parse(data, str(path))
