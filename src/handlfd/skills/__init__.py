"""The task program; the skill definitions and grammar of :mod:`handlfd.vocabulary`."""

from handlfd.vocabulary import Skill, SkillConfig, default_skill_config, load_skill_config

__all__ = ["Skill", "SkillConfig", "default_skill_config", "load_skill_config"]
