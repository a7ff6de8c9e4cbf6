"""The dispatch the integrator calls: from a law's kernel code to its module's functions.

A law's states per joint (at most two: the ANTSMC's surface integral and adaptive gain;
the super-twisting's w rides in the adaptive gain's slot) ride in the integrator's state
vector; `state_rates` gives their rates. An unknown code raises ValueError.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.controllers import ANTSMC, SMC, STA, TABLE, antsmc, ctpd, ntsmc, smc, sta
from sims.plumbing.vector3 import ZERO, Sym, Vec, add, sym_times

_STATES = tuple(row.states for row in TABLE)  # frozen into the kernel as a constant


@njit(cache=True)
def check_code(controller: int) -> None:
    """Raise ValueError for a code that is no law's."""
    if controller < 0 or controller >= len(_STATES):
        raise ValueError("unknown controller code")


@njit(cache=True)
def has_states(controller: int) -> bool:
    """Whether the law has states of its own to integrate."""
    check_code(controller)
    return _STATES[controller] > 0


@njit(cache=True)
def _commanded_acceleration(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: float,
    ed: float,
    qdd_ref: float,
    integral: float,
    adaptive_gain: float,
    surface: float,
) -> tuple[float, float]:
    """v and s of one joint under the law `controller`."""
    if controller == ANTSMC:
        return antsmc.commanded_acceleration(gains, case, eps, ed, qdd_ref, integral,
                                             adaptive_gain, surface)  # fmt: skip
    if controller == SMC:
        return smc.commanded_acceleration(gains, case, eps, e, ed, qdd_ref)
    return ntsmc.commanded_acceleration(gains, case, eps, e, ed, qdd_ref)  # `control` checked


@njit(cache=True)
def _rival_control(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    M: Sym,
    bias: Vec,
    e: Vec,
    ed: Vec,
    qdd_ref: Vec,
    w: Vec,
) -> tuple[Vec, Vec, Vec]:
    """`control` for the laws beyond the paper's three: tau, s and the super-twisting's w'
    (zeros for the CT-PD)."""
    if controller == STA:
        v0, s0, w0 = sta.commanded_acceleration(gains, case, eps, e[0], ed[0], qdd_ref[0], w[0])
        v1, s1, w1 = sta.commanded_acceleration(gains, case, eps, e[1], ed[1], qdd_ref[1], w[1])
        v2, s2, w2 = sta.commanded_acceleration(gains, case, eps, e[2], ed[2], qdd_ref[2], w[2])
        return add(bias, sym_times(M, (v0, v1, v2))), (s0, s1, s2), (w0, w1, w2)
    v0, s0 = ctpd.commanded_acceleration(gains, e[0], ed[0], qdd_ref[0])
    v1, s1 = ctpd.commanded_acceleration(gains, e[1], ed[1], qdd_ref[1])
    v2, s2 = ctpd.commanded_acceleration(gains, e[2], ed[2], qdd_ref[2])
    return add(bias, sym_times(M, (v0, v1, v2))), (s0, s1, s2), ZERO


@njit(cache=True)
def control(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    M: Sym,
    bias: Vec,
    e: Vec,
    ed: Vec,
    qdd_ref: Vec,
    integral: Vec,
    adaptive_gain: Vec,
) -> tuple[Vec, Vec, Vec]:
    """Torque tau = bias + M v (N m) and sliding variable s for the measured errors.

    Args:
        M, bias: the nominal mass matrix and C(q, qd) qd + G(q) at the measured state.
        e, ed: tracking error and its rate (rad, rad/s).
        qdd_ref: desired acceleration (rad/s^2).
        integral, adaptive_gain: the law's states (ignored by a law without).

    Returns:
        tau, s, and what `sampled_state_rates` reuses: the ANTSMC's surface integrand
        (Eq. 7) at e, e', the super-twisting's w' (zeros for the others).
    """
    check_code(controller)
    if controller >= STA:  # the rivals apart, so the paper's three compile as they always did
        return _rival_control(controller, gains, case, eps, M, bias, e, ed, qdd_ref,
                              adaptive_gain)  # fmt: skip
    surface = antsmc.surface_rates(gains, e, ed) if controller == ANTSMC else ZERO
    v0, s0 = _commanded_acceleration(controller, gains, case, eps, e[0], ed[0], qdd_ref[0],
                                     integral[0], adaptive_gain[0], surface[0])  # fmt: skip
    v1, s1 = _commanded_acceleration(controller, gains, case, eps, e[1], ed[1], qdd_ref[1],
                                     integral[1], adaptive_gain[1], surface[1])  # fmt: skip
    v2, s2 = _commanded_acceleration(controller, gains, case, eps, e[2], ed[2], qdd_ref[2],
                                     integral[2], adaptive_gain[2], surface[2])  # fmt: skip
    return add(bias, sym_times(M, (v0, v1, v2))), (s0, s1, s2), surface


@njit(cache=True)
def sampled_state_rates(
    controller: int, gains: np.ndarray, surface: Vec, s: Vec
) -> tuple[Vec, Vec]:
    """Rates of the law's states at a sample, from what `control` returned there."""
    if controller == ANTSMC:
        return surface, antsmc.adaptation_rates(gains, s)
    if controller == STA:
        return ZERO, surface
    return ZERO, ZERO


@njit(cache=True)
def state_rates(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: Vec,
    ed: Vec,
    states: tuple[Vec, Vec],
) -> tuple[Vec, Vec]:
    """Rates of the law's states at e, e' (zeros for a law without)."""
    if controller == ANTSMC:
        return antsmc.state_rates(gains, e, ed, states)
    if controller == STA:
        return ZERO, sta.integral_rates(gains, case, eps, e, ed)
    return ZERO, ZERO


# The hooks a generated kernel of user laws (`sims.laws`) replaces: for the laws of the
# table they only forward, so the built-in kernel compiles as it did without them.
@njit(cache=True)
def start_states(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: Vec,
    ed: Vec,
    states: tuple[Vec, Vec],
) -> tuple[Vec, Vec]:
    """The law's states at the first sample, from its errors there (the table's laws keep
    the states the run starts with)."""
    return states


@njit(cache=True)
def sample_rates(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: Vec,
    ed: Vec,
    qdd_ref: Vec,
    states: tuple[Vec, Vec],
    surface: Vec,
    s: Vec,
) -> tuple[Vec, Vec]:
    """Rates of the law's states at a sample: `sampled_state_rates` for the table's laws."""
    return sampled_state_rates(controller, gains, surface, s)


@njit(cache=True)
def stage_rates(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: Vec,
    ed: Vec,
    qdd_ref: Vec,
    states: tuple[Vec, Vec],
) -> tuple[Vec, Vec]:
    """Rates of the law's states in an RK4 stage: `state_rates` for the table's laws."""
    return state_rates(controller, gains, case, eps, e, ed, states)
