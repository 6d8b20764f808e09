"""Skill definitions, the grammar and (later) the task program."""

from handlfd.skills.config import Skill, SkillConfig, default_skill_config, load_skill_config

__all__ = ["Skill", "SkillConfig", "default_skill_config", "load_skill_config"]
