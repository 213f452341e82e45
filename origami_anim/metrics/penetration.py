"""Penetration: pairs of faces whose interiors cross each other, and how deep, frame by frame.

Faces have zero thickness. Two faces A and B *penetrate* when they meet along a segment of
positive length that lies in the interior of both, so that each passes through the other's
plane there. Faces that only touch (along an edge of one of them, or at a vertex) do not
penetrate, and neither do coplanar faces that touch or overlap: the stacked layers of a flat
fold are contact. Faces that share a crease meet along it by construction and are skipped here
(a hinge folded through itself shows in its fold angle, which is measured elsewhere); faces that
share only a vertex are tested like any other pair, as they can fold through each other about it.

Depth of a penetrating pair: how far each face reaches through the other's plane on its
shallower side, with s_B(v) the signed distance of vertex v to B's plane,

    d_A = min(max_v max(s_B(v), 0), max_v max(-s_B(v), 0))   over the vertices v of A,

likewise d_B with A's plane, and depth = min(d_A, d_B). A corner poked a little way through a
large face has a small depth, whichever of the two faces is the large one.

Tolerance: one length, `REL_TOLERANCE * pattern.sheet_size` unless given in sheet units. A
vertex that close to a plane lies on it and a shared segment no longer than that is a point, so
counts do not change when the whole fold is scaled or moved rigidly, and depth scales with it.

Method: one compiled pass per frame (numba). Broad phase: face pairs whose bounding boxes overlap
within the tolerance, found on a uniform grid of cells about a face's size (every face listed in
the cells its box covers, each pair reported once, in the first cell the two boxes share); all
pairs at once for small patterns. Narrow phase, pair by pair as the broad phase finds them: the
fan triangles of the two faces by Möller's interval test ("A fast triangle-triangle
intersection test", 1997): where each triangle crosses the other's plane is a segment on the
line common to both planes, and the interiors cross where the two segments overlap by more than
the tolerance; a face pair stops at its first crossing triangle pair. A fan diagonal lies inside
its face, so a triangle that meets the other plane along a diagonal crosses it (its neighbour
across the diagonal is on the plane's other side). tests/penetration_reference.py is the same
test over every face pair in whole-array numpy; tests hold the two equal.

What zero thickness cannot show is the order of coplanar layers. A flap folded to the wrong side
of a flat stack whose layers all lie in one plane hangs beyond all of them and meets them only
along its hinge: a touch. Opening the stack's flat folds by a hair (179 degrees for 180) fans the
layers out in their order, and then the same flap crosses them (see the Petal fold tests).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners

REL_TOLERANCE = 1e-9
"""Default tolerance as a fraction of the sheet size (the diagonal of the crease pattern)."""

ALL_PAIRS_MAX_FACES = 32
"""Up to this many faces the broad phase tests all face pairs; above it the grid."""

_TINY = float(np.finfo(float).tiny)

CELLS_PER_FACE = 4
"""The grid has at most this many cells a face (and 64 more): its cells grow where the frame's
extent would need more, so the grid's memory and the time to clear it stay linear in the faces."""


@dataclass(frozen=True, eq=False)
class PenetrationResult:
    """Per frame, how many face pairs penetrate and the largest depth; and the pairs themselves."""

    pairs: np.ndarray  # (N,) int: penetrating face pairs per frame
    depth: np.ndarray  # (N,) float: the largest depth per frame, 0 where none (sheet units)
    offending: np.ndarray  # (M, 3) int: (frame, face_a, face_b), face_a < face_b, sorted
    pair_depth: np.ndarray  # (M,) float: the depth of each offending pair

    @property
    def n_frames(self) -> int:
        return len(self.pairs)

    @property
    def frames(self) -> np.ndarray:
        """The frames with at least one penetrating pair."""
        return np.flatnonzero(self.pairs)

    def pairs_at(self, frame: int) -> np.ndarray:
        """The penetrating face pairs of one frame, (k, 2)."""
        return self.offending[self.offending[:, 0] == frame, 1:]


