"""`python -m app`: the dashboard. Tune the ANTSMC, SMC and NTSMC of Vo & Kang (2018) on a
PUMA560 in a browser, and watch the arm.

    python -m app                  # http://127.0.0.1:8080
    python -m app --port 8090
    python -m app --host 0.0.0.0   # a room: every device on the network can connect
    python -m app --law examples/ismc.py   # a user control law beside the built-ins
    python -m app --host 0.0.0.0 --lecture # every tab follows the presenter's
    python -m app --robot planar2 --robot my_arm.urdf   # the robots a tab may choose

Every tab may choose its robot among those of `--robot` (default: the built-in ones,
`sims.robots.NAMES`), and opens on the first; a URDF or sidecar file given there is read
at start (a bad one: one line, exit 2). A robot from a file loads from this command line
only: a link or an uploaded config may name it, never another file.

Serving a room keeps every limit of one machine (tabs served at once, run length and
cost, upload size); each tab has its own settings, runs and uploads. Bad input exits
with code 2 and one line, and so does a law file that cannot be loaded (docs/laws.md): the
dashboard does not start. Laws load from this command line only, never from a browser.
The manual: docs/dashboard.md.
"""

from __future__ import annotations

import argparse
import gc
import ipaddress
import logging
import socket
import sys

import psutil

from sims import robots as robot_table
from sims.cli.base_flags import robot_name
from sims.cli.command import calling, manual_parser, run_command
from sims.laws import load_laws
from sims.parameters import ConfigError

MAX_PORT = 65535


def local_addresses(host: str) -> list[str]:
    """The IPv4 addresses other machines can reach this one at, for a bind address.

    Only the local interfaces are read (no network access). A wildcard host gives every
    interface's non-loopback address; any other host is itself.
    """
    if host not in ("0.0.0.0", "", "::"):
        return [host]
    found = []
    for addresses in psutil.net_if_addrs().values():
        for address in addresses:
            if (
                address.family == socket.AF_INET
                and not ipaddress.ip_address(address.address).is_loopback
            ):
                found.append(address.address)
    return sorted(set(found))


def room_banner(host: str, port: int) -> str | None:
    """The warning printed when the dashboard is reachable beyond this machine, with the
    URLs to hand out; None when it serves loopback only."""
    if host in ("127.0.0.1", "localhost", "::1"):
        return None
    urls = [f"http://{address}:{port}" for address in local_addresses(host)]
    lines = [
        "WARNING: the dashboard is open to the network. Every device that can reach this",
        f"machine on port {port} can connect (no password). Serve a room only on a network",
        "you trust, and stop the server (Ctrl+C) after the lesson.",
        "Give the students:" if urls else "No network interface with an IPv4 address found.",
        *(f"    {url}" for url in urls),
    ]
    width = max(len(line) for line in lines)
    rule = "=" * width
    return "\n".join([rule, *lines, rule])


def lecture_banner(presenter_url: str, own_port: int) -> str:
    """What `--lecture` prints: the presenter's address (with its token) and where the
    tabs of their own are served."""
    return "\n".join(
        [
            f"Lecture: open {presenter_url} on the presenter's machine",
            "  (this address drives every follower: keep it to yourself). Every other tab",
            f'  follows it, read only; "Try it myself" opens a tab of its own at port {own_port}.',
        ]
    )


def offered_robots(given: list[str] | None) -> tuple[str, ...]:
    """The robots of `--robot` (built-in names, files made absolute), each read once to
    check it, without repeats; every built-in robot when none is given.

    Raises:
        ConfigError: an unknown name, or a file that is no robot (one line).
    """
    names = tuple(dict.fromkeys(robot_name(text) for text in given or ())) or robot_table.NAMES
    for name in names:
        robot_table.get(name)
    return names


