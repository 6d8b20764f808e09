"""Exports of runs to other tools' formats: a LeRobot dataset (:mod:`.lerobot`) of the
simulated robot's runs or of the demonstrations they reproduced (:mod:`.episodes`)."""
