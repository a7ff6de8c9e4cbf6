"""The kernel of any arm: RK4 + zero-order hold over a robot's n joints, its dynamics from
its arrays (`sims.robots.compiled`), every law per joint.

The paper's 3-DOF PUMA560 keeps its closed-form kernel (`sims.integrator`); every other
robot of `sims.robots` runs here. One compiled kernel serves every robot: a robot is data
(its bodies' arrays, friction and disturbance), so a new URDF compiles nothing.

- `laws`: the built-in laws per joint, as the kernel dispatches them.
- `reference`: the reference trajectories of n joints, the robot's own among them.
- `plant`: a config's robot, mismatch and disturbance packed for the kernel.
- `integrator`: `run_steps`, the loop.
"""
