"""Make the README's screenshots of the web application and of the report.

    python scripts/screenshots.py [--run RUN] [--out docs]

Runs ``handlfd demo`` (unless --run gives a demo run folder), serves
``handlfd ui RUN``, drives Debian's chromium headless with playwright like a
user (play the demonstration, move cube 7, Run) and saves
``ui-demonstration.png``, ``ui-robot.png`` and ``report.png`` into --out.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _set_number(page, label: str, value: float) -> None:  # type: ignore[no-untyped-def]
    box = page.get_by_label(label)
    box.fill(f"{value:.3f}")
    box.press("Enter")


def _set_time(page, t: float) -> None:  # type: ignore[no-untyped-def]
    box = (
        page.locator("label", has_text="time [s]")
        .locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
        .locator("input[inputmode]")
    )
    box.fill(f"{t:.2f}")
    box.press("Enter")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="a handlfd demo run folder (default: run it)")
    parser.add_argument("--out", type=Path, default=Path("docs"), help="folder for the PNGs")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("needs Debian's chromium: apt-get install chromium")
    exe = [sys.executable, "-m", "handlfd"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        run = args.run
        if run is None:
            run = Path(tmp) / "demo"
            subprocess.run([*exe, "demo", "--out", str(run)], check=True, env=env)
        port = _port()
        server = subprocess.Popen(
            [*exe, "ui", str(run), "--port", str(port), "--home", str(Path(tmp) / "home")],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        try:
            assert server.stdout is not None
            for line in server.stdout:
                if "open http://" in line:
                    break
            else:
                sys.exit("handlfd ui did not start")
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium, args=ARGS)
                page = browser.new_page(viewport={"width": 1400, "height": 860})
                page.goto(f"http://localhost:{port}")
                page.wait_for_selector(".hl-seg", timeout=60_000)
                time.sleep(2)
                for button in page.locator(".mantine-Notification-closeButton").all():
                    button.click()
                _set_time(page, 3.6)
                time.sleep(2)
                page.screenshot(path=args.out / "ui-demonstration.png")
                page.get_by_label("move object").click()
                page.get_by_role("option", name="cube 7").click()
                time.sleep(0.5)
                x = float(page.get_by_label("x [m]").input_value())
                y = float(page.get_by_label("y [m]").input_value())
                _set_number(page, "x [m]", x + 0.06)
                _set_number(page, "y [m]", y - 0.05)
                time.sleep(0.5)
                page.get_by_role("button", name="Place object").click()
                page.get_by_role("button", name="Run").click()
                page.get_by_text("Result:").first.wait_for(timeout=300_000)
                page.get_by_label("play").uncheck()
                _set_time(page, 9.0)
                time.sleep(2)
                for button in page.locator(".mantine-Notification-closeButton").all():
                    button.click()
                page.locator("text=Result:").first.scroll_into_view_if_needed()
                page.screenshot(path=args.out / "ui-robot.png")
                report = browser.new_page(viewport={"width": 1200, "height": 1400})
                report.goto((run / "report.html").resolve().as_uri())
                report.wait_for_load_state("load")
                report.screenshot(path=args.out / "report.png")
                browser.close()
        finally:
            server.terminate()
            server.wait(timeout=10)
    for name in ("ui-demonstration.png", "ui-robot.png", "report.png"):
        print(args.out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
