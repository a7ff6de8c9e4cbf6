"""Generate `rtb_puma560.npz`: M, C qd and G of Corke's Robotics Toolbox `Puma560` at 300
random states, the table `tests/test_robots.py` checks `puma560_6dof` against.

The toolbox is not a dependency of this project; run this once in a throwaway environment:

    python -m venv /tmp/rtb && /tmp/rtb/bin/pip install roboticstoolbox-python==1.5.0
    /tmp/rtb/bin/python tests/data/generate_rtb_puma560.py

The toolbox's `inertia(q)` includes each motor's armature J_m G^2, as `puma560_6dof`
does; its `rne` adds viscous and Coulomb friction unless the robot is
`nofriction(True, True)`, so the table is taken on that copy. Gravity is the toolbox's
(9.81 m/s^2 along -z).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import roboticstoolbox as rtb

COMMAND = "/tmp/rtb/bin/python tests/data/generate_rtb_puma560.py"
STATES = 300
SEED = 20260101


def main() -> None:
    robot = rtb.models.DH.Puma560().nofriction(True, True)
    rng = np.random.default_rng(SEED)
    q = rng.uniform(-np.pi, np.pi, size=(STATES, 6))
    qd = rng.uniform(-2.0, 2.0, size=(STATES, 6))
    qdd = rng.uniform(-5.0, 5.0, size=(STATES, 6))
    zero = np.zeros(6)
    no_gravity = [0.0, 0.0, 0.0]
    table = {
        "q": q,
        "qd": qd,
        "qdd": qdd,
        "mass_matrix": np.array([robot.inertia(x) for x in q]),
        "coriolis_torque": np.array(
            [robot.rne(x, v, zero, gravity=no_gravity) for x, v in zip(q, qd)]
        ),
        "gravity_torque": np.array([robot.gravload(x) for x in q]),
        "inverse_dynamics": np.array([robot.rne(x, v, a) for x, v, a in zip(q, qd, qdd)]),
    }
    header = (
        f"M, C qd, G and rne of roboticstoolbox-python {rtb.__version__} "
        f"models.DH.Puma560().nofriction(True, True) at {STATES} random states "
        f"(seed {SEED}); regenerate with: {COMMAND}"
    )
    out = Path(__file__).with_name("rtb_puma560.npz")
    np.savez_compressed(out, header=np.array(header), **table)
    print(f"wrote {out}: {header}")


if __name__ == "__main__":
    main()
