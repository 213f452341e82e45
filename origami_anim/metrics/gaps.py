"""Gap: how far apart the copies of each shared vertex are.

A vertex shared by several faces has one copy (corner) per face; in a closed fold all its copies
coincide. The gap energy E = sum over corners |r_c - mean of its vertex's copies|^2 is what the
zero-length springs minimise; the reported gap is the distance between copies, pair by pair.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern


def apply_sparse(matrix, per_row: np.ndarray) -> np.ndarray:
    """A (M, K) matrix applied to a (N, K, D) array along K -> (N, M, D): one sparse product for all frames."""
    n, k, d = per_row.shape
    out = matrix @ per_row.transpose(1, 0, 2).reshape(k, n * d)
    return out.reshape(matrix.shape[0], n, d).transpose(1, 0, 2)


def vertex_means(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Mean position of every vertex's copies, (N, V, 3), one sparse product for all frames."""
    return apply_sparse(pattern.corner_to_vertex, corners) / np.maximum(pattern.copy_count, 1)[None, :, None]


def to_vertex_mean(pattern: CreasePattern, per_corner: np.ndarray) -> np.ndarray:
    """Each corner's way to the mean of its vertex's copies, mean_v - x_c, (N, C, 3): what a
    zero-length copy spring pulls along (of positions) or damps (of velocities)."""
    return vertex_means(pattern, per_corner)[:, pattern.vertex_of_corner] - per_corner


def own_weight(pattern: CreasePattern) -> np.ndarray:
    """Each corner's own weight in its vertex's mean, 1 - 1/copies, (C,), cached."""
    return pattern.own_copy_weight


def gap_energy(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """E per frame, (N,)."""
    d = to_vertex_mean(pattern, corners)
    return np.einsum("nci,nci->n", d, d)


def pair_distances(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Distance between the two copies of every copy pair, (N, P)."""
    i, j = pattern.copy_pairs.T
    return np.linalg.norm(corners[:, i] - corners[:, j], axis=-1)


def gap_stats(pattern: CreasePattern, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest and root-mean-square copy distance per frame, (N,), (N,): one compiled pass over the
    copy pairs (`pair_distances` would hold an (N, P) array for two numbers a frame)."""
    corners = np.asarray(corners, dtype=float)
    largest, rms = np.zeros(corners.shape[0]), np.zeros(corners.shape[0])
    _pair_gap_stats(np.ascontiguousarray(corners), pattern.copy_pairs, largest, rms)
    return largest, rms


@njit(cache=True, error_model="numpy")
def _pair_gap_stats(corners, pairs, largest, rms):
    for n in range(corners.shape[0]):
        top = total = 0.0
        for p in range(len(pairs)):
            i, j = pairs[p, 0], pairs[p, 1]
            dx, dy, dz = corners[n, i, 0] - corners[n, j, 0], corners[n, i, 1] - corners[n, j, 1], \
                corners[n, i, 2] - corners[n, j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            top, total = max(top, d2), total + d2
        if len(pairs):  # a NaN copy makes both NaN, as numpy's max and mean would
            largest[n], rms[n] = np.sqrt(top) if total == total else np.nan, np.sqrt(total / len(pairs))


def face_sums(pattern: CreasePattern, per_corner: np.ndarray) -> np.ndarray:
    """Sum a (N, C, D) corner array over each face's corners -> (N, F, D)."""
    return apply_sparse(pattern.corner_to_face, per_corner)
