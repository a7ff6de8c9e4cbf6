"""User laws (sims.laws): the two worked examples, the kernel they compile into, their
config group, and the errors of bad laws."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import sims.laws
from sims import SimulationConfig, controllers, integrator, parameters, simulate
from sims.benchmarks.numpy_baseline import dynamics
from sims.laws import LawError, kernel_module
from sims.parameters import ConfigError
from sims.robots.puma560 import parameters as puma560
from sims.robots.puma560.friction import COULOMB, DISTURBANCE, VISCOUS
from sims.trajectories import PAPER_RATE
from tests.user_laws import EXAMPLES, law_file, laws_loaded_here

SHORT = SimulationConfig(duration=1.0, window_start=0.5)


@pytest.fixture
def examples():
    with laws_loaded_here():
        yield {
            row.name: row
            for row in (
                sims.laws.load_law(EXAMPLES / "ismc.py"),
                sims.laws.load_law(EXAMPLES / "nftsmc.py"),
            )
        }


def _numpy_law(name: str, g, case: str, eps: float, e, ed, qdd_des, z):
    """The two examples' laws in NumPy, from their docstrings: v, s and z'."""
    switch = np.sign if case == "sign" else (lambda s, width: np.clip(s / width, -1.0, 1.0))
    if name == "ismc":
        s = ed + z
        sw = np.sign(s) if case == "sign" else switch(s, eps)
        return qdd_des - g.kd * ed - g.kp * e - g.k * sw, s, g.kd * ed + g.kp * e

    def sig(x, a):
        return np.sign(x) * np.abs(x) ** a

    s = e + g.k1 * sig(e, g.l1) + g.k2 * sig(ed, g.l2)
    sw = np.sign(s) if case == "sign" else switch(s, g.delta)
    equivalent = (1 + g.k1 * g.l1 * np.abs(e) ** (g.l1 - 1)) * sig(ed, 2 - g.l2) / (g.k2 * g.l2)
    return qdd_des - equivalent - g.k3 * s - g.k4 * sw, s, np.zeros(3)


def _numpy_run(config: SimulationConfig, n_steps: int) -> np.ndarray:
    """RK4 of the arm under the law, one Python step at a time: q at each step."""
    model, dt, gains = puma560.packed_model(), config.dt, getattr(config, config.controller)

    def reference(t):
        phase, ones = t * PAPER_RATE, np.ones(3)
        return (
            (np.cos(phase) - 1) * ones,
            -PAPER_RATE * np.sin(phase) * ones,
            -(PAPER_RATE**2) * np.cos(phase) * ones,
        )

    def rates(t, q, qd, z, tau):
        M, bias = dynamics(q, qd, model)
        friction = (
            np.array(VISCOUS) * qd
            + np.array(COULOMB) * np.sign(qd)
            + np.array(DISTURBANCE) * np.sin(qd)
        )
        q_des, qd_des, qdd_des = reference(t)
        _, _, z_rate = _numpy_law(
            config.controller, gains, config.case, config.eps, q - q_des, qd - qd_des, qdd_des, z
        )
        return qd, np.linalg.solve(M, tau - bias - friction), z_rate

    q, qd = np.array(config.initial_q), np.array(config.initial_qd)
    z = -(qd - reference(0.0)[1]) if config.controller == "ismc" else np.zeros(3)
    qs = [q]
    for step in range(n_steps):
        t = step * dt
        q_des, qd_des, qdd_des = reference(t)
        M, bias = dynamics(q, qd, model)
        v, _, _ = _numpy_law(
            config.controller, gains, config.case, config.eps, q - q_des, qd - qd_des, qdd_des, z
        )
        tau = bias + M @ v
        k1 = rates(t, q, qd, z, tau)
        k2 = rates(t + dt / 2, *(x + dt / 2 * k for x, k in zip((q, qd, z), k1)), tau)
        k3 = rates(t + dt / 2, *(x + dt / 2 * k for x, k in zip((q, qd, z), k2)), tau)
        k4 = rates(t + dt, *(x + dt * k for x, k in zip((q, qd, z), k3)), tau)
        q, qd, z = (
            x + dt / 6 * (a + 2 * b + 2 * c + d)
            for x, a, b, c, d in zip((q, qd, z), k1, k2, k3, k4)
        )
        qs.append(q)
    return np.array(qs)


@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize("name", ["ismc", "nftsmc"])
def test_an_example_law_in_the_kernel_agrees_with_its_numpy_re_implementation(examples, name, case):
    config = SimulationConfig(controller=name, case=case, duration=0.3, window_start=0.0)
    q = _numpy_run(config, 300)
    result = simulate(config)
    # Same equations, different code and operation order: agreement to rounding (the
    # ISMC's z, and its z(0) = -e'(0), act on q through s). The NFTSMC's sat(s / delta),
    # delta = 1e-4 rad, is a gain of k4 / delta = 2e5 on s: it amplifies the last-bit
    # differences of sig's exp(a log|x|) against NumPy's power.
    np.testing.assert_allclose(result.q, q, rtol=0, atol=1e-11 if name == "ismc" else 1e-9)


# Max |e| over [5, 20] s on the paper's trajectory, nominal plant, dt = 1e-3 s, measured with
# the defaults: the bound is ten times each (a law that stops tracking fails by orders).
TRACKS = {
    ("ismc", "sign"): 1.04e-4,
    ("ismc", "sat"): 1.30e-6,
    ("nftsmc", "sign"): 6.4e-5,
    ("nftsmc", "sat"): 6.7e-6,
}


@pytest.mark.parametrize(("name", "case"), list(TRACKS))
def test_an_example_law_tracks_the_papers_trajectory(examples, name, case):
    result = simulate(SimulationConfig(controller=name, case=case))
    assert result.status == "ok"
    assert max(result.metrics.max_abs_error) < 10 * TRACKS[name, case]


@pytest.mark.parametrize("name", controllers.ALL_CONTROLLERS)
def test_a_built_in_law_gives_the_same_bits_through_a_kernel_of_user_laws(name):
    config = dataclasses.replace(SHORT, controller=name, case="sat")
    alone = simulate(config)
    with laws_loaded_here():
        sims.laws.load_law(EXAMPLES / "ismc.py")
        assert integrator.run_steps is not sims.laws.registry.BUILTIN_RUN_STEPS
        through = simulate(config)
    for series in ("q", "qd", "torque", "sliding_variable"):
        assert np.array_equal(getattr(alone, series), getattr(through, series)), series


def test_a_law_is_a_row_a_config_group_and_parameter_rows(examples, tmp_path):
    row = examples["ismc"]
    assert controllers.TABLE[-2] is row and row.code == 5 and row.user_law.states == 1
    assert "ismc" in controllers.ALL_CONTROLLERS and "ismc.kp" in parameters.BY_NAME
    assert parameters.parameter("controller").check("nftsmc") == "nftsmc"
    config = SimulationConfig(controller="ismc").with_values({"ismc.kp": 50, "nftsmc.k4": 30})
    assert config.get("ismc.kp") == 50.0 and config.ismc.kd == 20.0
    assert config.to_dict()["ismc"] == {"kp": 50.0, "kd": 20.0, "k": 20.0}
    assert "user_gains" not in config.to_dict()
    again = SimulationConfig.from_json(json.dumps(config.to_dict()))
    assert again == config and hash(again) == hash(config)
    assert SimulationConfig().with_values({"ismc.kp": 100}) == SimulationConfig()
    with pytest.raises(ConfigError, match=r"^ismc\.kp: must be in \(0, 10000\], got -1\.0$"):
        config.with_values({"ismc.kp": -1})


def test_a_config_naming_a_law_that_is_not_loaded_is_refused_in_one_line():
    refused = r"^controller: must be one of antsmc, .*ctpd, got 'x.py'$"
    with pytest.raises(ConfigError, match=refused):
        SimulationConfig.from_json('{"controller": "x.py"}')
    with pytest.raises(ConfigError, match=r"^ismc: unknown parameter"):
        SimulationConfig.from_json('{"ismc": {"kp": 1}}')
    with pytest.raises(ConfigError, match=r"^user_gains: unknown parameter"):
        SimulationConfig.from_json('{"user_gains": [["ismc", {"kp": 1}]]}')
    with pytest.raises(ConfigError, match=r"^law: unknown parameter"):
        SimulationConfig.from_json('{"law": "/tmp/evil.py"}')


def test_loading_the_same_file_twice_gives_its_row(examples):
    assert sims.laws.load_law(EXAMPLES / "ismc.py") is examples["ismc"]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("", r"missing control \(the law, def control\(e, ed, qdd_des, x1, x2, case, eps, "),
        (
            "def control(e, ed, qdd_des, x1, x2, case, eps, gain):\n"
            "    return 0.0, 0.0, 0.0, 0.0\n",
            r"control must take \(e, ed, qdd_des, x1, x2, case, eps, k\), got \(.*, gain\)",
        ),
        (
            "def control(e, ed, qdd_des, x1, x2, case, eps, k):\n    return e.foo, 0.0, 0.0, 0.0\n",
            r"testlaw\.py: line 9: numba cannot compile control: Unknown attribute 'foo' of "
            r"type float64$",
        ),
        (
            "def control(e, ed, qdd_des, x1, x2, case, eps, k):\n    return e, e\n",
            r"control must return 4 numbers, returns UniTuple\(float64 x 2\)",
        ),
        ("raise RuntimeError('no')\n", r"testlaw\.py: line 8: RuntimeError: no$"),
    ],
)
def test_a_bad_law_is_one_line_naming_the_file_and_what_is_wrong(tmp_path, body, message):
    path = law_file(tmp_path, body)
    with laws_loaded_here(), pytest.raises(LawError, match=message) as raised:
        sims.laws.load_law(path)
    assert "\n" not in str(raised.value) and str(raised.value).startswith(f"--law: {path}")
    assert "testlaw" not in controllers.ALL_CONTROLLERS


def test_a_law_file_missing_declarations_names_each_one(tmp_path):
    path = tmp_path / "empty.py"
    path.write_text("X = 1\n")
    with laws_loaded_here(), pytest.raises(LawError) as raised:
        sims.laws.load_law(path)
    for name in ("NAME", "TITLE", "PARAMETERS", "STATES", "control"):
        assert f"missing {name} (" in str(raised.value)
    path.write_text("NAME = 'Bad Name'\nSTATES = 3\n")  # and the present ones' mistakes
    with laws_loaded_here(), pytest.raises(LawError) as raised:
        sims.laws.load_law(path)
    for says in (
        "missing TITLE (",
        "missing control (",
        "NAME must be a lower-case",
        "STATES must be 0, 1 or 2",
    ):
        assert says in str(raised.value), says


def test_a_law_files_malformed_declarations_are_all_named_in_one_line(tmp_path):
    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            return 0.0, 0.0, 0.0, 0.0
    """,
        header="""
from sims.laws import param

NAME = "Bad Name"
TITLE = ""
STATES = 3
PARAMETERS = (param("k", "Gain", "k", "1/s", low=0.0, high=100.0, default=200.0, words="gain"),
              param("kd", "Damping", "k_d", "1/s", low=5.0, high=1.0, default=2.0, words="d"))
TUNED = ("k", "kp")
""",
    )
    with laws_loaded_here(), pytest.raises(LawError) as raised:
        sims.laws.load_law(path)
    message = str(raised.value)
    assert "\n" not in message
    for says in (
        "NAME must be a lower-case Python identifier, got 'Bad Name'",
        "TITLE must be a non-empty string, got ''",
        "parameter k: default 200 must be in [0, 100]",
        "parameter kd: low < high, both finite, got [5, 1]",
        "STATES must be 0, 1 or 2",
        "TUNED names 'kp', not in PARAMETERS",
        "control must take (e, ed, qdd_des, x1, x2, case, eps, k, kd), got (e, ed, "
        "qdd_des, x1, x2, case, eps, k)",
    ):
        assert says in message, says


