"""Thickness violations per frame, and the crossings correction added over the raw frames.

- `thickness(pattern, corners, T)`: per frame, how many primitive pairs that share no vertex
  (corner-triangle, edge-edge, on the sheet of vertex means that contact keeps apart: see
  `effects.contact`) are closer than T, and the smallest such distance. One ipctk broad phase per
  frame (its candidates, inflated by T, feed the distance test directly); it costs about one of
  the several broad phases contact runs per corrected frame, so measuring stays cheaper than
  correcting (benchmarks/contact.py prints both).
- `added_crossings(raw, corrected)`: the penetrating face pairs (`penetration.penetration`, zero
  thickness, as before) of each corrected frame that its raw frame does not have.
"""
from __future__ import annotations

from dataclasses import dataclass

import ipctk
import numpy as np

from origami_anim.effects.contact import Contact
from origami_anim.metrics.penetration import PenetrationResult
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners


@dataclass(frozen=True, eq=False)
class ThicknessResult:
    thickness: float
    violations: np.ndarray  # (N,) int: primitive pairs closer than the thickness
    min_distance: np.ndarray  # (N,) float: the smallest of their distances, the thickness where none

    @property
    def frames(self) -> np.ndarray:
        return np.flatnonzero(self.violations)


def thickness(pattern: CreasePattern, corners: np.ndarray, thickness: float) -> ThicknessResult:
    """Pairs closer than `thickness` per frame of corners (N, C, 3) (or one frame (C, 3))."""
    corners = checked_corners(pattern, corners, "thickness")
    contact = Contact(pattern, float(thickness))
    violations = np.zeros(len(corners), dtype=np.int64)
    smallest = np.full(len(corners), float(thickness))
    for n, frame in enumerate(corners):  # one broad phase per frame: ipctk takes one frame at a time
        points = contact.points(frame)
        candidates = ipctk.Candidates()
        candidates.build(contact.mesh, points, thickness)
        found = ipctk.NormalCollisions()
        found.build(candidates, contact.mesh, points, thickness)
        violations[n] = len(found)
        if len(found):
            smallest[n] = np.sqrt(found.compute_minimum_distance(contact.mesh, points))
    return ThicknessResult(float(thickness), violations, smallest)


def added_crossings(raw: PenetrationResult, corrected: PenetrationResult) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, how many penetrating pairs correction added over the raw frame (N,), and the
    added pairs as (frame, face_a, face_b) rows."""
    if raw.n_frames != corrected.n_frames:
        raise ValueError(f"added_crossings: {raw.n_frames} raw frames against {corrected.n_frames} corrected")
    width = int(max(raw.offending[:, 1:].max(initial=0), corrected.offending[:, 1:].max(initial=0))) + 1
    keys = lambda rows: (rows[:, 0] * width + rows[:, 1]) * width + rows[:, 2]
    added = corrected.offending[~np.isin(keys(corrected.offending), keys(raw.offending))]
    return np.bincount(added[:, 0], minlength=corrected.n_frames), added


def crossings_at_shared_vertex(pattern: CreasePattern, result: PenetrationResult) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the crossing pairs between faces that share a vertex (N,), and those between
    faces that share none (N,). Contact keeps the second at zero; the first are where two faces
    meet at a vertex and their own copies of it sit apart by the hinge gap (IPC tests no primitives
    that share a vertex), so they are as deep as that gap at most."""
    _, fa, fb = result.offending.T
    incidence = pattern.corner_to_face.astype(bool).astype(np.int64) @ pattern.corner_to_vertex.T.astype(np.int64)
    shared = np.asarray(incidence[fa].multiply(incidence[fb]).sum(axis=1)).ravel() > 0
    frames = result.offending[:, 0]
    at_vertex = np.bincount(frames[shared], minlength=result.n_frames)
    return at_vertex, result.pairs - at_vertex


def contact_measures(pattern: CreasePattern, raw: np.ndarray, corrected: np.ndarray, key_frames: np.ndarray,
                     thickness_: float, raw_crossings: PenetrationResult | None = None,
                     crossings: PenetrationResult | None = None) -> dict[str, np.ndarray]:
    """The per-frame figures a run with contact reports (N,) each: pairs closer than the thickness
    (raw and corrected), the smallest distance, crossings between faces sharing no vertex and at a
    shared vertex, crossings correction added over the raw frame, and the worst corner step over
    its segment's largest raw step. `raw_crossings`, `crossings`: the two sequences' crossing pairs
    where the run has measured them already (`Metrics.crossings`), else found here."""
    from origami_anim.metrics.penetration import penetration
    from origami_anim.metrics.smoothness import step_ratio

    raw_thick, thick = thickness(pattern, raw, thickness_), thickness(pattern, corrected, thickness_)
    raw_cross = penetration(pattern, raw) if raw_crossings is None else raw_crossings
    cross = penetration(pattern, corrected) if crossings is None else crossings
    at_vertex, apart = crossings_at_shared_vertex(pattern, cross)
    return {
        "raw_thickness_violations": raw_thick.violations,
        "thickness_violations": thick.violations,
        "min_distance": thick.min_distance,
        "crossings_apart": apart,
        "crossings_at_shared_vertex": at_vertex,
        "crossings_added": added_crossings(raw_cross, cross)[0],
        "corner_step_ratio": step_ratio(raw, corrected, key_frames),
    }
