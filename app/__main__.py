"""Serve the dashboard: tune the ANTSMC, SMC and NTSMC of Vo & Kang (2018) on a PUMA560
in a browser, and watch the arm.

    python -m app                  # http://127.0.0.1:8080
    python -m app --port 8090
    python -m app --host 0.0.0.0   # reachable from other machines (e.g. in Docker)
"""

from __future__ import annotations

import logging

import tyro

from .server import Dashboard


def main(host: str = "127.0.0.1", port: int = 8080, sim_threads: int | None = None,
         max_sessions: int = 32, autoplay: bool = True) -> None:
    """Start the dashboard and serve until interrupted.

    Args:
        host: Interface to bind. The default serves this machine only.
        port: TCP port.
        sim_threads: Simulation threads shared by all tabs (default: cores, at least 3).
        max_sessions: Browser tabs served at once.
        autoplay: Animate the arm as soon as a tab's first runs are done (turn off on
            machines without GPU rendering in the browser).
    """
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    dashboard = Dashboard(host, port, sim_threads=sim_threads, max_sessions=max_sessions,
                          autoplay=autoplay)
    try:
        dashboard.server.sleep_forever()
    except KeyboardInterrupt:
        pass
    finally:
        dashboard.close()


if __name__ == "__main__":
    tyro.cli(main)
