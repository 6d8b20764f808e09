"""The skill vocabulary: the skill definitions and the grammar of which may follow which.

Not a stage of the pipeline: segmentation, skills, synthesis, the UI and the CLI all
speak it, so it lives below them all (like :mod:`handlfd.geometry`) and imports no stage.
"""

from handlfd.vocabulary.config import (
    START,
    Skill,
    SkillConfig,
    default_skill_config,
    load_skill_config,
)

__all__ = ["START", "Skill", "SkillConfig", "default_skill_config", "load_skill_config"]
