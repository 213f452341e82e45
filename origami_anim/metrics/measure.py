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
from numba import njit

from origami_anim.model import kinematics
from origami_anim.metrics.deformation import edge_length_error, face_flatness_error
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners
from origami_anim.metrics.penetration import PenetrationResult, crossings_of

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
    crossings: PenetrationResult | None = None  # the crossing pairs themselves, where asked for (`keep_crossings`)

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
            deforming: bool = True, keep_crossings: bool = False) -> Metrics:
    """Metrics of a sequence of corner positions (N, C, 3); `start_angles` (K,) radians gives the
    first frame's flat-fold sides. `deforming=False` (rigid faces) skips face flatness and edge
    length error, which are rounding for rigid faces: they come back as zeros, not measured.
    `keep_crossings`: also keep the crossing pairs (`Metrics.crossings`), for measures that compare
    two sequences' pairs (`thickness.contact_measures`) without finding them again."""
    return combine(pattern, [measure_part(pattern, corners, deforming, keep_crossings)], start_angles)


@dataclass(frozen=True, eq=False)
class PartMetrics:
    """What one chunk of frames measures on its own; `combine` joins chunks in frame order and
    adds what looks along the frames (flat folds' sides, angles followed through +-180)."""

    gap_max: np.ndarray
    gap_rms: np.ndarray
    crossing_pairs: np.ndarray
    crossing_depth: np.ndarray
    crease_angles: np.ndarray  # (n, K) radians in [-pi, pi], flat folds not yet given a side
    face_flatness: np.ndarray
    edge_length_error: np.ndarray
    deforming: bool
    crossings: PenetrationResult | None = None


def measure_part(pattern: CreasePattern, corners: np.ndarray, deforming: bool = True,
                 keep_crossings: bool = False) -> PartMetrics:
    """The frame-by-frame metrics of the frames `corners` (N, C, 3), for `combine`."""
    corners = np.asarray(corners, dtype=float)
    if corners.ndim != 3 or corners.shape[1:] != (pattern.n_corners, 3) or not len(corners):
        checked_corners(pattern, corners, "metrics")  # says what the shape should be
    corners = corners if corners.flags.c_contiguous else _in_frame_order(corners)
    if not _all_finite(corners):
        raise FloatingPointError("metrics: a pose contains NaN or infinity; the frames cannot be measured")
    gap_max, gap_rms = gap_stats(pattern, corners)
    faces = crossings_of(pattern, corners)
    if deforming:  # a deforming model (spring-mesh) shows its bend and stretch here
        flatness, stretch = face_flatness_error(pattern, corners), edge_length_error(pattern, corners)
    else:
        flatness = stretch = np.zeros(len(corners))
    return PartMetrics(gap_max, gap_rms, faces.pairs, faces.depth, kinematics.crease_angles(pattern, corners),
                       flatness, stretch, deforming, faces if keep_crossings else None)


def _in_frame_order(corners: np.ndarray) -> np.ndarray:
    """A C-ordered copy of corners (N, C, 3) that are not: poses make them with the frames
    innermost, and numpy's copy reads them frame by frame across the whole array (3x slower)."""
    out = np.empty(corners.shape)
    _copy_corner_by_corner(corners, out)
    return out


@njit(cache=True)
def _copy_corner_by_corner(corners, out):
    for c in range(corners.shape[1]):
        for n in range(corners.shape[0]):
            for i in range(3):
                out[n, c, i] = corners[n, c, i]


@njit(cache=True)
def _all_finite(values):
    """Whether every number of an array is finite, in one pass without a temporary array."""
    for x in values.ravel():
        if not np.isfinite(x):
            return False
    return True


def join_parts(parts) -> PartMetrics:
    """Consecutive parts of one sequence as one part."""
    parts = list(parts)
    if len(parts) == 1:
        return parts[0]
    fields = ("gap_max", "gap_rms", "crossing_pairs", "crossing_depth", "crease_angles", "face_flatness",
              "edge_length_error")
    return PartMetrics(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields), all(p.deforming for p in parts),
                       _joined_crossings([p.crossings for p in parts]))


def _joined_crossings(parts) -> PenetrationResult | None:
    """Consecutive parts' crossing pairs as one sequence's (frames renumbered), None unless every part kept them."""
    if any(p is None for p in parts):
        return None
    starts = np.cumsum([0] + [p.n_frames for p in parts[:-1]])
    rows = np.concatenate([p.offending + [start, 0, 0] for p, start in zip(parts, starts)])
    return PenetrationResult(np.concatenate([p.pairs for p in parts]), np.concatenate([p.depth for p in parts]),
                             rows.reshape(-1, 3), np.concatenate([p.pair_depth for p in parts]))


