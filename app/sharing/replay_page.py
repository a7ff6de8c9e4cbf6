"""The replay page: one self-contained HTML file of a comparison, opened from disk with no
server (`python -m app.replay` writes it, a tab's "Download replay (HTML)" sends it): the
arm's animation recorded with viser's scene serializer (the robot's URDF once, then per
frame only the orientations of its moving joints, of the arm and of a ghost at the
reference, at `FRAME_RATE`), the run's plots as SVGs drawn by `sims.paper.figures` (every
controller of the page in its colour, a panel per joint), the metrics, and the config as
JSON (which the dashboard's "Load config" takes back)."""

from __future__ import annotations

import base64
import contextlib
import html
import io
import re

import numpy as np
from matplotlib.figure import Figure

from app.runtime.viser_compat import drawn_joints
from app.views.joint_poses import (
    held_angles,
    joint_frames,
    joint_map,
    joint_offsets,
    joint_orientations,
)
from app.views.staging import staging
from sims.config import CONTROLLER_NAMES
from sims.metric_table import comparison_rows
from sims.paper import figures
from sims.result import SimulationResult

FRAME_RATE = 30.0  # poses per simulated second, about what a browser draws
GHOST_COLOR = (0.35, 0.55, 0.95, 0.28)
PLOTTED = ("positions", "errors", "torques")  # the figures of the run's case, errors log
ARM_SHOWN = "antsmc"


def scene_html(result: SimulationResult) -> str:
    """The viser player page with the arm following `result` and its ghost the reference."""
    import viser
    from viser.extras import ViserUrdf

    from app.views.scene import load_urdf

    robot = result.config.robot_model
    stage = staging(robot)
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner regardless
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.scene.configure_default_lights(cast_shadow=False)
        server.scene.add_grid(
            "/ground",
            width=stage.ground,
            height=stage.ground,
            cell_size=stage.ground_cell,
            plane="xy",
            shadow_opacity=0.0,
        )
        server.initial_camera.position, server.initial_camera.look_at = stage.camera
        urdf = load_urdf(robot.urdf)
        drawn = [
            ViserUrdf(server, urdf, root_node_name="/arm"),
            ViserUrdf(server, urdf, root_node_name="/ghost", mesh_color_override=GHOST_COLOR),
        ]
        arms = [joint_frames(arm) for arm in drawn]
        duration = float(result.time[-1])
        times = np.linspace(0.0, duration, max(2, int(duration * FRAME_RATE) + 1))
        tracks = []
        for arm, (handles, actuated, origin_wxyz, axes), angles in zip(
            drawn, arms, (result.q, result.q_des), strict=True
        ):
            names = [drawn_joints(arm).joints[i].name for i in actuated]
            held = held_angles(result, angles, times, joint_map(names, robot))
            tracks.append(joint_orientations(origin_wxyz[actuated], axes, held))
            # Every frame at zero angle, fixed ones for good; the serializer's snapshot
            # below takes these poses as the recording's start.
            for handle, wxyz, offset in zip(handles, origin_wxyz, joint_offsets(arm), strict=True):
                handle.wxyz = wxyz
                handle.position = offset
        serializer = server.get_scene_serializer()
        moving = [
            (handles, actuated, np.any(np.ptp(track, axis=0) > 0, axis=-1))
            for (handles, actuated, _, _), track in zip(arms, tracks, strict=True)
        ]
        for frame in range(len(times)):
            if frame:
                serializer.insert_sleep(float(times[frame] - times[frame - 1]))
            for (handles, actuated, moves), track in zip(moving, tracks, strict=True):
                for k, i in enumerate(actuated):
                    if moves[k]:  # a locked joint never moves: no messages for it
                        handles[i].wxyz = track[frame, k]
        return serializer.as_html()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def replay_figures(results: dict[str, SimulationResult]) -> list[Figure]:
    """The case's figures the page shows (positions, |e| on a log axis, torques), each
    drawing every controller of `results`."""
    case = next(iter(results.values())).config.case
    drawn = []
    for quantity in PLOTTED:
        variant = "log" if quantity == "errors" else ""
        spec = next(
            s
            for s in figures.FIGURES
            if s.quantity == quantity and s.case == case and s.variant == variant
        )
        drawn.append(figures.draw_figure(spec, results))
    return drawn


