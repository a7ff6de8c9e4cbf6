"""Generate `assets/puma560/`: the PUMA560 URDF and its meshes, from
`sims.robots.puma560.parameters`.

Run `python -m assets.build_puma560` after changing the DH table, the link parameters or
the shapes below; the output is deterministic and `tests/test_assets.py` checks that the
committed files equal a fresh build byte for byte.

Frame scheme. Standard DH moves from frame i-1 to frame i by Rz(theta_i) Tz(d_i) Tx(a_i)
Rx(alpha_i), but a URDF joint rotates its child about an axis through the child's own
origin, which frame i only lies on when a_i = 0. So each DH row becomes two joints:

    link{i-1} --joint{i} (revolute, axis z, identity origin)--> link{i}_theta
    link{i}_theta --joint{i}_dh (fixed, xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0))--> link{i}

`link{i}_theta` is DH frame i-1 turned by theta_i and carries nothing; `link{i}` is DH
frame i and carries link i's inertial and visuals. `base_link` is DH frame 0, on the
mounting surface. The shapes are designed in the base frame at zero angles (the "L" pose)
and moved into their link frames, so they follow the DH table if it changes.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from sims.robots.puma560 import parameters as p

from . import ASSET_DIR

SECTIONS = 48  # facets around every round solid

# URDF materials, RGBA: the PUMA's cream castings, dark joint covers, a steel flange.
MATERIALS = {
    "cream": (0.89, 0.85, 0.72, 1.0),
    "joint_grey": (0.26, 0.26, 0.28, 1.0),
    "steel": (0.62, 0.63, 0.66, 1.0),
}

# Joint limits as in Corke's toolbox `Puma560` (deg, same zero angles as this DH table).
POSITION_LIMIT_DEG = ((-160, 160), (-110, 110), (-135, 135), (-266, 266), (-100, 100), (-266, 266))
# Maximum joint torques, Armstrong, Khatib & Burdick (1986), Table 7 (N m).
EFFORT_LIMIT = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)
# Joint speeds at motor voltage saturation, Corke (1996) Table 2.21 (rad/s).
VELOCITY_LIMIT = (1.92, 1.51, 2.40, 5.34, 5.09, 5.74)

# Wrist centre to the mounting surface of the tool flange (m), Corke (1996) Table 2.1. The
# toolbox model puts frame 6 at the wrist centre (d6 = 0); the flange is only drawn there.
FLANGE_OFFSET = 0.05625


@dataclass(frozen=True)
class Visual:
    """One coloured mesh of a link: the solids, in the base frame at zero angles."""

    name: str
    link: int
    material: str
    solids: tuple[trimesh.Trimesh, ...]


def _cylinder(radius: float, start: tuple, end: tuple) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, segment=[start, end], sections=SECTIONS)


def _hull(*solids: trimesh.Trimesh) -> trimesh.Trimesh:
    """Convex hull of some solids: a tapered link between two bosses."""
    return trimesh.convex.convex_hull(np.vstack([s.vertices for s in solids]))


def _y_cylinder(radius: float, x: float, z: float, y0: float, y1: float) -> trimesh.Trimesh:
    return _cylinder(radius, (x, y0, z), (x, y1, z))


def _z_cylinder(radius: float, x: float, y: float, z0: float, z1: float) -> trimesh.Trimesh:
    return _cylinder(radius, (x, y, z0), (x, y, z1))


def visuals() -> list[Visual]:
    """The arm as simple solids, sized after the real PUMA560, at zero joint angles.

    Joint 2 and 3 axes run along -y here. The upper arm is the outermost part (its centre
    of mass lies 0.2275 m out along z2); the forearm hangs inside it at the shoulder
    offset d3, and the wrist sits on the forearm axis.
    """
    zero = p.link_transforms(np.zeros(6))
    shoulder_z = zero[1, 2, 3]
    elbow_x = zero[2, 0, 3]
    fore_x, fore_y, wrist_z = zero[4, :3, 3]
    return [
        Visual("base_link_shell", 0, "cream", (_z_cylinder(0.10, 0.0, 0.0, 0.012, 0.50),)),
        Visual("base_link_joint", 0, "joint_grey", (_z_cylinder(0.17, 0.0, 0.0, 0.0, 0.02),)),
        Visual(
            "link1_shell",
            1,
            "cream",
            (
                _z_cylinder(0.11, 0.0, 0.0, 0.505, shoulder_z),
                _y_cylinder(0.11, 0.0, shoulder_z, 0.09, -0.175),
            ),
        ),
        Visual("link1_joint", 1, "joint_grey", (_z_cylinder(0.106, 0.0, 0.0, 0.485, 0.51),)),
        Visual(
            "link2_shell",
            2,
            "cream",
            (
                _hull(
                    _y_cylinder(0.12, 0.0, shoulder_z, -0.19, -0.275),
                    _y_cylinder(0.075, elbow_x, shoulder_z, -0.19, -0.275),
                ),
            ),
        ),
        Visual(
            "link2_joint",
            2,
            "joint_grey",
            (
                _y_cylinder(0.085, 0.0, shoulder_z, -0.165, -0.195),
                _y_cylinder(0.075, 0.0, shoulder_z, -0.27, -0.29),
            ),
        ),
        Visual(
            "link3_shell",
            3,
            "cream",
            (
                _hull(
                    _y_cylinder(0.07, elbow_x, shoulder_z, fore_y + 0.03, fore_y - 0.03),
                    _z_cylinder(0.038, fore_x, fore_y, wrist_z - 0.10, wrist_z - 0.085),
                ),
            ),
        ),
        Visual(
            "link3_joint",
            3,
            "joint_grey",
            (_y_cylinder(0.055, elbow_x, shoulder_z, fore_y - 0.025, fore_y - 0.045),),
        ),
        Visual(
            "link4_shell",
            4,
            "cream",
            (_z_cylinder(0.038, fore_x, fore_y, wrist_z - 0.08, wrist_z - 0.03),),
        ),
        Visual(
            "link4_joint",
            4,
            "joint_grey",
            (_z_cylinder(0.041, fore_x, fore_y, wrist_z - 0.09, wrist_z - 0.075),),
        ),
        Visual(
            "link5_shell",
            5,
            "cream",
            (_y_cylinder(0.035, fore_x, wrist_z, fore_y + 0.035, fore_y - 0.035),),
        ),
        Visual(
            "link5_joint",
            5,
            "joint_grey",
            (_y_cylinder(0.02, fore_x, wrist_z, fore_y + 0.042, fore_y - 0.042),),
        ),
        Visual(
            "link6_flange",
            6,
            "steel",
            (
                _z_cylinder(0.018, fore_x, fore_y, wrist_z + 0.025, wrist_z + 0.05),
                _z_cylinder(0.03, fore_x, fore_y, wrist_z + 0.048, wrist_z + FLANGE_OFFSET),
            ),
        ),
    ]


def link_mesh(visual: Visual) -> trimesh.Trimesh:
    """The visual's solids as one mesh in its link frame (DH frame `visual.link`).

    The solids stay separate closed shells (no boolean union, so no extra dependency);
    they overlap, and none shares a vertex with another, so the mesh stays watertight.
    """
    mesh = trimesh.util.concatenate(list(visual.solids))
    mesh.apply_transform(np.linalg.inv(p.link_transforms(np.zeros(6))[visual.link]))
    return mesh


def _num(x: float) -> str:
    # Shortest round-trip repr, so the URDF carries sims' numbers exactly; + 0.0 drops -0.0.
    return repr(float(x) + 0.0)


def _nums(*xs: float) -> str:
    return " ".join(_num(x) for x in xs)


def _link_name(i: int) -> str:
    return "base_link" if i == 0 else f"link{i}"


def _link_xml(i: int, link_visuals: list[Visual]) -> str:
    lines = [f'  <link name="{_link_name(i)}">']
    if i > 0:
        ixx, iyy, izz = p.LINK_INERTIA[i - 1]
        lines += [
            "    <inertial>",
            f'      <origin xyz="{_nums(*p.LINK_COM[i - 1])}" rpy="0 0 0"/>',
            f'      <mass value="{_num(p.LINK_MASS[i - 1])}"/>',
            f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0"'
            f' izz="{_num(izz)}"/>',
            "    </inertial>",
        ]
    for v in link_visuals:
        lines += [
            f'    <visual name="{v.name}">',
            '      <origin xyz="0 0 0" rpy="0 0 0"/>',
            f'      <geometry><mesh filename="meshes/{v.name}.stl"/></geometry>',
            f'      <material name="{v.material}"/>',
            "    </visual>",
        ]
    lines.append("  </link>")
    return "\n".join(lines)


def _joint_xml(i: int) -> str:
    a, d, alpha = p.DH[i - 1]
    lower, upper = np.deg2rad(POSITION_LIMIT_DEG[i - 1])
    return "\n".join(
        [
            f'  <link name="link{i}_theta"/>',
            f'  <joint name="joint{i}" type="revolute">',
            f'    <parent link="{_link_name(i - 1)}"/>',
            f'    <child link="link{i}_theta"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_num(lower)}" upper="{_num(upper)}"'
            f' effort="{_num(EFFORT_LIMIT[i - 1])}" velocity="{_num(VELOCITY_LIMIT[i - 1])}"/>',
            "  </joint>",
            f'  <joint name="joint{i}_dh" type="fixed">',
            f'    <parent link="link{i}_theta"/>',
            f'    <child link="link{i}"/>',
            f'    <origin xyz="{_nums(a, 0.0, d)}" rpy="{_nums(alpha, 0.0, 0.0)}"/>',
            "  </joint>",
        ]
    )


URDF_HEADER = """<?xml version="1.0"?>
<!-- PUMA560, generated by `python -m assets.build_puma560`
     from sims/robots/puma560/parameters.py: do not edit.

