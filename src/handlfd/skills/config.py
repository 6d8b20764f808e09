"""The skill definitions and the grammar, importable here as before.

They live in :mod:`handlfd.vocabulary` (with ``default_skills.toml``), below the
stages, because segmentation needs them as much as the skills stage does.
"""

from handlfd.vocabulary.config import (
    START,
    Skill,
    SkillConfig,
    default_skill_config,
    load_skill_config,
)

__all__ = ["START", "Skill", "SkillConfig", "default_skill_config", "load_skill_config"]
