"""The tab's download buttons: one click, one file, named after its case, controllers
and time (`app.sharing.export`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from app.sharing import export
from app.views.overlay import Overlay
from sims import CONTROLLERS, SimulationConfig, SimulationResult

KINDS = {
    "csv": "Download runs (CSV)",
    "metrics": "Download metrics (CSV)",
    "npz": "Download runs (NPZ)",
    "json": "Download config (JSON)",
    "replay": "Download replay (HTML)",
}


def download(
    kind: str,
    config: SimulationConfig,
    results: dict[str, SimulationResult] | None,
    overlays: Sequence[Overlay],
    *,
    send: Callable[[str, bytes], None],
    notify: Callable[[str, str], None],
) -> None:
    """Send the file of `kind` (a key of `KINDS`): the config in force, or the runs shown
    (with the overlays), which the first run has to bring."""
    if kind == "json":
        shown = tuple(results) if results else CONTROLLERS  # the tab's set, once it ran
        send(export.file_name(config.case, shown, "config", "json"), config.to_json().encode())
        return
    if results is None:
        notify("Nothing to download yet", "Wait for the first run to finish.")
        return
    case, names = next(iter(results.values())).config.case, tuple(results)
    if kind == "replay":
        notify("Preparing the replay", "The HTML file downloads in a few seconds.")
        send(export.file_name(case, names, "replay", "html"), export.replay_html(results))
    elif kind == "csv":
        send(export.file_name(case, names, "runs", "csv"), export.results_csv(results, overlays))
    elif kind == "metrics":
        send(export.file_name(case, names, "metrics", "csv"), export.metrics_csv(results, overlays))
    else:
        send(export.file_name(case, names, "runs", "npz"), export.results_npz(results, overlays))
