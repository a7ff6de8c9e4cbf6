"""Enter-to-shown latency of a typed value: two-digit g0 values typed into the box
beside g0's slider with Playwright's `type`, then Enter, while the arm plays (headless
Chromium, 1600x1000). Prints the median and writes test-output/typed_latency.json.

    python -m bench.typed_latency              # 12 values
    python -m bench.typed_latency --count 30
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from chromium import OUTPUT, WAIT_MS, dashboard_page  # noqa: E402

from sims.cli.command import bounded, calling, manual_parser, run_command  # noqa: E402

SHOWN = "Number(document.querySelector('#sim-status')?.dataset.runs) >= {}"


def main(count: int = 12) -> None:
    """Type `count` values into g0's box, each followed by Enter, and time each to shown."""
    with dashboard_page(width=1600, height=1000, autoplay=True) as (page, session, _):
        uuid = session.controls.handle("antsmc.g0")._impl.uuid
        box = (
            page.locator(f'[id="{uuid}"]')
            .locator("xpath=..")
            .locator("input.mantine-NumberInput-input")
        )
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
        print(
            f"typed g0, Enter to shown: median {1000 * median:.0f} ms over {count} "
            f"(min {1000 * min(latencies):.0f}, max {1000 * max(latencies):.0f})"
        )
        OUTPUT.mkdir(exist_ok=True)
        (OUTPUT / "typed_latency.json").write_text(
            json.dumps({"median_s": median, "all_s": latencies}, indent=2)
        )


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.typed_latency", __doc__)
    parser.add_argument(
        "--count", type=bounded(int, 1), default=12, metavar="N", help="values to type"
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
