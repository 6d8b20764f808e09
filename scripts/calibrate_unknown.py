"""Store the rule for segments no skill explains in a template file, its HMMs unchanged.

    python scripts/calibrate_unknown.py build/template-recordings \
        src/handlfd/segmentation/default_templates.json

Calibrated on what the segmenter makes of the labelled recordings under the folder: for the
shipped templates, those they were trained on (``handlfd synth templates --seed 0``), the same
with harsh noise (``--noise harsh``) and both at 4 Hz (``--hand-rate 4``), so that the skills
of a noisy or sparse recording do not read as unknown (calibrated on the realistic ones alone,
5 to 10 of 24 harsh recordings of the segmentation benchmark had a normal segment marked; with
the harsh ones but not at 4 Hz, 6 of 144 runs of ``benchmarks/bench_unseen.py --seed 580000``
were still refused, harsh noise at 4-15 Hz). ``make templates`` runs it after training.
"""

from __future__ import annotations

import sys

from handlfd.recording import read_recording
from handlfd.segmentation.templates import Templates
from handlfd.segmentation.training import calibrate_templates, find_labelled_recordings
from handlfd.workflow import process


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    recordings, path = argv
    templates = Templates.load(path)
    demos = [
        process(read_recording(f)).demonstration for f in find_labelled_recordings([recordings])
    ]
    calibrate_templates(templates, demos)
    templates.save(path)
    print(f"{path}: {templates.unknown.to_json() if templates.unknown else None}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
