"""Bad values on the command line: one sentence and exit status 2, never a traceback or a run.

Every case is a real recording (``handlfd synth``) and its program (``handlfd program``);
the last test fuzzes every numeric option of every verb that takes numbers.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import typer.main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handlfd.cli import app, main
from handlfd.errors import ConfigError
from handlfd.generalization.relocation import relocation_problems
from handlfd.processing import ProcessingConfig
from handlfd.recording import read_recording
from handlfd.skills.program import Program


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict[str, Path]:
    """A small scenario1 recording (4 Hz hand) and its task program."""
    root = tmp_path_factory.mktemp("bad-values")
    rec, program = root / "rec", root / "program.json"
    args = ["synth", "scenario1", "--out", str(rec), "--seed", "7", "--hand-rate", "4"]
    assert main(args) == 0
    assert main(["program", str(rec), "--out", str(program)]) == 0
    return {"root": root, "rec": rec, "program": program}


def _refused(argv: list[str], capsys) -> str:
    """The one error sentence of a refused command (exit status 2)."""
    capsys.readouterr()
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert "Traceback" not in err and "Usage:" not in err and "╭" not in err, err
    lines = [line for line in err.splitlines() if "handlfd: error:" in line]
    assert len(lines) == 1, err
    assert "[/]" not in err and "[bold" not in err, err  # no markup shown as text
    return " ".join(err[err.index("handlfd: error:") :].split())


def _objects(program: Path) -> dict[int, tuple[float, float]]:
    data = json.loads(program.read_text())["objects"]
    return {int(k): (v["position"][0], v["position"][1]) for k, v in data.items()}


def _task_objects(program: Path) -> list[int]:
    steps = json.loads(program.read_text())["steps"]
    return list(dict.fromkeys(s["object"] for s in steps if s.get("object") is not None))


# -- process --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("option", "value", "said"),
    [
        ("--max-gap", "-1", "--max-gap"),
        ("--max-gap", "nan", "--max-gap"),
        ("--rate", "100000", "at most 1000 Hz"),
        ("--rate", "nan", "--rate"),
        ("--tcp-cutoff", "0", "--tcp-cutoff"),
        ("--object-cutoff", "inf", "--object-cutoff"),
    ],
)
def test_process_refuses_bad_settings_before_any_work(made, tmp_path, capsys, option, value, said):
    out = tmp_path / "run"
    sentence = _refused(["process", str(made["rec"]), "--out", str(out), option, value], capsys)
    assert said in sentence
    assert not out.exists()


def test_a_singular_smoother_is_a_sentence_not_a_linalg_error(made, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["process", str(made["rec"]), "--out", str(out), "--no-plots"]
    sentence = _refused([*argv, "--rate", "1000", "--object-cutoff", "0.01"], capsys)
    assert "numerically singular" in sentence and "--rate" in sentence
    assert not out.exists()


def test_processing_config_checks_every_setting() -> None:
    ProcessingConfig()  # the defaults are valid
    ProcessingConfig(max_gap_s=math.inf, smoother_order=2, rate_hz=1000.0)
    bad = [
        {"rate_hz": 0.0},
        {"rate_hz": 1000.5},
        {"tcp_cutoff_hz": -1.0},
        {"object_cutoff_hz": 1e-12},
        {"orientation_cutoff_hz": math.nan},
        {"shape_cutoff_hz": math.inf},
        {"smoother_order": 1},
        {"smoother_order": 2.5},
        {"adaptive_range": 0.5},
        {"hand_near_m": 0.0},
        {"static_motion_m": -0.01},
        {"hand_filter": "kalman"},
        {"camera_up": (0.0, 0.0, 0.0)},
    ]
    for kwargs in bad:
        with pytest.raises(ConfigError) as info:
            ProcessingConfig(**kwargs)  # type: ignore[arg-type]
        name = next(iter(kwargs))
        said = str(info.value)
        assert said.count(".") >= 1 and "\n" not in said
        assert name in said or name.split("_")[0] in said, said


# -- adapt and simulate ---------------------------------------------------------------------


def test_adapt_refuses_a_nan_move_before_teaching(made, tmp_path, capsys, monkeypatch) -> None:
    import handlfd.cli.robot as robot

    def must_not_teach(*args, **kwargs):
        raise AssertionError("the demonstration was taught before the move was checked")

    monkeypatch.setattr(robot, "_teach", must_not_teach)
    obj = _task_objects(made["program"])[0]
    for source in (made["rec"], made["program"]):
        out = tmp_path / "run"
        argv = ["adapt", str(source), "--move", f"{obj}=nan,0", "--out", str(out)]
        sentence = _refused(argv, capsys)
        assert f"object {obj} must be numbers" in sentence and "nan" in sentence
        assert not out.exists()


def test_adapt_refuses_off_the_table_and_onto_a_cube_with_the_ui_sentence(
    made, tmp_path, capsys
) -> None:
    program = Program.load(made["program"])
    objects = _objects(made["program"])
    a, b = sorted(objects)[:2]
    onto = (objects[b][0] - objects[a][0] + 0.001, objects[b][1] - objects[a][1])
    for move in ((5.0, 5.0), onto):
        expected = relocation_problems(program, {a: (*move, 0.0)})
        assert expected, move  # the web application refuses this move
        out = tmp_path / "run"
        argv = ["adapt", str(made["program"]), "--move", f"{a}={move[0]},{move[1]}"]
        sentence = _refused([*argv, "--out", str(out)], capsys)
        assert sentence == "handlfd: error: " + expected[0]
        assert not out.exists()


def test_adapt_out_of_reach_says_what_adapt_can_do(made, tmp_path, capsys) -> None:
    """Objects moved to far corners of the table: no base reaches them all; the sentence
    names only options adapt has (it takes --base, like simulate)."""
    objects = _objects(made["program"])
    first, second = _task_objects(made["program"])[:2]
    corners = {first: (-0.47, -0.4), second: (0.75, 0.43)}
    argv = ["adapt", str(made["program"]), "--out", str(tmp_path / "run")]
    for k, (x, y) in corners.items():
        argv += ["--move", f"{k}={x - objects[k][0]:.4f},{y - objects[k][1]:.4f}"]
    sentence = _refused(argv, capsys)
    assert "out of the arm's reach" in sentence
    named = set(re.findall(r"--[a-z][a-z-]*", sentence))
    assert named, sentence
    assert main(["adapt", "--help"]) == 0
    help_text = capsys.readouterr().out
    assert all(option in help_text for option in named), (named, sentence)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("base", ["nan,0", "0.1,0.2,inf", "inf,-inf"])
def test_simulate_refuses_a_non_finite_base(made, tmp_path, capsys, base) -> None:
    out = tmp_path / "run"
    argv = ["simulate", str(made["program"]), "--base", base, "--out", str(out)]
    assert "--base" in _refused(argv, capsys)
    assert not out.exists()


# -- recordings with whole rows of NaN ------------------------------------------------------


def test_rows_of_nan_do_not_leak_numpy_warnings(made, tmp_path) -> None:
    rec = tmp_path / "rec"
    shutil.copytree(made["rec"], rec)
    for name in ("hand_trajectory.csv", "object_trajectory.csv", "coordinate_frame.csv"):
        path = rec / name
        lines = path.read_text().splitlines()
        for i in range(10, 14):
            lines[i] = ",".join(["nan"] * len(lines[i].split(",")))
        path.write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        recording = read_recording(rec)
    assert recording.repairs.hand_rows_without_time >= 4


# -- usage errors ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["process", "REC", "--bogus", "3"], "no such option: --bogus"),
        (["process", "REC"], "missing option '--out'"),
        (["adapt", "program.json", "--out", "run"], "missing option '--move'"),
        (["process"], "missing argument 'REC'"),
        (["process", "REC", "--out", "run", "--rate", "fast"], "'--rate'"),
        (["no-such-verb"], "no such command"),
        (["bench", "segmentation", "--bogus"], "bench segmentation --help"),
    ],
)
def test_usage_errors_are_one_sentence_with_status_2(argv, said, capsys) -> None:
    sentence = _refused(argv, capsys)
    assert said in sentence and sentence.endswith("--help`.")


def test_help_documents_exit_status_3(capsys) -> None:
    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "3 the simulated task ran and failed" in text
    readme = " ".join((Path(__file__).parents[1] / "README.md").read_text().split())
    assert "3 the task ran and failed" in readme


# -- every numeric option fuzzed ------------------------------------------------------------

#: Verbs the fuzz leaves out: they need a camera, run a server, or synthesize dozens of
#: recordings per call (their numeric options are counts and seeds), or run the whole chain
#: on every recording of a folder (batch: its count, --workers, is tried in test_batch.py).
SKIPPED = {"record", "ui", "bench segmentation", "bench simulation", "batch"}


def _numeric_options() -> list[tuple[str, str, type]]:
    """(verb, option, int or float) of every numeric option of every verb."""
    out = []

    def walk(cmd, path):
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                yield from walk(sub, [*path, name])
        else:
            yield " ".join(path), cmd

    for verb, cmd in walk(typer.main.get_command(app), []):
        for p in cmd.params:
            # Click's type of the value: "int", "float" (ranges too: "int range").
            name = str(getattr(p.type, "name", ""))
            kind = int if name.startswith("int") else float if name.startswith("float") else None
            if kind is not None and getattr(p, "opts", None):
                out.append((verb, p.opts[0], kind))
    return out


NUMERIC = _numeric_options()
SPECIAL = ["nan", "inf", "-inf", "0", "-1", "1e12", "-1e12", "1e-12"]


def test_the_fuzz_covers_the_numeric_verbs() -> None:
    verbs = {v for v, _, _ in NUMERIC}
    assert {"synth", "process", "calibrate", "import fpha", "export rosbag"} <= verbs
    assert ("process", "--max-gap", float) in NUMERIC


def _values(kind: type) -> st.SearchStrategy[str]:
    if kind is int:
        drawn = st.integers(min_value=-(10**12), max_value=10**12).map(str)
    else:
        drawn = st.floats(allow_nan=True, allow_infinity=True).map(repr)
    return st.one_of(st.sampled_from(SPECIAL), drawn)


def _base_args(verb: str, made: dict[str, Path], out: Path, shared: Path | None) -> list[str]:
    rec = str(made["rec"])
    if verb == "synth":
        return ["synth", "scenario1", "--hand-rate", "4", "--out", str(out)]
    if verb == "process":
        return ["process", rec, "--out", str(out), "--no-plots"]
    if verb == "calibrate":
        image = made["root"] / "blank.png"
        if not image.exists():
            import imageio.v3 as iio

            iio.imwrite(image, np.zeros((48, 64, 3), dtype=np.uint8))
        return ["calibrate", str(image), "--out", str(out.with_suffix(".json"))]
    if verb == "import fpha":
        if shared is None:
            pytest.skip("no FPHA sample in ../shared/data")
        skeleton = next(iter(sorted((shared / "fpha").glob("*/*/*/skeleton.txt"))), None)
        if skeleton is None:
            pytest.skip("no FPHA sample in ../shared/data")
        return ["import", "fpha", str(skeleton), "--out", str(out)]
    if verb == "export rosbag":
        return ["export", "rosbag", rec, "--out", str(out.with_suffix(".bag"))]
    raise AssertionError(f"no prepared input for {verb}: add one")


_COUNTER = itertools.count()


@pytest.mark.parametrize(
    ("verb", "option", "kind"),
    [n for n in NUMERIC if n[0] not in SKIPPED],
    ids=lambda v: v if isinstance(v, str) else v.__name__,
)
def test_numeric_options_exit_0_2_or_3_with_one_sentence(made, capsys, verb, option, kind):
    from tests.conftest import shared_data_dir

    shared = shared_data_dir()

    def run_one(value: str) -> None:
        out = made["root"] / f"fuzz-{next(_COUNTER)}"
        argv = [*_base_args(verb, made, out, shared), f"{option}={value}"]
        capsys.readouterr()
        status = main(argv)
        err = capsys.readouterr().err
        assert status in (0, 2, 3), f"{argv}: exit {status}\n{err}"
        assert "Traceback" not in err, f"{argv}\n{err}"
        if status == 2:
            assert err.count("handlfd: error:") == 1, f"{argv}\n{err}"
            assert "[/]" not in err and "[bold" not in err, f"{argv}\n{err}"
            assert "Usage:" not in err, f"{argv}\n{err}"

    # Every special value every time; then a few drawn ones, the same in every run (a fuzz
    # that finds something finds it again, in CI too).
    for special in SPECIAL:
        run_one(special)
    settings(
        max_examples=3,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture],
    )(given(value=_values(kind))(run_one))()
