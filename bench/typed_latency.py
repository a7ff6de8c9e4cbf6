"""Enter-to-shown latency of a typed value: two-digit g0 values typed into the box
beside g0's slider with Playwright's `type`, then Enter, while the arm plays (headless
Chromium, 1600x1000). Prints the median and writes test-output/typed_latency.json.

    python bench/typed_latency.py [values]
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from chromium import OUTPUT, WAIT_MS, dashboard_page  # noqa: E402

SHOWN = "Number(document.querySelector('#sim-status')?.dataset.runs) >= {}"


def main(count: int = 12) -> None:
    with dashboard_page(width=1600, height=1000, autoplay=True) as (page, session, _):
        uuid = session.controls.handle("antsmc.g0")._impl.uuid
        box = page.locator(f'[id="{uuid}"]').locator("xpath=..").locator(
            "input.mantine-NumberInput-input")
        latencies = []
        for i in range(count):
            assert session.worker.wait_idle(WAIT_MS / 1000)
            page.wait_for_timeout(500)
            assert session.playback.playing
            shown = session.runs_shown
            box.click()
            box.press("Control+A")
            box.type(str(20 + 3 * i))
            started = time.perf_counter()
            box.press("Enter")
            page.wait_for_function(SHOWN.format(shown + 1), timeout=WAIT_MS, polling="raf")
            latencies.append(time.perf_counter() - started)
        median = statistics.median(latencies)
        print(f"typed g0, Enter to shown: median {1000 * median:.0f} ms over {count} "
              f"(min {1000 * min(latencies):.0f}, max {1000 * max(latencies):.0f})")
        OUTPUT.mkdir(exist_ok=True)
        (OUTPUT / "typed_latency.json").write_text(json.dumps(
            {"median_s": median, "all_s": latencies}, indent=2))


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
