"""One table per concept: every list of controllers and cases derives from its table, each
row is complete, and an unknown name or kernel code raises."""

import dataclasses
import pickle
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import sims
import sims.metric_table
from sims import controllers, integrator, trajectories
from sims.config import SimulationConfig
from sims.controllers import CASES, TABLE, pack_gains
from sims.metrics import new_accumulators
from sims.parameters import BY_NAME, PARAMETERS
from sims.plumbing import kernel_cache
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
    assert names == controllers.ALL_CONTROLLERS
    assert tuple(row.name for row in TABLE if row.paper) == sims.CONTROLLERS
    assert tuple(row.name for row in TABLE if not row.paper) == controllers.RIVALS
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


def test_the_default_set_is_the_papers_three_and_the_rivals_follow():
    assert sims.CONTROLLERS == ("antsmc", "smc", "ntsmc")
    assert controllers.RIVALS == ("sta", "ctpd")
    assert [row.name for row in TABLE if not row.switching] == ["ctpd"]
    assert controllers.case_text("ctpd", "sign") == "no switching"
    assert controllers.case_text("sta", "sat") == "case sat"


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


def test_a_source_edited_after_the_kernels_import_does_not_change_its_key(monkeypatch):
    # A kernel imported later in a process (the batch kernels) would otherwise store code
    # compiled from the sources as imported under the key of their edited text (seen: a
    # process started before an edit left a stale batch kernel that later runs loaded).
    digest = kernel_cache.sources_digest(integrator.KERNEL_MODULES)
    edited, read = Path(integrator.__file__), Path.read_bytes
    monkeypatch.setattr(
        Path,
        "read_bytes",
        lambda path: read(path) + b"# edited\n" if path == edited else read(path),
    )
    assert kernel_cache.sources_digest(integrator.KERNEL_MODULES) == digest


def test_an_index_names_no_module_of_ours_and_one_naming_a_moved_module_loads_as_empty(
    tmp_path, monkeypatch
):
    # numba pickles the stamp into every index; an index naming this module's old place
    # (sims.kernel_cache, before sims/plumbing/) made numba raise ModuleNotFoundError on
    # the first run after the move, for every cache in the source tree.
    cache_file = integrator.run_steps._cache._cache_file
    assert b"kernel_cache" not in pickle.dumps(cache_file._source_stamp)
    assert pickle.loads(pickle.dumps(cache_file._source_stamp)) == cache_file._source_stamp
    old_index = tmp_path / "old.nbi"
    with old_index.open("wb") as file:  # numba's layout: its version, then the payload
        pickle.dump(cache_file._version, file, protocol=-1)
        file.write(b"csims.kernel_cache\n_Keyed\n.")  # a class of a module not there
    monkeypatch.setattr(cache_file, "_index_path", str(old_index))
    assert cache_file._load_index() == {}


def test_every_table_of_colours_others_and_draw_order_derives_from_the_controllers():
    from matplotlib.colors import to_hex

    from app.views import plots
    from sims.paper import claims, figures, tuned_report

    colours = {row.name: row.colour for row in TABLE}
    assert colours == plots.COLORS
    assert {name: to_hex(colour) for name, colour in figures.CONTROLLER_COLORS.items()} == colours
    others = tuple(row.name for row in TABLE if row.paper and not row.proposed)
    assert claims.OTHERS == tuned_report.OTHERS == others
    paper_order = (*others, controllers.PROPOSED)
    assert figures.draw_order(dict.fromkeys(reversed(paper_order))) == paper_order
    # The dashboard draws any of the table, the proposed law last (on top).
    table_order = (*(row.name for row in TABLE if not row.proposed), controllers.PROPOSED)
    assert table_order == plots.DRAW_ORDER
    assert figures.draw_order(dict.fromkeys(reversed(table_order))) == table_order