def plot_svgs(results: dict[str, SimulationResult]) -> list[str]:
    """`replay_figures` as inline SVG."""
    svgs = []
    for figure in replay_figures(results):
        buffer = io.StringIO()
        figure.savefig(buffer, format="svg", metadata={"Date": None})
        text = buffer.getvalue()
        svgs.append(text[text.index("<svg") :])
    return svgs


def metrics_table(results: dict[str, SimulationResult]) -> str:
    """The metrics side by side, as an HTML table."""
    names = list(results)
    rows = comparison_rows(results)
    head = "".join(
        f"<th>{html.escape(CONTROLLER_NAMES[results[n].controller])}</th>" for n in names
    )
    body = "".join(
        "<tr><th>"
        + html.escape(label)
        + "</th>"
        + "".join(f"<td>{html.escape(c)}</td>" for c in cells)
        + "</tr>"
        for label, cells in rows
    )
    return f'<table id="metrics"><tr><th></th>{head}</tr>{body}</table>'


# The panel takes the right of the window and viser's page (#root: the canvas and the
# playback bar) the rest, so the camera frames the arm in the part left free; folded
# (a class on <body>), the page takes the whole window again.
_STYLE = """
:root{--replay-panel:min(46vw,760px)}
body:not(.replay-folded) #root{width:calc(100vw - var(--replay-panel))}
#replay-panel{position:fixed;top:0;right:0;width:var(--replay-panel);height:100vh;
overflow:auto;background:#fff;border-left:1px solid #ccc;z-index:1000;
font:13px system-ui,sans-serif;
padding:10px 14px;box-sizing:border-box}
.replay-folded #replay-panel{width:auto;height:auto;padding:4px}
.replay-folded #replay-panel>:not(#replay-toggle){display:none}
#replay-panel svg{width:100%;height:auto}
#replay-panel table{border-collapse:collapse;margin:6px 0}
#replay-panel td,#replay-panel th{border:1px solid #ddd;padding:2px 6px;text-align:right}
#replay-panel pre{background:#f6f6f6;max-height:220px;overflow:auto;font-size:11px}
"""


def replay_html(results: dict[str, SimulationResult]) -> str:
    """The whole page: the viser player with the arm (following the proposed controller
    when it ran), and a panel on the right with the plots, the metrics and the config,
    beside the player rather than over it (`_STYLE`).

    Args:
        results: runs of one config, by controller name.

    Returns:
        An HTML document that needs no network and no server.
    """
    shown = results.get(ARM_SHOWN) or next(iter(results.values()))
    config = shown.config
    page = scene_html(shown)
    config_json = config.to_json()
    config_link = "data:application/json;base64," + base64.b64encode(config_json.encode()).decode(
        "ascii"
    )
    title = f"{figures.CASE_TITLES[config.case]}: " + ", ".join(
        CONTROLLER_NAMES[n] for n in results
    )
    panel = (
        f'<style>{_STYLE}</style><div id="replay-panel">'
        '<button id="replay-toggle" '
        "onclick=\"document.body.classList.toggle('replay-folded')\">"
        "plots and metrics ⇄</button>"
        f"<h3>Vo &amp; Kang (2018) replay: {html.escape(title)}</h3>"
        f"<p>The arm follows {html.escape(CONTROLLER_NAMES[shown.controller])}; the "
        f"translucent ghost follows the reference. Horizon {config.duration:g} s, "
        f"dt = {config.dt:g} s.</p>"
        "<h4>Metrics</h4>"
        + metrics_table(results)
        + "<h4>Plots</h4>"
        + "".join(f'<div class="plot">{svg}</div>' for svg in plot_svgs(results))
        + '<h4>Config</h4><p><a id="config-download" download="config.json" '
        f'href="{config_link}">Download config (JSON)</a>: the dashboard\'s "Load config '
        '(JSON)" takes it back.</p>'
        f'<pre id="config">{html.escape(config_json)}</pre></div>'
    )
    page = re.sub(
        r"<title>[^<]*</title>",
        f"<title>{html.escape(f'Vo & Kang (2018) replay: {title}')}</title>",
        page,
        count=1,
    )  # viser's player page says only "Viser"
    end = page.rindex("</body>")
    return page[:end] + panel + page[end:]
