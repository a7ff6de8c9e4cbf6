"""Reference trajectories: analytic derivatives against finite differences."""

import numpy as np
import pytest

from sims import trajectories
from sims.config import Trajectory

KINDS = [
    Trajectory(kind="paper"),
    Trajectory(
        kind="sinusoid",
        amplitude=(0.5, -0.3, 1.0),
        period=(7.0, 3.0, 11.0),
        offset=(0.1, 0.0, -0.2),
    ),
    Trajectory(kind="point_to_point", start=(0.0, 0.2, -0.1), goal=(0.8, -0.6, 0.5), move_time=4.0),
]


@pytest.mark.parametrize("trajectory", KINDS, ids=lambda t: t.kind)
def test_derivatives_match_finite_differences(trajectory):
    t = np.linspace(0.05, 19.95, 400)
    h = 1e-5
    pos, vel, acc = trajectories.evaluate(trajectory, t)
    pos_plus, vel_plus, _ = trajectories.evaluate(trajectory, t + h)
    pos_minus, vel_minus, _ = trajectories.evaluate(trajectory, t - h)
    # Central differences: error ~h^2 |x'''| ~ 1e-10, rounding ~1e-16 / h ~ 1e-11.
    np.testing.assert_allclose(vel, (pos_plus - pos_minus) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(acc, (vel_plus - vel_minus) / (2 * h), atol=1e-8)


def test_paper_reference_is_eq_46():
    t = np.array([0.0, 10.0, 49.348])
    pos, _, _ = trajectories.evaluate(Trajectory(), t)
    expected = np.cos(t / (5 * np.pi)) - 1
    np.testing.assert_allclose(pos, np.stack([expected] * 3, axis=1), atol=1e-15)
    # sin(t/(5 pi) + pi/2) - 1 as printed for joints 2 and 3 is the same function.
    np.testing.assert_allclose(pos[:, 1], np.sin(t / (5 * np.pi) + np.pi / 2) - 1, atol=1e-15)


def test_point_to_point_rests_at_both_ends():
    trajectory = KINDS[2]
    pos, vel, acc = trajectories.evaluate(trajectory, np.array([0.0, 4.0, 9.0]))
    np.testing.assert_allclose(pos[0], trajectory.start)
    np.testing.assert_allclose(pos[1:], [trajectory.goal] * 2)
    np.testing.assert_allclose(vel, 0.0, atol=1e-15)
    np.testing.assert_allclose(acc, 0.0, atol=1e-15)