def test_every_table_of_case_names_derives_from_the_cases():
    import argparse

    from app.panels import history, paper, tuning
    from app.sharing import export
    from sims.cli.base_flags import add_base_flags
    from sims.paper import claims, figures, robustness, runs
    from sims.study import sweep

    names = tuple(case.name for case in CASES)
    assert figures.CASES == robustness.CASES == sweep.CASES == names
    assert {c.name: f"Case {c.number}, {c.function}" for c in CASES} == figures.CASE_TITLES
    assert {name: claims.CASE_NAMES[name] for name in names} == {
        c.name: f"Case {c.number} ({c.name})" for c in CASES
    }
    assert {c.name: f"case{c.number}-{c.name}" for c in CASES} == export.CASE_NAMES
    assert {c.name: f"Case {c.number}" for c in CASES} == history.CASE_LABELS
    assert {c.name: c.number for c in CASES} == paper.CASE_NUMBERS
    assert (*names, "both") == paper.GROUPS and set(paper.OTHER_CASE) == set(names)
    assert all(paper.OTHER_CASE[name] != name for name in names)
    assert all(tuple(pair) == names for pair in runs.PRESET_PAIRS)
    assert runs.PRESET_PAIRS[0] == tuning.PAPER_PRESETS
    parser = argparse.ArgumentParser()
    add_base_flags(parser)
    case_flag = next(a for a in parser._actions if a.dest == "case")
    assert tuple(case_flag.choices) == names


def test_every_metric_label_derives_from_the_metric_table():
    from app.panels import history_panel, robustness
    from app.views import summary
    from sims.metric_table import METRICS, comparison_rows, metric

    compared = ("max_abs_error", "rms_error", "chattering", "peak_torque_initial")
    labels = tuple(
        (f"{metric(n).short or metric(n).label} ({metric(n).unit})", n) for n in compared
    )
    assert labels == history_panel.COMPARED
    assert {n: metric(n).titled for n in robustness.SUMMARY_METRICS} == robustness.METRIC_LABELS
    for label, name, joint, lower_is_better in summary._rows(summary.EVERY_JOINT):
        m = metric(name)
        assert label.endswith(f" ({m.unit})") and lower_is_better == m.lower_is_better
        assert (joint is None) == (not m.per_joint)
    config = SimulationConfig(duration=0.05, window_start=0.0)
    rows = [label for label, _ in comparison_rows({"antsmc": simulate(config)})]
    expected = [
        f"{m.text} j{j}" if m.per_joint else m.text
        for m in METRICS
        for j in (sims.metric_table.JOINTS if m.per_joint else (0,))
    ]
    assert rows[-1 - len(expected) : -1] == expected


def test_every_joint_subscript_and_joint_column_derives_from_the_joints_table():
    from app.views import plots
    from sims import alarms, joints, metric_table

    assert metric_table.JOINTS is joints.JOINTS
    assert plots.SUBSCRIPTS is joints.SUBSCRIPTS and len(joints.SUBSCRIPTS) == joints.MAX_JOINTS
    assert not hasattr(alarms, "JOINTS")  # its subscripts are the table's
    m = metric_table.metric("max_abs_error")
    assert m.columns == tuple(f"max_abs_error_{j}" for j in joints.JOINTS)
    assert m.columns_of(6) == tuple(f"max_abs_error_{j}" for j in range(1, 7))
    assert [m.joint_label(i) for i in range(3)] == ["max |e₁|", "max |e₂|", "max |e₃|"]
    assert metric_table.metric("rms_error").joint_label(1) == "RMS e₂"


def test_a_batch_kernel_leaves_the_scalar_kernels_cache_keys_as_they_were():
    # The batch kernels cover sources the scalar kernel compiles in too; re-keying the
    # scalar kernel's functions on the batch's digest made every process that imports
    # one disagree with every other on the scalar kernel's cache (each recompiled it).
    from sims.batch import kernel, kernel_libm  # noqa: F401 - importing them covers

    digest = kernel_cache.sources_digest(integrator.KERNEL_MODULES)
    for module in integrator.KERNEL_MODULES:
        for value in vars(module).values():
            cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
            if cache_file is not None and value.py_func.__module__ == module.__name__:
                assert cache_file._source_stamp[-1] == digest, value