def penetration(pattern: CreasePattern, corners: np.ndarray, tolerance: float | None = None) -> PenetrationResult:
    """Face pairs whose interiors cross, per frame, for world corners (N, C, 3) (or one frame (C, 3)).

    `tolerance` is a length in sheet units, `REL_TOLERANCE * pattern.sheet_size` by default.
    """
    corners = checked_corners(pattern, corners, "penetration")
    tol = REL_TOLERANCE * pattern.sheet_size if tolerance is None else float(tolerance)
    n_frames = corners.shape[0]
    t = _tables(pattern)
    found, pair_depth = _crossing_pairs(np.ascontiguousarray(corners), pattern.triangles, t.offsets, t.tri_start,
                                        t.tri_count, t.tri_internal, t.neighbour_offsets, t.neighbours, tol,
                                        pattern.n_faces <= ALL_PAIRS_MAX_FACES, CELLS_PER_FACE)
    order = _sorted(found, pattern.n_faces)
    offending, pair_depth = np.ascontiguousarray(found[order]), pair_depth[order]
    pairs = np.bincount(offending[:, 0], minlength=n_frames)
    depth = np.zeros(n_frames)
    if len(offending):
        hit_frames, starts = np.unique(offending[:, 0], return_index=True)
        depth[hit_frames] = np.maximum.reduceat(pair_depth, starts)
    return PenetrationResult(pairs, depth, offending, pair_depth)


def _sorted(found: np.ndarray, n_faces: int) -> np.ndarray:
    """The order that sorts the kernel's (frame, face_a, face_b) rows (each pair once, in no order)."""
    return np.argsort((found[:, 0] * n_faces + found[:, 1]) * n_faces + found[:, 2], kind="stable")


# ------------------------------------------------------ per-pattern tables
class _Tables:
    """Index arrays the kernel needs, derived once per pattern."""

    def __init__(self, pattern: CreasePattern):
        n = pattern.n_faces
        self.offsets = np.ascontiguousarray(pattern.corner_offsets)
        self.tri_count = np.ascontiguousarray(pattern.face_sizes - 2)
        self.tri_start = np.ascontiguousarray(pattern.corner_offsets[:-1] - 2 * np.arange(n))
        self.tri_internal = _internal_edges(pattern)
        # faces that share a crease, per face (CSR): never tested
        left, right = pattern.crease_faces.T
        a, b = np.concatenate([left, right]), np.concatenate([right, left])
        order = np.lexsort((b, a))
        self.neighbours = np.ascontiguousarray(b[order], dtype=np.int64)
        self.neighbour_offsets = np.searchsorted(a[order], np.arange(n + 1)).astype(np.int64)


def _tables(pattern: CreasePattern) -> _Tables:
    """The pattern's tables, cached on it (as its other derived arrays are)."""
    return pattern.cached(("penetration", "tables"), _Tables)


def _internal_edges(pattern: CreasePattern) -> np.ndarray:
    """(T, 3): whether triangle edge k (vertex k to k+1) is a fan diagonal, inside its face."""
    first, c, _ = pattern.triangles.T
    local = c - first
    size = pattern.face_sizes[pattern.triangle_face]
    return np.ascontiguousarray(np.stack([local > 1, np.zeros_like(local, dtype=bool), local < size - 2], axis=1))


# ------------------------------------------------------------ the kernel
@njit(cache=True)
def _crossing_pairs(corners, triangles, offsets, tri_start, tri_count, internal, neighbour_offsets, neighbours,
                    tol, all_pairs, cells_per_face):
    """(M, 3) rows (frame, face_a, face_b), face_a < face_b, of every crossing pair, frame by frame, in
    no order, and their depths (M,)."""
    n_faces = len(offsets) - 1
    points = np.empty((len(triangles), 3, 3))
    normals, offset = np.empty((len(triangles), 3)), np.empty(len(triangles))
    lo, hi = np.empty((n_faces, 3)), np.empty((n_faces, 3))
    out, depth = np.empty((64, 3), dtype=np.int64), np.empty(64)
    plane, planed = np.empty((n_faces, 6)), np.full(n_faces, -1, dtype=np.int64)
    count = 0
    for frame in range(corners.shape[0]):
        _triangle_planes(corners[frame], triangles, points, normals, offset)
        _face_boxes(corners[frame], offsets, tol, lo, hi)
        if all_pairs:
            pairs = _all_box_pairs(lo, hi)
        else:
            pairs = _grid_box_pairs(lo, hi, cells_per_face)
        for p in range(len(pairs)):
            a, b = pairs[p, 0], pairs[p, 1]
            if _share_crease(a, b, neighbour_offsets, neighbours):
                continue
            if _faces_cross(points, normals, offset, internal, tri_start[a], tri_count[a], tri_start[b], tri_count[b],
                            tol):
                if count == len(out):
                    out, depth = _grown(out), _grown(depth)
                out[count, 0], out[count, 1], out[count, 2] = frame, a, b
                depth[count] = _pair_depth(corners[frame], offsets, a, b, frame, plane, planed)
                count += 1
    return out[:count].copy(), depth[:count].copy()


