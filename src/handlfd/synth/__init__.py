"""The virtual demonstrator: realistic recordings with ground truth.

A scripted human (:mod:`~handlfd.synth.demonstrator`) with a kinematic hand
(:mod:`~handlfd.synth.hand_model`) performs skill sequences
(:mod:`~handlfd.synth.scenarios`) on a table of cubes, seen by a camera with
switchable faults (:mod:`~handlfd.synth.noise`, :mod:`~handlfd.synth.sensor`).
"""

from handlfd.synth.noise import COMPONENTS, NoiseModel, noise_preset
from handlfd.synth.scenarios import SCENARIO_TITLES, SCENARIOS, parse_sequence
from handlfd.synth.synthesize import (
    TRUTH_FILE,
    Synthesized,
    Truth,
    synthesize,
    synthesize_templates,
)

__all__ = [
    "COMPONENTS",
    "SCENARIOS",
    "SCENARIO_TITLES",
    "TRUTH_FILE",
    "NoiseModel",
    "Synthesized",
    "Truth",
    "noise_preset",
    "parse_sequence",
    "synthesize",
    "synthesize_templates",
]
