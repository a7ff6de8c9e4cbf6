"""Shared fixtures: viser's fixes (`app.runtime.viser_compat`) installed for the whole run, as
the dashboard's server installs them, so a test module run alone runs patched too; a
viser server per module for tabs without a browser (`fakes.py`); a Dask client of a
local cluster per module (`client`); a dashboard per module for tabs in Chromium
(`chromium.py`); and test hygiene: a
module that made the sweep engine start its shared local Dask cluster (every
`sims.study.sweep.run_configs` call without a client does) closes it when the module
ends, so no scheduler keeps running in this process behind later modules' memory and
timing checks."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import viser
from chromium import CHROMIUM

from app.runtime import viser_compat


@pytest.fixture(scope="session", autouse=True)
def _viser_fixes_installed():
    viser_compat.install()


@pytest.fixture(scope="module", autouse=True)
def _close_the_sweep_engines_cluster():
    yield
    engine = sys.modules.get("sims.study.engine")  # never imported: nothing to close
    if engine is not None:
        engine.close_clients()


@pytest.fixture(scope="module")
def server():
    """A viser server whose GUI and scene fake tabs use (`fakes.fake_tab`)."""
    instance = viser.ViserServer(port=0, verbose=False)
    yield instance
    instance.stop()


@pytest.fixture(scope="module")
def client():
    """A Dask client of a two-worker `distributed.LocalCluster` on 127.0.0.1 without its
    dashboard port, for the module's sweeps; the clients the commands made for its
    scheduler address are closed with it."""
    import distributed
    from fakes import local_cluster

    from sims.study import engine

    with (
        local_cluster() as cluster,
        distributed.Client(cluster, set_as_default=False) as made,
    ):
        yield made
        engine.close_clients()


@pytest.fixture(scope="module")
def dashboard():
    """A dashboard on a free loopback port whose tabs a module opens in Chromium (skips
    without Chromium). Modules that need other settings define a `dashboard` of their own."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}")
    from app.server import Dashboard

    instance = Dashboard("127.0.0.1", 0, verbose=False)
    yield instance
    instance.close()