@njit(cache=True)
def _grown(rows):
    bigger = np.empty((2 * len(rows),) + rows.shape[1:], dtype=rows.dtype)
    bigger[:len(rows)] = rows
    return bigger


@njit(cache=True)
def _triangle_planes(corners, triangles, points, normals, offset):
    """Each fan triangle's corners, unit normal (0 for a degenerate triangle: every point on its plane)
    and offset normal . first corner."""
    for t in range(len(triangles)):
        for k in range(3):
            for i in range(3):
                points[t, k, i] = corners[triangles[t, k], i]
        ux, uy, uz = points[t, 1, 0] - points[t, 0, 0], points[t, 1, 1] - points[t, 0, 1], points[t, 1, 2] - points[t, 0, 2]
        vx, vy, vz = points[t, 2, 0] - points[t, 0, 0], points[t, 2, 1] - points[t, 0, 1], points[t, 2, 2] - points[t, 0, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if norm > 0:
            nx, ny, nz = nx / norm, ny / norm, nz / norm
        normals[t, 0], normals[t, 1], normals[t, 2] = nx, ny, nz
        offset[t] = nx * points[t, 0, 0] + ny * points[t, 0, 1] + nz * points[t, 0, 2]


@njit(cache=True)
def _face_boxes(corners, offsets, tol, lo, hi):
    """Each face's box, its upper corner raised by `tol`: boxes a and b overlap within the tolerance
    (lo_a <= hi_b + tol and lo_b <= hi_a + tol on every axis) exactly when these intersect."""
    for f in range(len(offsets) - 1):
        for i in range(3):
            low = high = corners[offsets[f], i]
            for c in range(offsets[f] + 1, offsets[f + 1]):
                low, high = min(low, corners[c, i]), max(high, corners[c, i])
            lo[f, i], hi[f, i] = low, high + tol


@njit(cache=True)
def _boxes_meet(lo, hi, a, b):
    for i in range(3):
        if lo[a, i] > hi[b, i] or lo[b, i] > hi[a, i]:
            return False
    return True


@njit(cache=True)
def _all_box_pairs(lo, hi):
    n = len(lo)
    pairs = np.empty((max(n * (n - 1) // 2, 1), 2), dtype=np.int64)
    k = 0
    for a in range(n):
        for b in range(a + 1, n):
            if _boxes_meet(lo, hi, a, b):
                pairs[k, 0], pairs[k, 1] = a, b
                k += 1
    return pairs[:k]


@njit(cache=True)
def _grid_box_pairs(lo, hi, cells_per_face):
    """Pairs (a < b) of intersecting boxes, each once, by a uniform grid: cells about the mean box's
    longest side, every box in the cells it covers, a pair reported in the first cell both cover."""
    n = len(lo)
    origin, top = np.empty(3), np.empty(3)
    size = 0.0
    for i in range(3):
        origin[i], top[i] = lo[:, i].min(), hi[:, i].max()
    for f in range(n):
        size += max(hi[f, 0] - lo[f, 0], hi[f, 1] - lo[f, 1], hi[f, 2] - lo[f, 2])
    span = max(top[0] - origin[0], top[1] - origin[1], top[2] - origin[2])
    cell = max(size / n, span * 1e-6, 1e-300)
    dims = np.empty(3, dtype=np.int64)
    while True:
        total = 1
        for i in range(3):
            dims[i] = int((top[i] - origin[i]) / cell) + 1
            total *= dims[i]
        if total <= cells_per_face * n + 64:
            break
        cell *= 1.25
    first, last = np.empty((n, 3), dtype=np.int64), np.empty((n, 3), dtype=np.int64)
    starts = np.zeros(total + 1, dtype=np.int64)
    for f in range(n):
        for i in range(3):
            first[f, i] = min(int((lo[f, i] - origin[i]) / cell), dims[i] - 1)
            last[f, i] = min(int((hi[f, i] - origin[i]) / cell), dims[i] - 1)
        for x in range(first[f, 0], last[f, 0] + 1):
            for y in range(first[f, 1], last[f, 1] + 1):
                for z in range(first[f, 2], last[f, 2] + 1):
                    starts[(x * dims[1] + y) * dims[2] + z + 1] += 1
    for c in range(total):
        starts[c + 1] += starts[c]
    filled = starts[:-1].copy()
    members = np.empty(starts[total], dtype=np.int64)
    for f in range(n):
        for x in range(first[f, 0], last[f, 0] + 1):
            for y in range(first[f, 1], last[f, 1] + 1):
                for z in range(first[f, 2], last[f, 2] + 1):
                    c = (x * dims[1] + y) * dims[2] + z
                    members[filled[c]] = f
                    filled[c] += 1
    pairs = np.empty((max(4 * n, 16), 2), dtype=np.int64)
    k = 0
    for x in range(dims[0]):
        for y in range(dims[1]):
            for z in range(dims[2]):
                c = (x * dims[1] + y) * dims[2] + z
                for i in range(starts[c], starts[c + 1]):
                    a = members[i]
                    for j in range(i + 1, starts[c + 1]):
                        b = members[j]
                        if (max(first[a, 0], first[b, 0]) != x or max(first[a, 1], first[b, 1]) != y
                                or max(first[a, 2], first[b, 2]) != z or not _boxes_meet(lo, hi, a, b)):
                            continue  # reported in an earlier cell, or boxes apart
                        if k == len(pairs):
                            pairs = _grown(pairs)
                        pairs[k, 0], pairs[k, 1] = min(a, b), max(a, b)
                        k += 1
    return pairs[:k]


@njit(cache=True)
def _share_crease(a, b, neighbour_offsets, neighbours):
    for k in range(neighbour_offsets[a], neighbour_offsets[a + 1]):
        if neighbours[k] == b:
            return True
    return False


@njit(cache=True)
def _faces_cross(points, normals, offset, internal, start_a, count_a, start_b, count_b, tol):
    for ta in range(start_a, start_a + count_a):
        for tb in range(start_b, start_b + count_b):
            if _triangles_cross(points, normals, offset, internal, ta, tb, tol):
                return True
    return False


@njit(cache=True)
def _triangles_cross(points, normals, offset, internal, ta, tb, tol):
    """Whether the interiors of triangles ta and tb cross (Möller's interval test). Most pairs
    (coplanar contact, apart) stop at the first stage, whether ta crosses tb's plane."""
    dp0, dp1, dp2 = _to_plane(points, normals, offset, ta, tb)
    sp0, sp1, sp2 = _side(dp0, tol), _side(dp1, tol), _side(dp2, tol)
    if not _crosses_plane(sp0, sp1, sp2, internal[ta, 0], internal[ta, 1], internal[ta, 2]):
        return False
    dq0, dq1, dq2 = _to_plane(points, normals, offset, tb, ta)
    sq0, sq1, sq2 = _side(dq0, tol), _side(dq1, tol), _side(dq2, tol)
    if not _crosses_plane(sq0, sq1, sq2, internal[tb, 0], internal[tb, 1], internal[tb, 2]):
        return False
    ax, ay, az, bx, by, bz = normals[ta, 0], normals[ta, 1], normals[ta, 2], normals[tb, 0], normals[tb, 1], normals[tb, 2]
    lx, ly, lz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    norm = max(np.sqrt(lx * lx + ly * ly + lz * lz), _TINY)
    lx, ly, lz = lx / norm, ly / norm, lz / norm
    lo_p, hi_p = _interval(points, ta, lx, ly, lz, dp0, dp1, dp2, sp0, sp1, sp2)
    lo_q, hi_q = _interval(points, tb, lx, ly, lz, dq0, dq1, dq2, sq0, sq1, sq2)
    return min(hi_p, hi_q) - max(lo_p, lo_q) > tol


@njit(cache=True)
def _to_plane(points, normals, offset, t, other):
    """Signed distances of triangle t's corners to triangle other's plane."""
    nx, ny, nz, o = normals[other, 0], normals[other, 1], normals[other, 2], offset[other]
    return ((points[t, 0, 0] * nx + points[t, 0, 1] * ny + points[t, 0, 2] * nz) - o,
            (points[t, 1, 0] * nx + points[t, 1, 1] * ny + points[t, 1, 2] * nz) - o,
            (points[t, 2, 0] * nx + points[t, 2, 1] * ny + points[t, 2, 2] * nz) - o)


@njit(cache=True)
def _side(d, tol):
    return 1 if d > tol else (-1 if d < -tol else 0)


@njit(cache=True)
def _crosses_plane(s0, s1, s2, internal0, internal1, internal2):
    """Whether the face passes through the plane within this triangle.

    Vertices on both sides; or two vertices on the plane and their edge a fan diagonal (the face
    then crosses the plane along it). A whole edge or a lone vertex on the plane is a touch.
    """
    if (s0 > 0 or s1 > 0 or s2 > 0) and (s0 < 0 or s1 < 0 or s2 < 0):
        return True
    return ((s0 == 0 and s1 == 0 and s2 != 0 and internal0) or (s1 == 0 and s2 == 0 and s0 != 0 and internal1)
            or (s2 == 0 and s0 == 0 and s1 != 0 and internal2))


@njit(cache=True)
def _interval(points, t, lx, ly, lz, d0, d1, d2, s0, s1, s2):
    """The extent along the common line of where triangle t meets the other plane: its corners on
    the plane and its edges' sign changes (the caller has checked there are some)."""
    t0 = points[t, 0, 0] * lx + points[t, 0, 1] * ly + points[t, 0, 2] * lz
    t1 = points[t, 1, 0] * lx + points[t, 1, 1] * ly + points[t, 1, 2] * lz
    t2 = points[t, 2, 0] * lx + points[t, 2, 1] * ly + points[t, 2, 2] * lz
    lo, hi = np.inf, -np.inf
    if s0 == 0:
        lo, hi = min(lo, t0), max(hi, t0)
    if s1 == 0:
        lo, hi = min(lo, t1), max(hi, t1)
    if s2 == 0:
        lo, hi = min(lo, t2), max(hi, t2)
    if s0 * s1 < 0:
        t = t0 + d0 / (d0 - d1) * (t1 - t0)
        lo, hi = min(lo, t), max(hi, t)
    if s1 * s2 < 0:
        t = t1 + d1 / (d1 - d2) * (t2 - t1)
        lo, hi = min(lo, t), max(hi, t)
    if s2 * s0 < 0:
        t = t2 + d2 / (d2 - d0) * (t0 - t2)
        lo, hi = min(lo, t), max(hi, t)
    return lo, hi


# ------------------------------------------------------------- the depths
@njit(cache=True)
def _face_plane(corners, offsets, f, plane):
    """Face f's unit normal (Newell's, about its first corner, so a far-off fold loses no digits;
    robust for any polygon) and the mean of its corners, into plane[f] (6 numbers)."""
    c0 = offsets[f]
    nx = ny = nz = 0.0
    for c in range(c0 + 1, offsets[f + 1] - 1):
        ax, ay, az = corners[c, 0] - corners[c0, 0], corners[c, 1] - corners[c0, 1], corners[c, 2] - corners[c0, 2]
        bx, by, bz = (corners[c + 1, 0] - corners[c0, 0], corners[c + 1, 1] - corners[c0, 1],
                      corners[c + 1, 2] - corners[c0, 2])
        nx, ny, nz = nx + (ay * bz - az * by), ny + (az * bx - ax * bz), nz + (ax * by - ay * bx)
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    if norm > 0:
        nx, ny, nz = nx / norm, ny / norm, nz / norm
    plane[f, 0], plane[f, 1], plane[f, 2] = nx, ny, nz
    for i in range(3):
        total = 0.0
        for c in range(c0, offsets[f + 1]):
            total += corners[c, i]
        plane[f, 3 + i] = total / (offsets[f + 1] - c0)


@njit(cache=True)
def _reach_through(corners, offsets, f, plane, other):
    """d_f: how far face f reaches through face other's plane on its shallower side."""
    above = below = 0.0
    for c in range(offsets[f], offsets[f + 1]):
        s = ((corners[c, 0] - plane[other, 3]) * plane[other, 0] + (corners[c, 1] - plane[other, 4]) * plane[other, 1]
             + (corners[c, 2] - plane[other, 5]) * plane[other, 2])
        above, below = max(above, s), max(below, -s)
    return min(above, below)


@njit(cache=True)
def _pair_depth(corners, offsets, a, b, frame, plane, planed):
    """depth = min(d_a, d_b) of a crossing pair (module docstring); the two faces' planes made once a frame."""
    for f in (a, b):
        if planed[f] != frame:
            _face_plane(corners, offsets, f, plane)
            planed[f] = frame
    return min(_reach_through(corners, offsets, a, plane, b), _reach_through(corners, offsets, b, plane, a))
