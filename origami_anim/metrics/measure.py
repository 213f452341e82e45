"""Frames -> metrics: gap, penetration and fold angles per frame.

- gap: the largest and the root-mean-square distance between copies of a shared vertex.
- penetration: face pairs whose interiors cross (`penetration.penetration`, zero-thickness faces,
  coplanar layers are contact) plus creases whose two faces have folded through each other:
  a crease's angle, followed continuously from frame to frame, passing beyond +-180 degrees.
- fold angles: every crease's signed angle (FOLD sign, valley positive), degrees.
- deformation (face flatness, edge length error): how far faces bend and stretch, measured only
  for frames whose faces may deform (`deforming=True`: a spring-mesh correction). Rigid faces
  (rigid solvers' frames, the raw poses) keep them at rounding, so they are not measured there:
  the fields are zeros and `deformation_measured` is False (reports keep their columns).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from origami_anim.model import kinematics
from origami_anim.metrics.deformation import edge_length_error, face_flatness_error
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.pattern import CreasePattern
from origami_anim.metrics.penetration import penetration

FOLD_THROUGH_TOLERANCE = np.radians(0.01)
"""A crease counts as folded through once its angle passes +-180 degrees by more than this."""


@dataclass(frozen=True, eq=False)
class Metrics:
    gap_max: np.ndarray  # (N,) sheet units
    gap_rms: np.ndarray  # (N,)
    crossing_pairs: np.ndarray  # (N,) face pairs whose interiors cross
    penetration_depth: np.ndarray  # (N,) sheet units, of crossings and of creases folded through
    fold_angles: np.ndarray  # (N, K) degrees, followed continuously (may pass +-180 when folded through)
    creases_folded_through: np.ndarray  # (N,)
    face_flatness: np.ndarray  # (N,) largest distance of a corner from its face's best-fit plane (0: not measured)
    edge_length_error: np.ndarray  # (N,) largest relative change of a face's edge or diagonal length (0: not measured)
    deformation_measured: bool = True  # False: rigid faces, face_flatness and edge_length_error not measured

    @property
    def n_frames(self) -> int:
        return len(self.gap_max)

    @property
    def penetrations(self) -> np.ndarray:
        """(N,) everything that passes paper through paper: crossing face pairs + creases folded through."""
        return self.crossing_pairs + self.creases_folded_through

    @property
    def penetrating_pairs(self) -> np.ndarray:
        """Deprecated name of `penetrations` (it never counted pairs only)."""
        warnings.warn("Metrics.penetrating_pairs is now Metrics.penetrations (crossing_pairs + creases_folded_through)",
                      DeprecationWarning, stacklevel=2)
        return self.penetrations

    def summary(self) -> dict:
        return {
            "gap_max_worst": float(self.gap_max.max(initial=0.0)),
            "gap_max_mean": float(self.gap_max.mean()) if self.n_frames else 0.0,
            "gap_rms_mean": float(self.gap_rms.mean()) if self.n_frames else 0.0,
            "frames_with_penetration": int(np.count_nonzero(self.penetrations)),
            "penetration_depth_worst": float(self.penetration_depth.max(initial=0.0)),
            "face_flatness_worst": float(self.face_flatness.max(initial=0.0)),
            "edge_length_error_worst": float(self.edge_length_error.max(initial=0.0)),
            "deformation_measured": self.deformation_measured,
        }


def measure(pattern: CreasePattern, corners: np.ndarray, start_angles: np.ndarray | None = None,
            deforming: bool = True) -> Metrics:
    """Metrics of a sequence of corner positions (N, C, 3); `start_angles` (K,) radians gives the
    first frame's flat-fold sides. `deforming=False` (rigid faces) skips face flatness and edge
    length error, which are rounding for rigid faces: they come back as zeros, not measured."""
    if not np.isfinite(corners).all():
        raise FloatingPointError("metrics: a pose contains NaN or infinity; the frames cannot be measured")
    gap_max, gap_rms = gap_stats(pattern, corners)
    faces = penetration(pattern, corners)
    angles = continuous_fold_angles(pattern, corners, start_angles)
    through, depth = folded_through(pattern, angles)
    if deforming:  # a deforming model (spring-mesh) shows its bend and stretch here
        flatness, stretch = face_flatness_error(pattern, corners), edge_length_error(pattern, corners)
    else:
        flatness = stretch = np.zeros(len(corners))
    return Metrics(gap_max, gap_rms, faces.pairs, np.maximum(faces.depth, depth), np.degrees(angles), through,
                   flatness, stretch, deforming)


def continuous_fold_angles(pattern: CreasePattern, corners: np.ndarray, start_angles=None) -> np.ndarray:
    """Fold angles (N, K) radians, unwrapped along the frames so a fold through 180 shows as > 180."""
    hint = kinematics.assignment_signs(pattern) if start_angles is None else np.sign(start_angles)
    angles = kinematics.fold_angles_from_corners(pattern, corners, hint)
    return np.unwrap(angles, axis=0)


def folded_through(pattern: CreasePattern, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Creases folded past +-180 per frame (N,), and how deep the faces reach through (N,)."""
    excess = np.abs(angles) - np.pi
    through = excess > FOLD_THROUGH_TOLERANCE
    reach = _crease_reach(pattern)
    depth = np.where(through, np.sin(np.clip(excess, 0, np.pi / 2)) * reach, 0.0)
    return through.sum(axis=1), depth.max(axis=1, initial=0.0)


def _crease_reach(pattern: CreasePattern) -> np.ndarray:
    """For each crease, the smaller of its two faces' farthest distances from the crease line
    (cached on the pattern: it depends on the flat sheet alone)."""
    return pattern.cached(("metrics", "crease reach"), _crease_reach_of)


def _crease_reach_of(pattern: CreasePattern) -> np.ndarray:
    direction, point = kinematics.crease_axes(pattern)
    faces = pattern.crease_faces.ravel()  # (2K,): left, right, left, right, ...
    sizes = pattern.face_sizes[faces]
    owner = np.repeat(np.arange(len(faces)), sizes)  # which (crease, side) each expanded corner serves
    corner = pattern.corner_offsets[faces][owner] + (np.arange(sizes.sum()) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    k = owner // 2
    rel = pattern.corner_xy[corner] - point[k, :2]
    dist = np.abs(rel[:, 0] * direction[k, 1] - rel[:, 1] * direction[k, 0])
    if not len(faces):
        return np.zeros(0)
    farthest = np.maximum.reduceat(dist, np.cumsum(sizes) - sizes)
    return farthest.reshape(-1, 2).min(axis=1)
