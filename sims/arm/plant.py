"""A config's robot as the arm kernel reads it: the bodies of the plant and of the nominal
model the controllers know, and what the controllers do not know (friction and
disturbance), packed once per run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sims.config import SimulationConfig
from sims.robots import Robot, compiled
from sims.robots.mismatch import perturbed_chain

# Columns of the friction array: Eq. (45)'s form per joint, and a Gaussian torque's std.
VISCOUS, COULOMB, SINE, NOISE = 0, 1, 2, 3
# Columns of the disturbance array, a row per sine: its frequency w, cos and sin of w dt / 2
# and of w dt (the turns that carry it from a step's start to its stages), then its
# amplitude on each joint.
FREQUENCY, HALF_STEP_COS, HALF_STEP_SIN, STEP_COS, STEP_SIN, AMPLITUDE = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True)
class PackedPlant:
    """What `sims.arm.integrator.run_steps` takes of the robot.

    Attributes:
        plant, nominal: (n, BODY_COLUMNS) bodies of the simulated arm and of the model.
        plant_is_nominal: the config has no mismatch.
        gravity: m/s^2 along -z of the root link.
        friction: (n, 4) viscous, Coulomb and sine coefficients (N m s/rad, N m, N m) and
            the standard deviation of a Gaussian torque (N m), drawn anew every step.
        disturbances: (k, AMPLITUDE + n) each sine the robot's sidecar adds: its
            frequency (rad/s), its turns over half a step and a step of the config's dt,
            its amplitude per joint (N m); (0, AMPLITUDE + n) for none.
    """

    plant: np.ndarray
    nominal: np.ndarray
    plant_is_nominal: bool
    gravity: float
    friction: np.ndarray
    disturbances: np.ndarray


def packed_plant(config: SimulationConfig) -> PackedPlant:
    """The packed plant of `config`'s robot with its mismatch."""
    robot = config.robot_model
    m = config.mismatch
    nominal = robot.bodies
    exact = m.payload == 0.0 and m.mass_error == 0.0 and m.inertia_error == 0.0
    if exact:
        plant = nominal
    else:
        chain = perturbed_chain(robot, m.payload, m.mass_error, m.inertia_error, m.seed)
        plant = compiled.pack(chain, robot.armature)
    return PackedPlant(
        plant=plant,
        nominal=nominal,
        plant_is_nominal=exact,
        gravity=robot.gravity,
        friction=friction_array(robot),
        disturbances=disturbance_array(robot, config.dt),
    )


def friction_array(robot: Robot) -> np.ndarray:
    """(n, 4): Eq. (45)'s coefficients of each joint and its torque noise's std."""
    f = robot.friction
    columns = [f.viscous, f.coulomb, f.sine, f.noise]
    return np.ascontiguousarray(np.column_stack(columns), dtype=float)


def disturbance_array(robot: Robot, dt: float) -> np.ndarray:
    """(k, AMPLITUDE + n): each sidecar sine's frequency w, cos and sin of w dt / 2 and
    w dt, and amplitudes."""
    rows = [[d.frequency, *_turns(d.frequency * dt), *d.amplitude] for d in robot.disturbances]
    if not rows:
        return np.zeros((0, AMPLITUDE + robot.dof))
    return np.ascontiguousarray(rows, dtype=float)


def _turns(step_angle: float) -> list[float]:
    """cos and sin of half `step_angle` and of all of it."""
    half = 0.5 * step_angle
    return [math.cos(half), math.sin(half), math.cos(step_angle), math.sin(step_angle)]
