"""One frame as a triangle mesh (OBJ, STL, PLY, ...) through trimesh, for printing and mesh tools.

The sheet is one connected surface: each crease-pattern vertex at the mean of its faces' copies of
it (they differ by the frame's gap), every face fanned into triangles, normals on the top side.
Zero thickness, in sheet units.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from origami_anim.io.atomic import atomic_path
from origami_anim.metrics.gaps import vertex_means
from origami_anim.model.pattern import CreasePattern

MESH_FORMATS = ("obj", "stl", "ply", "off")


def frame_mesh(pattern: CreasePattern, corners: np.ndarray) -> trimesh.Trimesh:
    """The sheet in one frame (corners (C, 3)) as a trimesh, vertices in the pattern's order."""
    vertices = vertex_means(pattern, corners[None])[0]
    faces = pattern.vertex_of_corner[pattern.triangles]
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def export_mesh(run, path, frame: int = -1, sequence: str = "corrected") -> Path:
    """Write frame `frame` of the run's corrected (or raw) sequence; the format is the suffix."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise ValueError(f"{path}: {fmt!r} is not a mesh format ({', '.join(MESH_FORMATS)})")
    corners = run.corrected_corners() if sequence == "corrected" else run.raw_corners()
    mesh = frame_mesh(run.scene.pattern, corners[frame])
    with atomic_path(path) as tmp:
        mesh.export(str(tmp), file_type=fmt)
    return path
