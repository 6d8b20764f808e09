"""A skill defined only in the config and in labelled recordings is recognised."""

from __future__ import annotations

import json
import logging
import shutil
from importlib import resources
from pathlib import Path

from handlfd.recording import read_recording
from handlfd.segmentation.segmenter import segment
from handlfd.skills import load_skill_config
from handlfd.synth import synthesize, synthesize_templates
from handlfd.workflow import process, train_templates

logging.getLogger("hmmlearn").setLevel(logging.ERROR)


def test_user_defined_skill_from_config_and_labels(tmp_path: Path) -> None:
    # "hover" is a new skill: its name exists only in this config and in the labels.
    text = resources.files("handlfd.vocabulary").joinpath("default_skills.toml").read_text()
    text = text.replace("[skills.locate]", "[skills.hover]").replace("locate", "hover")
    config_path = tmp_path / "skills.toml"
    config_path.write_text(text)
    config = load_skill_config(config_path)
    assert "hover" in config.names and "locate" not in config.names

    recs = synthesize_templates(tmp_path / "train", per_skill=4, seed=11)
    for folder in recs:
        labels = json.loads((folder / "labels.json").read_text())
        for seg in labels["segments"]:
            if seg["skill"] == "locate":
                seg["skill"] = "hover"
        (folder / "labels.json").write_text(json.dumps(labels))
        if folder.parent.name == "locate":
            shutil.move(folder, folder.parent.parent / f"hover_{folder.name}")
    templates = train_templates([tmp_path / "train"], skill_config=config)
    assert "hover" in templates.skill_names

    test = synthesize("scenario2", seed=123, hand_rate_hz=15)  # starts with a locate
    demo = process(test.recording).demonstration
    pred = segment(demo, templates, skill_config=config)
    assert pred.segments[0].skill == "hover"
    assert read_recording(recs[0], known_skills=config.names).labels is not None