Frames: base_link and link1..link6 are the standard-DH frames 0..6 of Corke's toolbox
Puma560 (zero angles: upper arm horizontal, forearm vertical). Each DH row i is the
revolute joint{i} about z of frame i-1 (child link{i}_theta, frame i-1 turned by theta_i)
followed by the fixed joint{i}_dh, origin Tz(d_i) Tx(a_i) Rx(alpha_i), to link{i}.

Inertials: Armstrong, Khatib and Burdick (1986) as tabulated by Corke, in the link (DH)
frames: centre of mass and principal inertias about it. Motor armature Jm G^2 is not
a URDF quantity: see ARMATURE in sims/robots/puma560/parameters.py.
Limits: angles from Corke's toolbox, torques from Armstrong et al. Table 7, speeds from
Corke (1996) Table 2.21. -->
<robot name="puma560">
"""


def urdf_text(all_visuals: list[Visual]) -> str:
    """The URDF document: materials, links 0..6 with their visuals, joints 1..6."""
    parts = [URDF_HEADER.rstrip("\n")]
    for name, rgba in MATERIALS.items():
        parts.append(f'  <material name="{name}"><color rgba="{_nums(*rgba)}"/></material>')
    for i in range(7):
        parts.append(_link_xml(i, [v for v in all_visuals if v.link == i]))
        if i < 6:
            parts.append(_joint_xml(i + 1))
    parts.append("</robot>\n")
    return "\n".join(parts)


def build(out_dir: Path = ASSET_DIR) -> list[Path]:
    """Write `puma560.urdf` and `meshes/*.stl` into `out_dir`.

    Args:
        out_dir: destination folder; created if missing.

    Returns:
        The paths written, URDF first.
    """
    mesh_dir = out_dir / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    for stale in mesh_dir.glob("*.stl"):  # a renamed visual must not leave its old mesh
        stale.unlink()
    all_visuals = visuals()
    urdf_path = out_dir / "puma560.urdf"
    urdf_path.write_text(urdf_text(all_visuals), encoding="utf-8")
    written = [urdf_path]
    for v in all_visuals:
        path = mesh_dir / f"{v.name}.stl"
        # Binary STL: zeroed header, face normals, float32 vertices; no timestamps.
        path.write_bytes(link_mesh(v).export(file_type="stl"))
        written.append(path)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ASSET_DIR, help="output folder")
    args = parser.parse_args()
    for path in build(args.out):
        print(path)


if __name__ == "__main__":
    main()
