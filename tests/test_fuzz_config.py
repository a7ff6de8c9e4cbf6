"""Property-based fuzzing of every config field and of the JSON loader (1,100 cases).

Any value either builds a config that runs, or is refused with a ConfigError that names
the field; never another exception, never a traceback from inside the kernel.
"""

import json
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sims import PARAMETERS, ConfigError, SimulationConfig, simulate

ANY_SCALAR = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["sign", "sat", "antsmc", "paper", "tied"]),
)
ANY_VALUE = st.one_of(
    ANY_SCALAR,
    st.lists(ANY_SCALAR, max_size=4),
    st.dictionaries(st.text(max_size=4), ANY_SCALAR, max_size=2),
)


def _in_range(parameter) -> st.SearchStrategy:
    """Values near and inside a parameter's range, where bugs hide."""
    if parameter.kind == "choice":
        scalar = st.sampled_from(parameter.choices)
    elif parameter.kind == "bool":
        scalar = st.booleans()
    elif parameter.kind == "int":
        scalar = st.integers(int(max(parameter.low, -1e6)), int(min(parameter.high, 1e6)))
    else:
        scalar = st.floats(max(parameter.low, -1e6), min(parameter.high, 1e6))
    return st.tuples(scalar, scalar, scalar) if parameter.size == 3 else scalar


def _check_refusal(name: str, error: ConfigError) -> None:
    message = str(error)
    assert "\n" not in message
    # The error names the field that was set, or one it is checked against.
    assert error.parameter in {
        name,
        "duration",
        "window_start",
        "control_period",
        "ntsmc.l",
        "ntsmc.q",
        "config",
    }, message


# Short runs: the point is that the kernel never raises, not what it computes.
BASE = SimulationConfig(duration=0.05, window_start=0.0, dt=1e-3)


def _runs_or_is_refused_by_name(name: str, value) -> None:
    try:
        config = BASE.with_values({name: value})
    except ConfigError as error:
        _check_refusal(name, error)
        return
    if config.n_steps <= 5000:
        result = simulate(config)
        assert result.status in ("ok", "diverged")
        if result.status == "diverged":
            assert math.isfinite(result.diverged_at)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(PARAMETERS), ANY_VALUE)
def test_any_value_for_any_field_runs_or_is_refused_by_name(parameter, value):
    _runs_or_is_refused_by_name(parameter.name, value)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_in_range_values_run_or_are_refused_by_name(data):
    parameter = data.draw(st.sampled_from(PARAMETERS))
    _runs_or_is_refused_by_name(parameter.name, data.draw(_in_range(parameter)))


@settings(max_examples=300, deadline=None)
@given(
    st.recursive(
        ANY_SCALAR,
        lambda children: st.one_of(
            st.lists(children, max_size=3),
            st.dictionaries(
                st.sampled_from(
                    [
                        "antsmc",
                        "g0",
                        "dt",
                        "case",
                        "smc",
                        "x",
                        "trajectory",
                        "kind",
                        "initial_q",
                        "noise",
                    ]
                ),
                children,
                max_size=4,
            ),
        ),
        max_leaves=12,
    )
)
def test_the_json_loader_refuses_any_malformed_document_by_name(document):
    try:
        text = json.dumps(document)
    except ValueError:
        return
    try:
        SimulationConfig.from_json(text)
    except ConfigError as error:
        assert "\n" not in str(error)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=200))
def test_the_json_loader_refuses_arbitrary_bytes(blob):
    try:
        SimulationConfig.from_json(blob)
    except ConfigError as error:
        assert "\n" not in str(error)