def test_a_law_calling_a_plain_python_helper_is_told_to_decorate_it(tmp_path):
    path = law_file(
        tmp_path,
        """
        def smooth(s, width):
            return s / (abs(s) + width)

        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            return qdd_des - k * smooth(ed, eps), ed, 0.0, 0.0
    """,
    )
    with (
        laws_loaded_here(),
        pytest.raises(
            LawError,
            match=(
                r"numba cannot compile control: Untyped global name 'smooth': .*; decorate smooth "
                r"with @sims\.laws\.helper \(or @numba\.njit\) to call it from the law$"
            ),
        ),
    ):
        sims.laws.load_law(path)


def test_a_law_calls_a_helper_decorated_with_sims_laws_helper(tmp_path):
    path = law_file(
        tmp_path,
        """
        from sims.laws import helper

        @helper
        def smooth(s, width):
            return s / (abs(s) + width)

        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            return qdd_des - k * smooth(ed, eps), ed, 0.0, 0.0
    """,
        name="smoothlaw",
    )
    with laws_loaded_here():
        law = sims.laws.load_law(path).user_law
        v, s, _, _ = law.control(0.1, 2.0, 0.5, 0.0, 0.0, 1, 1.0, 10.0)
    assert (v, s) == (0.5 - 10.0 * (2.0 / (2.0 + 1.0)), 2.0)  # as the law computes it


