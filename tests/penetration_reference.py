"""Brute-force reference for the penetration metric: every pair of faces that share no crease, every
pair of their fan triangles, Möller's interval test in whole-array numpy (the metric's narrow phase
before the compiled kernel, without any broad phase). Slow by design: tests compare the compiled
metric with it on random and real frames."""
import numpy as np

from origami_anim.metrics.penetration import REL_TOLERANCE
from origami_anim.model.pattern import CreasePattern

CHUNK = 1 << 16


def reference_offending(pattern: CreasePattern, corners: np.ndarray, tolerance: float | None = None) -> np.ndarray:
    """(frame, face_a, face_b) rows of every penetrating pair, sorted, face_a < face_b."""
    corners = np.asarray(corners, dtype=float).reshape(-1, pattern.n_corners, 3)
    tol = REL_TOLERANCE * pattern.sheet_size if tolerance is None else float(tolerance)
    tri_a, tri_b = _triangle_pairs(pattern)
    internal = _internal_edges(pattern)
    found = []
    for frame, c in enumerate(corners):
        points = c[pattern.triangles]  # (T, 3, 3)
        normals = np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0])
        norm = np.linalg.norm(normals, axis=1, keepdims=True)
        normals /= np.where(norm > 0, norm, 1.0)
        offsets = np.einsum("mi,mi->m", normals, points[:, 0])
        for s in range(0, len(tri_a), CHUNK):
            ta, tb = tri_a[s:s + CHUNK], tri_b[s:s + CHUNK]
            hit = _cross(points, normals, offsets, internal, ta, tb, tol)
            fa, fb = pattern.triangle_face[ta[hit]], pattern.triangle_face[tb[hit]]
            found.append(np.stack([np.full(len(fa), frame), fa, fb], axis=1))
    rows = np.concatenate(found) if found else np.zeros((0, 3), dtype=np.int64)
    return np.unique(rows.astype(np.int64), axis=0).reshape(-1, 3)


def _triangle_pairs(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of triangles of two different faces that share no crease, face_a < face_b."""
    ta, tb = np.triu_indices(len(pattern.triangles), k=1)
    fa, fb = pattern.triangle_face[ta], pattern.triangle_face[tb]
    left, right = pattern.crease_faces.T
    n = pattern.n_faces
    adjacent = np.isin(np.minimum(fa, fb) * n + np.maximum(fa, fb),
                       np.minimum(left, right) * n + np.maximum(left, right))
    keep = (fa != fb) & ~adjacent
    ta, tb = ta[keep], tb[keep]
    swap = pattern.triangle_face[ta] > pattern.triangle_face[tb]
    return np.where(swap, tb, ta), np.where(swap, ta, tb)


def _internal_edges(pattern: CreasePattern) -> np.ndarray:
    first, c, _ = pattern.triangles.T
    local = c - first
    size = pattern.face_sizes[pattern.triangle_face]
    return np.stack([local > 1, np.zeros_like(local, dtype=bool), local < size - 2], axis=1)


def _cross(points, normals, offsets, internal, ta, tb, tol) -> np.ndarray:
    d_p = np.einsum("mij,mj->mi", points[ta], normals[tb]) - offsets[tb][:, None]
    d_q = np.einsum("mij,mj->mi", points[tb], normals[ta]) - offsets[ta][:, None]
    s_p, s_q = _sides(d_p, tol), _sides(d_q, tol)
    both = _crosses_plane(s_p, internal[ta]) & _crosses_plane(s_q, internal[tb])
    line = np.cross(normals[ta], normals[tb])
    line /= np.maximum(np.linalg.norm(line, axis=1, keepdims=True), np.finfo(float).tiny)
    lo_p, hi_p = _interval(np.einsum("mij,mj->mi", points[ta], line), d_p, s_p)
    lo_q, hi_q = _interval(np.einsum("mij,mj->mi", points[tb], line), d_q, s_q)
    with np.errstate(invalid="ignore"):
        return both & (np.minimum(hi_p, hi_q) - np.maximum(lo_p, lo_q) > tol)


def _sides(d, tol):
    return (d > tol).astype(np.int8) - (d < -tol)


def _crosses_plane(s, internal):
    s0, s1, s2 = s.T
    both_sides = ((s0 > 0) | (s1 > 0) | (s2 > 0)) & ((s0 < 0) | (s1 < 0) | (s2 < 0))
    on0, on1, on2 = s0 == 0, s1 == 0, s2 == 0
    along_diagonal = ((on0 & on1 & ~on2 & internal[:, 0]) | (on1 & on2 & ~on0 & internal[:, 1])
                      | (on2 & on0 & ~on1 & internal[:, 2]))
    return both_sides | along_diagonal


def _interval(t, d, s):
    t, d, s = t.T, d.T, s.T
    points = [np.where(s[k] == 0, t[k], np.nan) for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, j in ((0, 1), (1, 2), (2, 0)):
            points.append(np.where(s[k] * s[j] < 0, t[k] + d[k] / (d[k] - d[j]) * (t[j] - t[k]), np.nan))
    return np.fmin.reduce(points), np.fmax.reduce(points)
