"""The web application in a real browser: Debian's chromium, headless, driven by playwright.

``handlfd ui`` runs as a subprocess (the real command), chromium renders the
page (WebGL on SwiftShader) and the test works it like a user: reads the
segment timeline, has an invalid correction refused, moves a boundary, moves
an object through the number fields, presses Run and waits for the result,
exports the report and opens it. Screenshots are kept in
``build/test-artifacts`` (or $HANDLFD_ARTIFACTS).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import REPO, free_port, synth_cached

pytest.importorskip("viser", reason="the ui extra (viser) is not installed")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)"
)
CHROME_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader"]  # fmt: skip


def artifacts_dir() -> Path:
    path = Path(os.environ.get("HANDLFD_ARTIFACTS", REPO / "build" / "test-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A scenario-1 recording without labels (the application segments it) and its truth."""
    synth = synth_cached("scenario1", 11)
    rec = synth.write(tmp_path_factory.mktemp("ui") / "rec")
    truth = [s["skill"] for s in json.loads((rec / "labels.json").read_text())["segments"]]
    (rec / "labels.json").unlink()
    return rec, truth


@contextlib.contextmanager
def serving(args: list[str], home: Path) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """``handlfd ui ARGS --port P --home HOME`` running (the real command): its address
    once it says it is open, and the process; terminated at the end."""
    port = free_port()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "handlfd", "ui", *args, "--port", str(port), "--home", str(home)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    url = f"http://localhost:{port}"
    deadline = time.monotonic() + 90
    log: list[str] = []
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            pytest.fail("handlfd ui exited early:\n" + "".join(log))
        log.append(line)
        if "open http://" in line:
            break
    else:
        proc.kill()
        pytest.fail("handlfd ui did not come up in 90 s:\n" + "".join(log))
    # Its output is read on (and dropped), so that the server never blocks on a full pipe.
    reader = threading.Thread(target=proc.stdout.read, daemon=True)
    reader.start()
    try:
        yield url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        reader.join(timeout=10)
        proc.stdout.close()


@pytest.fixture(scope="module")
def server(recording: tuple[Path, list[str]], tmp_path_factory: pytest.TempPathFactory):
    rec, _ = recording
    with serving([str(rec)], tmp_path_factory.mktemp("home")) as (url, proc):
        yield url, rec, proc


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROME_ARGS)
        yield b
        b.close()


@pytest.fixture(autouse=True)
def _pages_closed(request: pytest.FixtureRequest) -> Iterator[None]:
    """The pages a test opened are closed after it: a 3D page left open keeps rendering
    (in software) and slows the tests after it."""
    yield
    if "browser" in request.fixturenames:
        for context in request.getfixturevalue("browser").contexts:
            context.close()


def _panel_text(page) -> str:  # type: ignore[no-untyped-def]
    return page.inner_text("body")


