"""A run as FOLD 1.1: one file with every frame, or one folded form.

Multi-frame: the top level is frame 0, the crease pattern (`frame_classes: ["creasePattern"]`, 2D
vertices, edges with assignments); `file_frames` holds one `foldedForm` frame per output frame with
`frame_parent: 0` and `frame_inherit: true`, so it gives only what changes: 3D `vertices_coords`
(each vertex at the mean of its faces' copies of it; the gap is what they differ) and
`edges_foldAngle` (degrees, valley positive, as FOLD and this project count; 0 on the boundary).
`origami-anim:fps` and the frame's `origami-anim:time` (seconds) say when each frame is shown.
With contact on (layers held a paper thickness apart, so their order is in the geometry), every
frame also has `faceOrders` (`face_orders`); without it, the frames showing a key whose layer order
is stated (its `face_orders`, or a FOLD file's faceOrders) have that order.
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
                  title: str = "origami", thickness: float | None = None, stated: dict | None = None) -> dict:
    """Frame 0 the crease pattern, then one folded-form frame per row of corners (N, C, 3); with a
    contact `thickness`, each frame's faceOrders too; else `stated` (frame -> triples) where given."""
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
        **_orders(pattern, corners[k], thickness, (stated or {}).get(k)),
    } for k in range(len(corners))]
    return doc


def _orders(pattern: CreasePattern, corners: np.ndarray, thickness: float | None, stated) -> dict:
    """A frame's faceOrders entry: measured with contact on, else the stated order, else none."""
    if thickness:
        return {"faceOrders": face_orders(pattern, corners, thickness)}
    if stated is not None and len(stated):
        return {"faceOrders": np.asarray(stated, dtype=int).reshape(-1, 3).tolist()}
    return {}


def folded_form_document(pattern: CreasePattern, corners: np.ndarray, angles_deg: np.ndarray,
                         title: str = "origami", thickness: float | None = None, stated=None) -> dict:
    """One frame (corners (C, 3), angles (K,)) as a plain folded-form FOLD file."""
    doc = crease_pattern_frame(pattern, title)
    doc.update(_orders(pattern, corners, thickness, stated))
    doc.update(file_classes=["singleModel"], frame_classes=["foldedForm"], frame_attributes=["3D"])
    doc["vertices_coords"] = vertex_means(pattern, corners[None])[0].tolist()
    doc["edges_foldAngle"] = edge_fold_angles(pattern, angles_deg[None])[0].tolist()
    return doc


LAYER_PARALLEL = np.cos(np.radians(15.0))
"""Faces whose planes are within 15 degrees of parallel may be layers of one stack (a flat fold
held a thickness open at its crease is a thin wedge)."""
LAYER_REACH = 3.0
"""How close, in paper thicknesses, a face must come to another's plane to be a neighbouring layer."""


def face_orders(pattern: CreasePattern, corners: np.ndarray, thickness: float) -> list[list[int]]:
    """FOLD faceOrders of one frame (corners (C, 3)): [f, g, +1] where face f lies above face g (on
    the side g's normal points to), -1 below, for every two faces that overlap as layers: nearly
    parallel, f coming within LAYER_REACH thicknesses of g's plane, overlapping seen along g's normal."""
    from origami_anim.io.pattern_checks import _interiors_intersect, candidate_pairs
    from origami_anim.model.kinematics import face_normals

    normals = face_normals(pattern, corners[None])[0]
    m = int(pattern.face_sizes.max())
    index = np.minimum(np.arange(m)[None], pattern.face_sizes[:, None] - 1) + pattern.corner_offsets[:-1, None]
    polygons = corners[index]  # (F, m, 3), short faces padded with their last corner
    centres = polygons.mean(axis=1)
    radii = np.linalg.norm(polygons - centres[:, None], axis=2).max(axis=1)
    pairs = candidate_pairs(centres, radii + LAYER_REACH * thickness)
    f, g = pairs.T
    parallel = np.abs(np.einsum("pi,pi->p", normals[f], normals[g])) > LAYER_PARALLEL
    height = np.einsum("pci,pi->pc", polygons[f] - centres[g][:, None], normals[g])  # f's corners over g's plane
    near = (np.abs(height).min(axis=1) < LAYER_REACH * thickness) & (np.abs(height.mean(axis=1)) > 1e-3 * thickness)
    keep = parallel & near
    f, g, height = f[keep], g[keep], height[keep]
    u = polygons[g, 1] - polygons[g, 0]
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(normals[g], u)
    flat = lambda p: np.stack([np.einsum("pci,pi->pc", p - centres[g][:, None], w) for w in (u, v)], axis=-1)  # noqa: E731
    both = np.concatenate([flat(polygons[f]), flat(polygons[g])])
    k = len(f)
    overlap = _interiors_intersect(both, np.stack([np.arange(k), np.arange(k) + k], axis=1), 1e-9 * pattern.sheet_size)
    side = np.sign(height.mean(axis=1)).astype(int)
    return [[int(a), int(b), int(c)] for a, b, c in zip(f[overlap], g[overlap], side[overlap])]


def contact_thickness(scene) -> float | None:
    """The scene's contact thickness, if contact is on (layers are then ~thickness apart and ordered)."""
    for effect in scene.effects:
        if effect.kind == "contact":
            return float(effect.params["thickness"])
    return None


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
    from origami_anim.interpolation import key_face_orders

    thickness = contact_thickness(run.scene)
    stated = key_face_orders(run.scene)
    if frame is None:
        doc = fold_document(pattern, corners, angles, run.scene.animation.fps, title, thickness, stated)
    else:
        doc = folded_form_document(pattern, corners[frame], angles[frame], f"{title}: frame {frame}", thickness,
                                   stated.get(frame % len(corners)))
    return write_text(path, json.dumps(doc, indent=1) + "\n")
