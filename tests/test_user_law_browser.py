"""A user law in the dashboard, served as a user starts it (`python -m app --law
examples/ismc.py`): a tab opened on a link with it among the controllers shows its gains'
folder, its curves and its metrics column, and a gain of it typed in the browser reruns it."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from chromium import FIRST_RUN_SHOWN, WAIT_MS, chromium_browser

ROOT = Path(__file__).resolve().parent.parent
RUNS = "Number(document.querySelector('#sim-status')?.dataset.runs)"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _column(page, label: str) -> list[str]:
    """The metrics table's cells of the row `label`."""
    row = page.locator("#metrics-table tr", has_text=label).first.inner_text()
    return [cell.strip() for cell in row.split("\t")][1:]


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_a_tab_of_a_dashboard_started_with_a_law_shows_it_and_reruns_its_typed_gain():
    port = _free_port()
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app",
            "--law",
            "examples/ismc.py",
            "--port",
            str(port),
            "--no-autoplay",
        ],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + WAIT_MS / 1000
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=1)
                break
            except OSError:
                assert server.poll() is None, server.stderr.read()
                assert time.monotonic() < deadline, "the dashboard never answered"
                time.sleep(0.2)
        with chromium_browser() as browser:
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/?controllers=antsmc,ismc")
            page.wait_for_function(FIRST_RUN_SHOWN, timeout=WAIT_MS, polling="raf")
            header = page.locator("#metrics-table tr").first.inner_text()
            assert [cell.strip() for cell in header.split("\t")][1:] == [
                "Proposed ANTSMC",
                "Integral SMC",
            ]
            assert page.get_by_text("show ISMC").count() == 1  # its curves' checkbox
            before = _column(page, "RMS e₁")
            runs = page.evaluate(RUNS)

            folder = page.locator(".mantine-Paper-root", has_text="Integral SMC").last
            folder.click(position={"x": 30, "y": 8})  # its gains' folder opens
            uuid = page.locator("label", has_text="k switching gain").get_attribute("for")
            box = (
                page.locator(f'[id="{uuid}"]')
                .locator("xpath=..")
                .locator("input.mantine-NumberInput-input")
            )
            box.click()
            box.press("Control+A")
            box.type("60", delay=30)
            box.press("Enter")
            page.wait_for_function(f"{RUNS} > {runs}", timeout=WAIT_MS)
            after = _column(page, "RMS e₁")
            assert after[0] == before[0] and after[1] != before[1]  # ISMC's column only
            page.close()
    finally:
        server.terminate()
        server.wait(timeout=30)