def test_ui_corrects_relocates_runs_and_exports(server, browser, recording, tmp_path) -> None:  # type: ignore[no-untyped-def]
    url, rec, _ = server
    _, truth = recording
    page = browser.new_page(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)

    # The timeline shows the skills handlfd found; on this recording they are the true ones.
    page.wait_for_selector(".hl-seg", timeout=60_000)
    skills = [s.get_attribute("data-skill") for s in page.query_selector_all(".hl-seg")]
    assert skills == truth
    assert "segments from handlfd's segmentation" in _panel_text(page)

    # An edit the grammar forbids is refused with its reason and changes nothing.
    page.get_by_label("segment", exact=True).click()
    page.get_by_role("option", name=re.compile(r"^2: move_with")).click()
    page.get_by_label("skill", exact=True).click()
    page.get_by_role("option", name="place", exact=True).click()
    page.get_by_role("button", name="Apply skill and object").click()
    page.get_by_text("refused by the grammar").first.wait_for(timeout=20_000)
    assert "may not come after 'pick_up'" in _panel_text(page)
    assert [s.get_attribute("data-skill") for s in page.query_selector_all(".hl-seg")] == truth
    assert not (rec / "labels.json").exists()

    # A boundary moved to the slider's time is saved to the recording's labels.json.
    selected = page.get_by_label("segment", exact=True).input_value()
    start2 = float(re.match(r"2: move_with\(\d\) ([\d.]+)-", selected).group(1))  # type: ignore[union-attr]
    new_start = round(start2 + 0.2, 2)
    # The number box beside the slider (the label names the slider itself).
    time_box = (
        page.locator("label", has_text="time [s]")
        .locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
        .locator("input[inputmode]")
    )
    time_box.fill(str(new_start))
    time_box.press("Enter")
    page.get_by_role("button", name="Move start to the time").click()
    page.get_by_text(f"now starts at {new_start:.2f} s").first.wait_for(timeout=20_000)
    saved = json.loads((rec / "labels.json").read_text())
    assert saved["source"] == "handlfd ui"
    assert [s["skill"] for s in saved["segments"]] == truth
    assert saved["segments"][1]["start"] == pytest.approx(new_start, abs=1e-6)

    # Move cube 7 through the number fields, then Run.
    page.get_by_label("move object").click()
    page.get_by_role("option", name="cube 7").click()
    x_box, y_box = page.get_by_label("x [m]"), page.get_by_label("y [m]")
    time.sleep(0.5)
    x0, y0 = float(x_box.input_value()), float(y_box.input_value())
    for box, value in ((x_box, x0 + 0.05), (y_box, y0 - 0.04)):
        box.fill(f"{value:.3f}")
        box.press("Enter")
    time.sleep(0.5)
    page.get_by_role("button", name="Place object").click()
    page.get_by_text("cube 7 will start at").first.wait_for(timeout=20_000)
    page.get_by_role("button", name="Run").click()
    page.get_by_text("Result:").first.wait_for(timeout=240_000)
    text = _panel_text(page)
    assert "Result: success" in text, text
    time.sleep(2.0)  # the robot plays in the 3D view
    page.screenshot(path=artifacts_dir() / "ui.png")

    runs = sorted((rec.parent / f"{rec.name}-ui").glob("run-*"))
    assert len(runs) == 1
    execution = json.loads((runs[0] / "adapted" / "execution.json").read_text())
    assert execution["success"] is True
    moves = json.loads((runs[0] / "run.json").read_text())["relocation"]["moves"]
    assert moves["7"][:2] == pytest.approx([0.05, -0.04], abs=2e-3)

    # Export the report and open it in the same browser: no console errors.
    with page.expect_download(timeout=60_000) as download_info:
        page.get_by_role("button", name="report (HTML)").click()
    report = tmp_path / "report.html"
    download_info.value.save_as(report)
    assert errors == [], errors
    view = browser.new_page()
    report_errors: list[str] = []
    view.on("console", lambda m: report_errors.append(m.text) if m.type == "error" else None)
    view.on("pageerror", lambda e: report_errors.append(str(e)))
    view.on("requestfailed", lambda r: report_errors.append(f"failed request {r.url}"))
    view.goto(report.as_uri())
    view.wait_for_load_state("load")
    assert "The adapted run" in view.inner_text("body")
    assert view.evaluate("document.querySelectorAll('video').length") >= 1
    view.screenshot(path=artifacts_dir() / "report.png", full_page=False)
    assert report_errors == [], report_errors


def test_a_run_that_fails_says_why_in_the_robot_panel(server, browser) -> None:  # type: ignore[no-untyped-def]
    """Cubes 1 and 7 (both picked) moved to opposite corners of the table: no robot base
    reaches both. The Robot panel says why the run did not happen, and keeps saying it."""
    url, _, _ = server
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.goto(url)
    page.wait_for_selector(".hl-seg", timeout=60_000)
    for cube, (x, y) in ((1, (0.78, -0.48)), (7, (-0.52, 0.48))):
        page.get_by_label("move object").click()
        page.get_by_role("option", name=f"cube {cube}").click()
        time.sleep(0.5)
        placed = page.get_by_text(f"cube {cube} will start at ({x:.3f}, {y:.3f}) m").first
        for _ in range(3):  # a number typed while the box is refreshed can be lost: again
            for box, value in ((page.get_by_label("x [m]"), x), (page.get_by_label("y [m]"), y)):
                box.fill(f"{value:.3f}")
                box.press("Enter")
            time.sleep(0.5)
            page.get_by_role("button", name="Place object").click()
            try:
                placed.wait_for(timeout=10_000)
                break
            except sync_api.TimeoutError:
                continue
        placed.wait_for(timeout=10_000)  # where the test put it, or the test fails here
    page.get_by_role("button", name="Run").click()
    page.wait_for_function(
        "() => /Not run:|Result:/.test(document.body.innerText)", timeout=240_000
    )
    time.sleep(3.0)  # it stays: no "running..." left behind
    text = _panel_text(page)
    assert "Not run:" in text and "running…" not in text, text
    assert "reach" in text, text
    page.screenshot(path=artifacts_dir() / "ui-failed-run.png")


