"""Nominal-result-to-bands latency of the robustness panel: a dashboard with one tab open in
headless Chromium (1600x1000), the arm playing, the Monte Carlo ticked in the page with N
plants, the paper's three controllers at the defaults (Case 1, 20 s). Each repeat moves
the duration away and back, and times from the defaults' nominal result (the panel's
`on_result`) to the page's status saying the bands of all N plants are done. Prints the
median, and the process's first Monte Carlo timed from the tick (it also loads the kernels
from numba's disk cache), and writes test-output/bands_latency.json. `--paused` does the
same with the arm paused: headless Chromium draws the playing arm in software, on the CPU
the bands run on (~1.8 of this machine's 2 cores), where a browser with a GPU does not.

    python -m bench.bands_latency                  # 200 plants, median of 3
    python -m bench.bands_latency --plants 50 --repeats 5
    python -m bench.bands_latency --paused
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

from app.panels.robustness import MAX_PLANTS  # noqa: E402
from sims.cli.command import bounded, calling, manual_parser, run_command  # noqa: E402

STATUS = "document.querySelector('#robustness-status')?.textContent"
DONE = STATUS + ".startsWith('done: {0} of {0}')"
AWAY = {"duration": 19.0}  # another nominal run, whose Monte Carlo the return cancels


def main(plants: int = 200, repeats: int = 3, paused: bool = False) -> None:
    """Time `repeats` Monte Carlos of `plants` plants from the nominal result to shown."""
    if plants > MAX_PLANTS or plants % 10:
        raise SystemExit(
            f"error: --plants: expects a multiple of 10 from 10 to {MAX_PLANTS}, got {plants}"
        )
    with dashboard_page(width=1600, height=1000, autoplay=not paused) as (page, session, _):
        defaults = session.config
        panel = session.robustness
        results_at: list[float] = []
        on_result = panel.on_result

        def timed(outcome) -> None:
            if outcome.config == defaults:
                results_at.append(time.monotonic())
            on_result(outcome)

        panel.on_result = timed
        panel.plants.value = plants
        page.get_by_role("tab", name="Robustness").click(force=True)
        ticked = time.monotonic()
        page.get_by_text("Monte Carlo", exact=True).click(force=True)
        page.wait_for_function(DONE.format(plants), timeout=10 * WAIT_MS, polling="raf")
        first = time.monotonic() - ticked  # the process's first: loads the kernels too
        latencies = []
        for _ in range(repeats):
            assert session.apply_config(defaults.with_values(AWAY))
            assert session.worker.wait_idle(WAIT_MS / 1000)
            # Its Monte Carlo has started: the status no longer shows the last one's "done".
            page.wait_for_function(f"!{DONE.format(plants)}", timeout=WAIT_MS, polling="raf")
            page.wait_for_timeout(300)
            assert session.playback.playing != paused
            shown = len(results_at)
            assert session.apply_config(defaults)
            page.wait_for_function(DONE.format(plants), timeout=WAIT_MS, polling="raf")
            done = time.monotonic()
            assert len(results_at) == shown + 1
            latencies.append(done - results_at[-1])
        median = statistics.median(latencies)
        names = ", ".join(session.results)
        arm = "paused" if paused else "playing"
        print(
            f"bands of {plants} plants ({names}), arm {arm}, nominal result to shown: median "
            f"{median:.2f} s over {repeats} (min {min(latencies):.2f}, "
            f"max {max(latencies):.2f}); the process's first, from the tick: {first:.2f} s"
        )
        OUTPUT.mkdir(exist_ok=True)
        (OUTPUT / "bands_latency.json").write_text(
            json.dumps(
                {
                    "plants": plants,
                    "controllers": list(session.results),
                    "arm": arm,
                    "median_s": median,
                    "all_s": latencies,
                    "first_from_tick_s": first,
                },
                indent=2,
            )
        )


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.bands_latency", __doc__)
    parser.add_argument(
        "--plants",
        type=bounded(int, 10),
        default=200,
        metavar="N",
        help="plants per controller (the panel's slider: 10-500, by 10)",
    )
    parser.add_argument(
        "--repeats", type=bounded(int, 1), default=3, metavar="R", help="Monte Carlos timed"
    )
    parser.add_argument(
        "--paused",
        action="store_true",
        help="with the arm paused (no software drawing beside the bands)",
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