def main(
    host: str = "127.0.0.1",
    port: int = 8080,
    sim_threads: int | None = None,
    max_sessions: int = 32,
    autoplay: bool = True,
    idle_pause: float = 300.0,
    law: list[str] | None = None,
    lecture: bool = False,
    robot: list[str] | None = None,
) -> None:
    """Start the dashboard and serve until interrupted.

    Args:
        host: Interface to bind. The default serves this machine only; 0.0.0.0 serves a
            room (every device on the network).
        port: TCP port.
        sim_threads: Simulation chunks run at once for all tabs (default: the cores).
        max_sessions: Browser tabs served at once.
        autoplay: Animate the arm as soon as a tab's first runs are done.
        idle_pause: Seconds after which a playing tab nobody touched pauses (0: never).
        law: user law files to load (docs/laws.md), before the dashboard's modules are
            imported: they derive their controls from the tables when imported.
        lecture: serve a lecture hall at `port` (`app.lecture`): the tab opened at the
            presenter address printed at start drives, every other tab follows it read
            only; "Try it myself" tabs are served at the next port.
        robot: the robots a tab may choose from (`offered_robots`), the first a new
            tab's.

    Raises:
        ConfigError: a value out of its range (the message names its flag), a law file
            that cannot be loaded (LawError: the file, the line, the reason), or a robot
            that cannot be.
    """
    if not 0 <= port <= MAX_PORT:
        raise ConfigError("--port", f"must be in [0, {MAX_PORT}] (0: any free port), got {port}")
    if sim_threads is not None and sim_threads < 1:
        raise ConfigError("--sim-threads", f"must be >= 1, got {sim_threads}")
    if max_sessions < 1:
        raise ConfigError("--max-sessions", f"must be >= 1, got {max_sessions}")
    if idle_pause < 0:
        raise ConfigError("--idle-pause", f"must be >= 0 s (0: never), got {idle_pause:g}")
    robots = offered_robots(robot)
    load_laws(law or [])
    from app.server import Dashboard  # after the laws

    # What the server starts with (modules, laws, robots: some 220,000 objects) stays out
    # of the garbage collector's full passes: each scanned it, 0.2 s of the interpreter's
    # lock, several times a minute under a room of tabs (docs/performance.md).
    gc.collect()
    gc.freeze()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    dashboard = Dashboard(
        host,
        port,
        sim_threads=sim_threads,
        max_sessions=max_sessions,
        autoplay=autoplay,
        idle_pause_s=idle_pause or None,
        lecture=lecture,
        robots=robots,
    )
    hall = dashboard.lecture
    banner = room_banner(host, dashboard.port if hall is None else hall.port)
    if banner is not None:
        print(banner, flush=True)
    if hall is not None:
        print(lecture_banner(hall.presenter_url(), dashboard.port), flush=True)
    try:
        dashboard.server.sleep_forever()
    except KeyboardInterrupt:
        pass
    finally:
        dashboard.close()


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m app", __doc__)
    add = parser.add_argument
    add(
        "--host",
        default="127.0.0.1",
        help="interface to bind; 0.0.0.0 serves a room (every device on the network)",
    )
    add("--port", type=int, default=8080, help="TCP port (0: any free port)")
    add(
        "--sim-threads",
        type=int,
        metavar="N",
        help="simulation chunks run at once for all tabs (default: the cores)",
    )
    add("--max-sessions", type=int, default=32, metavar="N", help="browser tabs served at once")
    add(
        "--autoplay",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="animate the arm as soon as a tab's first runs are done",
    )
    add(
        "--idle-pause",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="a playing tab nobody touched pauses after this long (0: never)",
    )
    add(
        "--lecture",
        action="store_true",
        help="serve a lecture: the tab opened at the presenter address printed at start "
        "drives, every other tab follows it read only (tabs of their own: next port)",
    )
    add(
        "--robot",
        action="append",
        default=[],
        metavar="NAME|PATH",
        help=f"a robot a tab may choose: {', '.join(robot_table.NAMES)} or a .urdf/.toml "
        "file (docs/robots.md); repeat for more (default: every built-in one)",
    )
    add(
        "--law",
        action="append",
        default=[],
        metavar="FILE",
        help="load a user control law from a Python file (docs/laws.md); repeat for more",
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
