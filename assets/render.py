"""Draw the PUMA560 URDF at a few poses into a PNG, with matplotlib only (no GL context).

`python -m assets.render docs/puma560.png` writes the picture in the README. The colours
are the URDF materials as yourdfpy applies them, so the picture shows what viser shows.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from . import load_urdf

if TYPE_CHECKING:
    import yourdfpy

# (title, joints 1-3 in rad; the wrist is held at zero as in the simulations)
POSES = (
    ("q = 0: the L pose", (0.0, 0.0, 0.0)),
    ("q = (-0.5, -0.5, -0.5): paper's start", (-0.5, -0.5, -0.5)),
    ("q = (0.7, 0.3, -1.4)", (0.7, 0.3, -1.4)),
)
LIGHT = np.array([0.4, -0.7, 0.6]) / np.linalg.norm([0.4, -0.7, 0.6])


def _triangles(urdf: yourdfpy.URDF, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base-frame triangles (N, 3, 3) and their RGBA colours (N, 4) at joint angles q."""
    urdf.update_cfg(q)
    triangles, colours = [], []
    for node in urdf.scene.graph.nodes_geometry:
        pose, name = urdf.scene.graph.get(node)
        mesh = urdf.scene.geometry[name].copy()
        mesh.apply_transform(pose)
        # Painter's algorithm sorts whole faces: long hull faces would hide small parts.
        vertices, faces, index = trimesh.remesh.subdivide_to_size(
            mesh.vertices, mesh.faces, max_edge=0.04, return_index=True
        )
        rgba = mesh.visual.face_colors[index] / 255.0
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        triangles.append(mesh.triangles)
        # Lambert shading with an ambient floor, so faces turned away stay readable.
        shade = 0.45 + 0.55 * np.clip(mesh.face_normals @ LIGHT, 0.0, 1.0)
        rgba[:, :3] *= shade[:, None]
        colours.append(rgba)
    return np.concatenate(triangles), np.concatenate(colours)


def render(
    path: Path,
    poses: Sequence[tuple[str, Sequence[float]]] = POSES,
    *,
    size: tuple[float, float] = (12.0, 5.0),
) -> None:
    """Write one PNG with a panel per pose.

    Args:
        path: output file (.png).
        poses: (title, joint angles 1-3) pairs.
        size: figure size in inches.
    """
    urdf = load_urdf()
    # A bare Figure renders with Agg: no pyplot state and no display needed.
    fig = Figure(figsize=size, dpi=110)
    for k, (title, q3) in enumerate(poses):
        ax = fig.add_subplot(1, len(poses), k + 1, projection="3d")
        # The floor is always behind the arm; only the arm's own faces need depth sorting.
        ax.computed_zorder = False
        floor = np.array([[-0.4, -0.55, 0], [0.75, -0.55, 0], [0.75, 0.4, 0], [-0.4, 0.4, 0]])
        ax.add_collection3d(Poly3DCollection([floor], facecolors=(0.86, 0.87, 0.89, 1.0), zorder=0))
        triangles, colours = _triangles(urdf, np.concatenate([q3, np.zeros(3)]))
        # Edges in the face colour hide the antialiasing seams between triangles.
        ax.add_collection3d(
            Poly3DCollection(
                triangles, facecolors=colours, edgecolors=colours, linewidths=0.3, zorder=1
            )
        )
        ax.set(xlim=(-0.4, 0.75), ylim=(-0.55, 0.4), zlim=(0.0, 1.25))
        ax.set_box_aspect((1.15, 0.95, 1.25), zoom=1.15)
        ax.view_init(elev=18, azim=-70)
        ax.set_axis_off()
        ax.set_title(title, fontsize=10)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.93, wspace=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", type=Path, nargs="?", default=Path("docs/puma560.png"))
    render(parser.parse_args().path)


if __name__ == "__main__":
    main()