def combine(pattern: CreasePattern, parts, start_angles: np.ndarray | None = None) -> Metrics:
    """Metrics of consecutive chunks of one sequence (`measure_part`), as `measure` of them all."""
    whole = join_parts(parts)
    hint = _assignment_signs(pattern) if start_angles is None else np.sign(start_angles)
    degrees, through, depth = followed_angles(pattern, whole.crease_angles, hint)
    return Metrics(whole.gap_max, whole.gap_rms, whole.crossing_pairs, np.maximum(whole.crossing_depth, depth),
                   degrees, through, whole.face_flatness, whole.edge_length_error, whole.deforming, whole.crossings)


def followed_angles(pattern: CreasePattern, crease_angles: np.ndarray, hint: np.ndarray):
    """The crease angles (N, K) in [-pi, pi] of consecutive frames, flat folds given their sides
    (`kinematics.sided_angles` with `hint`) and followed along the frames (`np.unwrap`): in degrees
    (N, K); the creases folded through per frame (N,) and how deep (N,) (`folded_through`). One
    compiled pass a crease, the same arithmetic as those whole-array forms (tests hold them equal)."""
    rho = np.ascontiguousarray(crease_angles, dtype=float)
    degrees = np.empty_like(rho)
    through = np.zeros(len(rho), dtype=np.int64)
    capacity = max(16, rho.shape[1])  # a frame's worth of creases: one pass, unless more than that fold through
    while True:  # the creases folded through are listed in a buffer of `capacity`, made larger if they overflow it
        found, found_angle = np.empty((capacity, 2), dtype=np.int64), np.empty(capacity)
        through[:] = 0
        count = _sided_unwrapped(rho, np.ascontiguousarray(np.sign(hint), dtype=float), kinematics.FLAT_TOLERANCE,
                                 FOLD_THROUGH_TOLERANCE, degrees, through, found, found_angle)
        if count <= capacity:
            break
        capacity = count
    depth = np.zeros(len(rho))
    if count:  # rare: numpy's sine on the few creases folded through, as `folded_through` takes it
        frame, crease = found[:count].T
        reach = np.sin(np.clip(np.abs(found_angle[:count]) - np.pi, 0, np.pi / 2)) * _crease_reach(pattern)[crease]
        np.maximum.at(depth, frame, reach)
    return degrees, through, depth


@njit(cache=True)
def _sided_unwrapped(rho, hint, flat_tolerance, through_tolerance, degrees, through, found, found_angle):
    """Per crease: each frame's side (its sign unless within `flat_tolerance` of +-pi, else the
    hint's sign, else the nearest frame before, else after, that has one, else valley), the sided
    angle followed along the frames as `np.unwrap` does, into `degrees`; counts the folds past +-pi
    by more than `through_tolerance` per frame into `through`, lists their (frame, crease) and
    angle (radians) in `found`, `found_angle` as far as they hold, and returns how many there are.
    (No array is made or replaced in the loop: numba would count references at every step.)"""
    n, n_creases = rho.shape
    side = np.empty(n)
    count = 0
    for k in range(n_creases):
        first_known, last = -1, 0.0
        for t in range(n):
            a = rho[t, k]
            s = (-1.0 if a < 0 else 1.0) if np.pi - abs(a) >= flat_tolerance else hint[k]
            if s != 0:
                last = s
                if first_known < 0:
                    first_known = t
            side[t] = last
        lead = 1.0 if first_known < 0 else side[first_known]
        for t in range(n if first_known < 0 else first_known):
            side[t] = lead
        correction, previous = 0.0, 0.0
        for t in range(n):
            p = side[t] * abs(rho[t, k])
            if t:  # np.unwrap: a step of pi or more is taken modulo 2 pi
                dd = p - previous
                ddmod = _python_mod(dd + np.pi, 2 * np.pi) - np.pi
                if ddmod == -np.pi and dd > 0:
                    ddmod = np.pi
                correction += 0.0 if abs(dd) < np.pi else ddmod - dd
                previous, p = p, p + correction
            else:
                previous = p
            degrees[t, k] = p * (180.0 / np.pi)
            if abs(p) - np.pi > through_tolerance:
                through[t] += 1
                if count < len(found):
                    found[count, 0], found[count, 1], found_angle[count] = t, k, p
                count += 1
    return count


@njit(cache=True)
def _python_mod(a, b):
    """a mod b with the divisor's sign, as numpy's and Python's % on floats."""
    m = np.fmod(a, b)
    if m != 0:
        if (b < 0) != (m < 0):
            m += b
    else:
        m = np.copysign(0.0, b)
    return m


def _assignment_signs(pattern: CreasePattern) -> np.ndarray:
    return pattern.cached(("metrics", "assignment signs"), kinematics.assignment_signs)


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
