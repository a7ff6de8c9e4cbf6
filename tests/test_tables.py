"""One table per concept: every list of controllers and cases derives from its table, each
row is complete, and an unknown name or kernel code raises."""

import dataclasses
import pkgutil

import numpy as np
import pytest

import sims
from sims import controllers, integrator, kernel_cache, trajectories
from sims.config import SimulationConfig
from sims.controllers import CASES, TABLE, pack_gains
from sims.metrics import new_accumulators
from sims.parameters import BY_NAME, PARAMETERS
from sims.robots.puma560.model import NOMINAL_MODEL
from sims.simulation import simulate
from sims.study import tune


def test_every_controller_has_a_colour_title_gains_and_parameter_rows():
    for code, row in enumerate(TABLE):
        assert row.code == code
        assert row.title and row.colour.startswith("#") and len(row.colour) == 7
        gain_names = {f"{row.name}.{f.name}" for f in dataclasses.fields(row.gains)}
        assert gain_names == {p.name for p in row.parameters}
        assert set(row.tuned) <= gain_names
        assert len(pack_gains(SimulationConfig(controller=row.name))) == controllers.N_GAINS
    assert [row.name for row in TABLE if row.proposed] == [controllers.PROPOSED]


def test_what_lists_controllers_and_cases_equals_the_tables():
    names = tuple(row.name for row in TABLE)
    assert names == sims.CONTROLLERS
    assert {row.name: row.title for row in TABLE} == sims.CONTROLLER_NAMES
    assert BY_NAME["controller"].choices == names
    assert BY_NAME["case"].choices == tuple(case.name for case in CASES)
    assert [case.code for case in CASES] == list(range(len(CASES)))
    config_groups = {f.name: f.default_factory for f in dataclasses.fields(SimulationConfig)
                     if f.name in names}  # fmt: skip
    assert config_groups == {row.name: row.gains for row in TABLE}
    gain_rows = [p.name for p in PARAMETERS if p.name.split(".")[0] in names]
    assert gain_rows == [p.name for row in TABLE for p in row.parameters]
    assert {row.name: row.tuned for row in TABLE} == tune.DEFAULT_GAINS


def test_an_unknown_controller_raises():
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        controllers.controller("pid")
    with pytest.raises(ValueError, match="unknown case"):
        controllers.case("tanh")


def test_an_unknown_kernel_code_raises_instead_of_running_as_ntsmc():
    config = SimulationConfig(duration=0.01, window_start=0.0)
    simulate(config)  # the kernel compiled or loaded
    kind, params = trajectories.pack(config.trajectory)
    record = np.zeros((20, integrator.RECORD_COLUMNS))
    with pytest.raises(ValueError, match="unknown controller code"):
        integrator.run_steps(0, 5, 10, 1e-3, 1, False, len(TABLE), np.zeros(10), 0, 0.1,
                             np.full(3, np.inf), kind, params, NOMINAL_MODEL, NOMINAL_MODEL, True,
                             9.81, 1.0, np.zeros(2), 0, 0.0, np.zeros(12), np.zeros(6),
                             new_accumulators(), 1, record)  # fmt: skip


def test_the_kernel_cache_is_keyed_on_every_controller_module():
    law_modules = {f"sims.controllers.{m.name}" for m in pkgutil.iter_modules(controllers.__path__)}
    covered = {module.__name__ for module in integrator.KERNEL_MODULES}
    assert law_modules | {"sims.controllers"} <= covered
    digest = kernel_cache.sources_digest(integrator.KERNEL_MODULES)
    assert integrator.run_steps._cache._cache_file._source_stamp[-1] == digest