def test_a_law_that_returns_nan_is_a_diverged_run_with_its_time(tmp_path):
    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            v = qdd_des - 2.0 * k * ed - k * k * e
            return v if abs(e) > 0.3 else v / 0.0 * 0.0, ed, 0.0, 0.0
    """,
        name="nanlaw",
    )
    with laws_loaded_here():
        sims.laws.load_law(path)
        result = simulate(SimulationConfig(controller="nanlaw", duration=2.0, window_start=0.0))
    assert result.status == "diverged" and 0.0 < result.diverged_at < 2.0


def test_a_law_that_raises_at_run_time_fails_the_run_with_its_message(tmp_path):
    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            if abs(e) < 0.3:
                raise ValueError("the error came within 0.3 rad")
            return qdd_des - 2.0 * k * ed - k * k * e, ed, 0.0, 0.0
    """,
        name="raiser",
    )
    with laws_loaded_here():
        sims.laws.load_law(path)
        with pytest.raises(ValueError, match="the error came within 0.3 rad"):
            simulate(SimulationConfig(controller="raiser", duration=2.0, window_start=0.0))
        assert simulate(SHORT).status == "ok"  # the kernel keeps running the others


def test_the_dashboards_worker_reports_a_law_that_raises_and_runs_on(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from app.runtime.worker import SimulationWorker

    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            if abs(e) < 0.3:
                raise ValueError("the error came within 0.3 rad")
            return qdd_des - 2.0 * k * ed - k * k * e, ed, 0.0, 0.0
    """,
        name="raiser",
    )
    outcomes, errors = [], []
    with laws_loaded_here(), ThreadPoolExecutor(max_workers=2) as pool:
        sims.laws.load_law(path)
        worker = SimulationWorker(
            pool, on_result=outcomes.append, on_error=errors.append, controllers=("raiser", "smc")
        )
        worker.submit(dataclasses.replace(SHORT, duration=2.0))
        assert worker.wait_idle(120)
        worker.submit(SHORT, controllers=("smc",))
        assert worker.wait_idle(120)
        worker.close()
    assert [str(error) for error in errors] == ["the error came within 0.3 rad"]
    assert [tuple(outcome.results) for outcome in outcomes] == [("smc",)]
    assert outcomes[0].results["smc"].status == "ok"


def test_a_kernel_source_edited_after_the_import_does_not_key_the_laws_cache(monkeypatch, tmp_path):
    # The folder is keyed on the sources this process compiled from: were it keyed on the
    # disk's text at each load, code compiled from the old text would be stored under the
    # edited text's key and loaded as current later (seen here: a process started before
    # an edit wrote a kernel that later processes loaded, and their bits differed).
    monkeypatch.setenv("SIMS_CACHE_DIR", str(tmp_path))
    before = kernel_module.folder("a law")
    edited, read = Path(integrator.__file__), Path.read_bytes
    monkeypatch.setattr(
        Path,
        "read_bytes",
        lambda path: read(path) + b"# edited\n" if path == edited else read(path),
    )
    assert kernel_module.folder("a law") == before