def test_recording_a_video_shows_each_skill_while_it_is_recorded(  # type: ignore[no-untyped-def]
    browser, pushes_video, tmp_path
) -> None:
    """Record a video file in the application: each skill shows once it is final (a line
    and a block on the timeline), the first while the frames are still tracked; then the
    recording opens with them."""
    video, demo = pushes_video
    n_frames = demo.recording.n_hand_samples
    with serving([], tmp_path / "home") as (url, _):
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_selector(".hl-seg", timeout=60_000)  # the demonstration it opened
        source = (  # the text box beside the label (the label names no input)
            page.locator("label", has_text="camera index or video file")
            .locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
            .locator("input")
        )
        source.fill(str(video))
        source.press("Enter")
        time.sleep(0.5)
        page.get_by_role("button", name="Record", exact=True).click()
        # (skills shown, timeline blocks, frame being tracked) when the first skill shows.
        # How many more are final before the end is the online segmenter's to decide (here
        # the pushed cube hides under the hand, which holds the next cut back).
        seen = page.wait_for_function(
            """() => {
                const text = document.body.innerText;
                const shown = text.match(/Skills while recording: (\\d+) at/);
                const frame = text.match(/finding the hand and markers: frame (\\d+)/);
                const blocks = document.querySelectorAll('.hl-seg').length;
                return shown && frame && +shown[1] >= 1 ? [+shown[1], blocks, +frame[1]] : null;
            }""",
            timeout=120_000,
            polling=100,
        ).json_value()
        page.screenshot(path=artifacts_dir() / "ui-recording.png")
        # The skill showed while the video was tracked, its block on the timeline with it,
        # well before the last frame.
        assert seen[0] >= 1 and seen[1] == seen[0], seen
        assert seen[2] < n_frames - 10, (seen, n_frames)

        page.get_by_text("segments from the segmentation while recording").wait_for(timeout=120_000)
        lines = re.findall(r"^\d+: (\w+)\(\d\) ", _panel_text(page), flags=re.M)
        skills = [s.get_attribute("data-skill") for s in page.query_selector_all(".hl-seg")]
        assert skills == lines[: len(skills)] and len(skills) >= 3, (skills, lines)
        rec = tmp_path / "home" / "recordings" / "rec-001"
        saved = json.loads((rec / "segments.json").read_text())
        assert [s["skill"] for s in saved["segments"]] == skills
        page.screenshot(path=artifacts_dir() / "ui-recorded.png")
        assert errors == [], errors


def test_a_motion_no_skill_explains_shows_in_the_timeline(browser, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The recording of scenario 1 (seed 11) with a wave after its first move_to: the
    application marks the segment holding it unknown on the timeline and says why it makes
    no program (the time span)."""
    from handlfd.synth import synthesize

    rec = synthesize("scenario1", seed=11, noise="realistic", foreign=("wave",)).write(
        tmp_path / "rec"
    )
    (rec / "labels.json").unlink()
    with serving([str(rec)], tmp_path / "home") as (url, _):
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(url)
        page.wait_for_selector(".hl-seg", timeout=60_000)
        marked = page.query_selector_all('.hl-seg[data-unknown="true"]')
        assert len(marked) == 1
        title = marked[0].get_attribute("title") or ""
        assert "UNKNOWN" in title, title
        span = re.search(r"(\d+\.\d\d)-(\d+\.\d\d) s", title)
        assert span is not None, title
        page.wait_for_function(
            "() => /No task program:/.test(document.body.innerText)", timeout=60_000
        )
        text = " ".join(_panel_text(page).split())
        assert f"from {span[1]} s to {span[2]} s" in text, text
        page.screenshot(path=artifacts_dir() / "ui-unknown-motion.png")
