"""How far faces are from rigid: flatness and edge-length errors of corner positions.

Rigid models (spring-hinge) keep both at rounding level; the spring-mesh model lets faces bend,
twist and stretch, and these say by how much. Both take a corner array (N, C, 3) in the order of
`CreasePattern` corners and work on all frames and faces at once.
"""
from __future__ import annotations

import numpy as np

from origami_anim.metrics.gaps import face_sums
from origami_anim.model.pattern import CreasePattern


def face_corner_pairs(pattern: CreasePattern) -> np.ndarray:
    """Every pair of corners of the same face (its edges and all diagonals), (S, 2), cached.

    For a polygon these springs hold its in-plane shape; a triangle's three are its edges.
    """
    return pattern.face_corner_pairs


def rest_lengths(pattern: CreasePattern) -> np.ndarray:
    """Crease-pattern distance between the two corners of every face pair, (S,), cached."""
    return pattern.face_corner_pair_lengths


def edge_length_strain(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Relative length change |L / L0 - 1| of every face edge and diagonal, (N, S)."""
    i, j = face_corner_pairs(pattern).T
    length = np.linalg.norm(corners[:, j] - corners[:, i], axis=-1)
    return np.abs(length / rest_lengths(pattern) - 1.0)


def edge_length_error(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Largest relative change of a face's edge or diagonal length per frame, (N,)."""
    return edge_length_strain(pattern, corners).max(axis=1)


def face_flatness(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Largest distance of each face's corners from the face's best-fit plane, (N, F)."""
    f = pattern.face_of_corner
    counts = pattern.face_sizes[None, :, None]
    centre = face_sums(pattern, corners) / counts
    d = corners - centre[:, f]
    scatter = face_sums(pattern, np.einsum("nci,ncj->ncij", d, d).reshape(*d.shape[:2], 9))
    _, vectors = np.linalg.eigh(scatter.reshape(*scatter.shape[:2], 3, 3))
    normal = vectors[..., 0]  # least-scatter direction: the best-fit plane's normal
    distance = np.abs(np.einsum("nci,nci->nc", d, normal[:, f]))
    return _face_max(pattern, distance)


def face_flatness_error(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Largest distance of any face's corners from its best-fit plane per frame, (N,)."""
    return face_flatness(pattern, corners).max(axis=1)


def _face_max(pattern: CreasePattern, per_corner: np.ndarray) -> np.ndarray:
    """Maximum of a (N, C) corner array over each face's corners (faces are contiguous runs), (N, F)."""
    return np.maximum.reduceat(per_corner, pattern.corner_offsets[:-1], axis=1)
