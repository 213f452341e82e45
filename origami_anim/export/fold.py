"""A run as FOLD 1.1: one file with every frame, or one folded form.

Multi-frame: the top level is frame 0, the crease pattern (`frame_classes: ["creasePattern"]`, 2D
vertices, edges with assignments); `file_frames` holds one `foldedForm` frame per output frame with
`frame_parent: 0` and `frame_inherit: true`, so it gives only what changes: 3D `vertices_coords`
(each vertex at the mean of its faces' copies of it; the gap is what they differ) and
`edges_foldAngle` (degrees, valley positive, as FOLD and this project count; 0 on the boundary).
`origami-anim:fps` and the frame's `origami-anim:time` (seconds) say when each frame is shown.
A single frame is a plain folded form with everything in one frame, which FOLD tools open alone.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from origami_anim import __version__
from origami_anim.io.atomic import write_text
from origami_anim.metrics.gaps import vertex_means
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.model.pattern import CreasePattern

FPS_KEY = "origami-anim:fps"
TIME_KEY = "origami-anim:time"


def edge_assignments(pattern: CreasePattern) -> list[str]:
    """FOLD assignment of every edge in `pattern.edges` order: B on the outline, U where unassigned."""
    crease_of_edge = np.full(len(pattern.edges), -1)
    crease_of_edge[pattern.crease_edges] = np.arange(pattern.n_creases)
    creases = pattern.crease_assignment
    return [creases[k] if k >= 0 else pattern.assignments.get(tuple(int(v) for v in e), "B")
            for k, e in zip(crease_of_edge, pattern.edges)]


def edge_fold_angles(pattern: CreasePattern, crease_angles: np.ndarray) -> np.ndarray:
    """(N, E) degrees per edge from (N, K) per crease; 0 off the creases, clipped to FOLD's +-180."""
    out = np.zeros((len(crease_angles), len(pattern.edges)))
    out[:, pattern.crease_edges] = np.clip(crease_angles, -180.0, 180.0)
    return out


def crease_pattern_frame(pattern: CreasePattern, title: str) -> dict:
    return {
        "file_spec": 1.1,
        "file_creator": f"origami-anim {__version__}",
        "frame_title": title,
        "frame_classes": ["creasePattern"],
        "frame_attributes": ["2D"],
        "vertices_coords": pattern.vertices.tolist(),
        "faces_vertices": [list(f) for f in pattern.faces],
        "edges_vertices": pattern.edges.tolist(),
        "edges_assignment": edge_assignments(pattern),
    }


def fold_document(pattern: CreasePattern, corners: np.ndarray, angles_deg: np.ndarray, fps: float,
                  title: str = "origami") -> dict:
    """Frame 0 the crease pattern, then one folded-form frame per row of corners (N, C, 3)."""
    vertices = vertex_means(pattern, corners)
    edge_angles = edge_fold_angles(pattern, angles_deg)
    doc = crease_pattern_frame(pattern, title)
    doc["file_classes"] = ["animation"]
    doc[FPS_KEY] = fps
    doc["file_frames"] = [{
        "frame_title": f"{title}: frame {k}",
        "frame_classes": ["foldedForm"],
        "frame_attributes": ["3D"],
        "frame_parent": 0,
        "frame_inherit": True,
        TIME_KEY: k / fps,
        "vertices_coords": vertices[k].tolist(),
        "edges_foldAngle": edge_angles[k].tolist(),
    } for k in range(len(corners))]
    return doc


def folded_form_document(pattern: CreasePattern, corners: np.ndarray, angles_deg: np.ndarray,
                         title: str = "origami") -> dict:
    """One frame (corners (C, 3), angles (K,)) as a plain folded-form FOLD file."""
    doc = crease_pattern_frame(pattern, title)
    doc.update(file_classes=["singleModel"], frame_classes=["foldedForm"], frame_attributes=["3D"])
    doc["vertices_coords"] = vertex_means(pattern, corners[None])[0].tolist()
    doc["edges_foldAngle"] = edge_fold_angles(pattern, angles_deg[None])[0].tolist()
    return doc


def run_fold_angles(run, corners: np.ndarray, sequence: str) -> np.ndarray:
    metrics = run.corrected_metrics if sequence == "corrected" else run.raw_metrics
    if metrics is not None:
        return metrics.fold_angles
    return np.degrees(continuous_fold_angles(run.scene.pattern, corners, run.keys[0].angles))


def export_fold(run, path, frame: int | None = None, sequence: str = "corrected") -> Path:
    """Write the run (or one frame of it) as FOLD; `sequence` is 'corrected' or 'raw'."""
    corners = run.corrected_corners() if sequence == "corrected" else run.raw_corners()
    angles = run_fold_angles(run, corners, sequence)
    pattern, title = run.scene.pattern, run.scene.name
    if frame is None:
        doc = fold_document(pattern, corners, angles, run.scene.animation.fps, title)
    else:
        doc = folded_form_document(pattern, corners[frame], angles[frame], f"{title}: frame {frame}")
    return write_text(path, json.dumps(doc, indent=1) + "\n")
