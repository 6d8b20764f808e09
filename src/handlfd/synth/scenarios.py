"""Skill sequences: the four benchmark scenarios, user sequences, template sets.

A sequence is written ``skill[@OBJECT[:ONTO]]`` separated by commas, e.g.
``pick_up@3,place,pick_up@5,stack@5:3``. ``OBJECT`` is a marker id (1..7) or
a role letter (``A``, ``B``, ``C``: distinct objects drawn per recording);
left out, the synthesizer chooses (the held object for ``move_with``,
``place``, ``stack``). A sequence that names no rise (``move_to`` /
``move_with``) gets the rises a human makes inserted: ``move_with`` after
every ``pick_up`` and ``move_to`` after every ``place``, ``stack``, ``push``
and ``locate`` (the hand withdraws at the end too). A sequence that names any
rise is taken as written.

``touch@OBJECT`` is a way of demonstrating ``locate`` that a real demonstrator
often shows: reach for the object with open fingers, close them on it and
withdraw without lifting it (a grasp that did not hold). Nothing is held, the
object does not move: it is labelled ``locate``, and the rise after it is a
``move_to``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from handlfd.errors import HandlfdError
from handlfd.vocabulary import SkillConfig, default_skill_config

Ref = int | str | None


@dataclass(frozen=True)
class Step:
    """One skill of a sequence, its object and (for ``stack``) the object below."""

    skill: str
    obj: Ref = None
    onto: Ref = None
    style: str | None = None
    """How the demonstrator shows the skill (``"touch"`` for a locate), None: its usual way."""


#: The four benchmark scenarios of ``shared/spec/skills.md`` (thesis chapter 4).
SCENARIOS: dict[str, str] = {
    "scenario1": "pick_up@A,place,pick_up@B,stack@B:A",
    "scenario2": "locate@A,pick_up@B,stack@B:A,push@C",
    "scenario3": "pick_up@A,stack@A:B,push@C",
    "scenario4": "push@A,pick_up@B,place,push@C",
}

#: Named sequences beyond the benchmark: 20 reach-close-rise cycles at one object that never
#: moves (the repetitive motion of real grasping experiments).
SEQUENCES: dict[str, str] = {
    "reach_cycles": ",".join(["touch@A"] * 20),
}

#: Synthesizer-only ways of showing a skill: sequence name -> (skill, style).
STYLES: dict[str, tuple[str, str]] = {"touch": ("locate", "touch")}

SCENARIO_TITLES: dict[str, str] = {
    "scenario1": "Pick up, Place, Pick up, Stack",
    "scenario2": "Locate, Pick up, Stack, Push",
    "scenario3": "Pick up, Stack, Push",
    "scenario4": "Push, Pick up, Place, Push",
}

#: Short sequences that contain each skill, for template training (thesis 3.7: 9 per skill).
TEMPLATE_CONTEXTS: dict[str, tuple[str, ...]] = {
    "pick_up": ("pick_up@A,place", "pick_up@A,stack@A:B"),
    "move_with": ("pick_up@A,place", "pick_up@A,stack@A:B"),
    "place": ("pick_up@A,place",),
    "stack": ("pick_up@A,stack@A:B",),
    "move_to": ("pick_up@A,place", "push@A", "locate@A"),
    "push": ("push@A", "push@A,push@B"),
    "locate": ("locate@A", "locate@A,locate@B"),
}

_RISE_AFTER = {
    "pick_up": "move_with",
    "place": "move_to",
    "stack": "move_to",
    "push": "move_to",
    "locate": "move_to",
}


def _parse_ref(text: str, where: str) -> Ref:
    text = text.strip()
    if not text:
        raise HandlfdError(f"{where}: empty object after '@' or ':'.")
    if text.isdigit():
        value = int(text)
        if not 1 <= value <= 7:
            raise HandlfdError(f"{where}: object marker {value} is not in 1..7.")
        return value
    if len(text) == 1 and text.isalpha():
        return text.upper()
    raise HandlfdError(
        f"{where}: {text!r} is neither a marker id (1..7) nor a role letter (A, B, C)."
    )


def scenario_name(text: str) -> str | None:
    """The scenario ``text`` names ('scenario1', or '1'), None for a skill sequence."""
    name = text.strip().lower()
    if name.isdigit():
        name = f"scenario{name}"
    return name if name in SCENARIOS else None


def ids_text(ids: Sequence[int]) -> str:
    """Marker ids for a sentence: '3', '3 and 5', '1, 2 and 5'."""
    words = [str(i) for i in ids]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def parse_sequence(text: str, config: SkillConfig | None = None) -> list[Step]:
    """Parse and expand a sequence string (or a scenario name) into checked steps.

    Raises
    ------
    HandlfdError
        Unknown skill, bad object, or a grammar violation (after expansion).
    """
    config = config or default_skill_config()
    name = text.strip().lower()
    if name in SCENARIOS or (name.isdigit() and f"scenario{name}" in SCENARIOS):
        text = SCENARIOS[name if name in SCENARIOS else f"scenario{name}"]
    elif name in SEQUENCES:
        text = SEQUENCES[name]
    steps: list[Step] = []
    for i, raw in enumerate(t for t in text.split(",")):
        raw = raw.strip()
        where = f"sequence item {i + 1} {raw!r}"
        if not raw:
            raise HandlfdError(f"{where} is empty; separate skills with single commas.")
        skill, _, rest = raw.partition("@")
        skill, style = STYLES.get(skill.strip(), (skill.strip(), None))
        if skill not in config.skills:
            raise HandlfdError(
                f"{where}: unknown skill {skill!r}; known skills are {', '.join(config.names)} "
                f"and scenarios {', '.join(SCENARIOS)}."
            )
        obj: Ref = None
        onto: Ref = None
        if rest:
            first, _, second = rest.partition(":")
            obj = _parse_ref(first, where)
            if second:
                if skill != "stack":
                    raise HandlfdError(f"{where}: only stack takes a second object (':ONTO').")
                onto = _parse_ref(second, where)
        steps.append(Step(skill, obj, onto, style))
    if not any(s.skill in ("move_to", "move_with") for s in steps):
        expanded: list[Step] = []
        for s in steps:
            expanded.append(s)
            rise = _RISE_AFTER.get(s.skill)
            if rise:
                expanded.append(Step(rise))
        steps = expanded
    problem = config.sequence_problem([s.skill for s in steps])
    if problem:
        raise HandlfdError(f"the sequence breaks the grammar: {problem}.")
    return steps
