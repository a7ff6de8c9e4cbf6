"""Forward kinematics of a robot's chain: where its bodies and its tool are for joint
angles, vectorised over a trajectory (the dashboard draws tool paths and frames the
camera with them).

Body i's frame is `joint_origin[i]` (in body i-1's frame, at the locked angles of the
joints between them) turned by q_i about `axis[i]`; the root link's frame is the world's.
The tool is the moving link farthest out on the last body (`tool_link`): the PUMA560's
flange `link6`, the planar arm's `tip`.
"""

from __future__ import annotations

import numpy as np

from sims.robots.robot import Robot


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) by `angles` (N,) about the unit `axis` (3,) (Rodrigues)."""
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    sin, cos = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + sin * skew + (1.0 - cos) * (skew @ skew)


def body_poses(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Poses of the robot's bodies in the root link's frame.

    Args:
        robot: the robot.
        q: joint angles (N, n) in radians, or one set (n,).

    Returns:
        Array (N, n, 4, 4): body i's frame for each row of q.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    chain = robot.chain
    if q.shape[1] != chain.dof:
        raise ValueError(f"q must have {chain.dof} columns (one per joint), got shape {q.shape}")
    poses = np.empty((len(q), chain.dof, 4, 4))
    pose = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    for i in range(chain.dof):
        motion = np.zeros((len(q), 4, 4))
        motion[:, :3, :3] = _rotations(chain.axis[i], q[:, i])
        motion[:, 3, 3] = 1.0
        pose = pose @ chain.joint_origin[i] @ motion
        poses[:, i] = pose
    return poses


def tool_link(robot: Robot) -> str:
    """The link whose origin is the tool: of the links the last body carries, the one
    farthest from that body's joint (the last listed of those as far)."""
    last = robot.chain.dof - 1
    carried = [link for link, body in robot.chain.link_body.items() if body == last]
    reach = [float(np.linalg.norm(robot.chain.link_pose[link][:3, 3])) for link in carried]
    farthest = max(reach)
    return [link for link, r in zip(carried, reach) if r >= farthest - 1e-12][-1]


def tool_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Positions of the tool (`tool_link`) for a trajectory of joint angles.

    Args:
        robot: the robot.
        q: array (N, n) of joint angles in radians.

    Returns:
        Array (N, 3) of positions in the root link's frame (m).
    """
    offset = robot.chain.link_pose[tool_link(robot)][:, 3]
    return (body_poses(robot, q)[:, -1] @ offset)[:, :3]


def joint_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Positions (N, n + 1, 3) of each joint's origin and of the tool, in the root link's
    frame (m), for joint angles q (N, n)."""
    poses = body_poses(robot, q)
    return np.concatenate([poses[:, :, :3, 3], tool_positions(robot, q)[:, None]], axis=1)
