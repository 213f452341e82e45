"""Gap: how far apart the copies of each shared vertex are.

A vertex shared by several faces has one copy (corner) per face; in a closed fold all its copies
coincide. The gap energy E = sum over corners |r_c - mean of its vertex's copies|^2 is what the
zero-length springs minimise; the reported gap is the distance between copies, pair by pair.
"""
from __future__ import annotations

import numpy as np

from .pattern import CreasePattern


def vertex_means(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Mean position of every vertex's copies, (N, V, 3), one sparse product for all frames."""
    n, c, _ = corners.shape
    flat = corners.transpose(1, 0, 2).reshape(c, n * 3)
    sums = pattern.corner_to_vertex @ flat
    counts = np.maximum(pattern.copy_count, 1)[:, None]
    return (sums / counts).reshape(pattern.n_vertices, n, 3).transpose(1, 0, 2)


def gap_energy(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """E per frame, (N,)."""
    means = vertex_means(pattern, corners)
    d = corners - means[:, pattern.vertex_of_corner]
    return np.einsum("nci,nci->n", d, d)


def pair_distances(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Distance between the two copies of every copy pair, (N, P)."""
    i, j = pattern.copy_pairs.T
    return np.linalg.norm(corners[:, i] - corners[:, j], axis=-1)


def gap_stats(pattern: CreasePattern, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest and root-mean-square copy distance per frame, (N,), (N,)."""
    d = pair_distances(pattern, corners)
    if d.shape[1] == 0:
        zero = np.zeros(corners.shape[0])
        return zero, zero
    return d.max(axis=1), np.sqrt(np.mean(d * d, axis=1))


def face_sums(pattern: CreasePattern, per_corner: np.ndarray) -> np.ndarray:
    """Sum a (N, C, D) corner array over each face's corners -> (N, F, D)."""
    n, c, d = per_corner.shape
    flat = per_corner.transpose(1, 0, 2).reshape(c, n * d)
    return (pattern.corner_to_face @ flat).reshape(pattern.n_faces, n, d).transpose(1, 0, 2)
