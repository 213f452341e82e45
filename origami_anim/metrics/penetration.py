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
within the tolerance, found by the face hierarchy of `broad_phase` (built once per pattern on the
flat sheet, refit to each frame's boxes, walked against itself); all pairs at once for small
patterns. The pairs that share a crease are dropped and the rest put in order of their first
face (a counting sort). Narrow phase, pair by pair in that order: the fan triangles of the
two faces by Möller's interval test ("A fast triangle-triangle intersection test", 1997): where
each triangle crosses the other's plane is a segment on the line common to both planes, and the
interiors cross where the two segments overlap by more than the tolerance; a face pair stops at
its first crossing triangle pair; each frame's crossings are put in (face_a, face_b) order as
the frame ends. A fan diagonal lies inside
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

from origami_anim.metrics.broad_phase import all_box_pairs, face_tree, next_pairs, refit, walk_buffers
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners

REL_TOLERANCE = 1e-9
"""Default tolerance as a fraction of the sheet size (the diagonal of the crease pattern)."""

ALL_PAIRS_MAX_FACES = 32
"""Up to this many faces the broad phase tests all face pairs; above it the face hierarchy."""

_TINY = float(np.finfo(float).tiny)

SORTED_ROWS_PER_FACE = 4
"""A frame's crossings are put in order by bucket (linear) up to this many a face; beyond, by a sort."""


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
    return crossings_of(pattern, np.ascontiguousarray(checked_corners(pattern, corners, "penetration")), tolerance)


def crossings_of(pattern: CreasePattern, corners: np.ndarray, tolerance: float | None = None) -> PenetrationResult:
    """`penetration` of corners the caller has checked already: finite, C-contiguous (N, C, 3) floats."""
    tol = REL_TOLERANCE * pattern.sheet_size if tolerance is None else float(tolerance)
    t, tree = _tables(pattern), face_tree(pattern)
    pairs, depth = np.zeros(len(corners), dtype=np.int64), np.zeros(len(corners))
    found, pair_depth = _crossing_pairs(corners, pattern.triangles, t.offsets, t.tri_start, t.tri_count,
                                        t.tri_internal, t.neighbour_offsets, t.neighbours, *tree.tables(),
                                        *walk_buffers(tree), tol, pattern.n_faces <= ALL_PAIRS_MAX_FACES,
                                        SORTED_ROWS_PER_FACE * pattern.n_faces, pairs, depth)
    return PenetrationResult(pairs, depth, found, pair_depth)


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
# The loops over pairs call only functions of numbers: numba counts references to every array
# passed to a function it does not inline (two atomic operations each, per call), which cost
# more than the tests themselves when they ran once per triangle pair.
@njit(cache=True, error_model="numpy")
def _crossing_pairs(corners, triangles, offsets, tri_start, tri_count, internal, neighbour_offsets, neighbours,
                    tree_left, tree_first, tree_last, tree_order, stack, walked, scratch_a, scratch_b, cut, tol,
                    all_pairs, sort_rows, frame_pairs, frame_depth):
    """(M, 3) rows (frame, face_a, face_b), face_a < face_b, of every crossing pair in corners
    (N, C, 3), in that order, and their depths (M,); each frame's count into frame_pairs (N,) and
    its largest depth into frame_depth (N,) (zeros where none)."""
    n_faces = len(offsets) - 1
    planes, face_planes = np.empty((len(triangles), 4)), np.empty((n_faces, 6))
    lo, hi = np.empty((n_faces, 3)), np.empty((n_faces, 3))
    boxes, face_boxes = np.empty((6, len(tree_left))), np.empty((6, n_faces))
    out, depth = np.empty((max(64, n_faces), 3), dtype=np.int64), np.empty(max(64, n_faces))
    by_face = np.zeros(2 * (n_faces + 1), dtype=np.int64)
    tested = np.empty((4 * n_faces + 1, 2), dtype=np.int64)
    rows, row_depth = np.empty((4 * n_faces + 1, 3), dtype=np.int64), np.empty(4 * n_faces + 1)
    plane_frame = np.full(n_faces, -1, dtype=np.int64)
    faces = np.arange(n_faces)  # all pairs are of faces already: positions in this order
    count = 0
    for frame in range(corners.shape[0]):
        _triangle_planes(corners, frame, triangles, planes)
        _face_boxes(corners, frame, offsets, tol, lo, hi)
        if all_pairs:
            walked = all_box_pairs(lo, hi)
            n_walked, order = len(walked), faces
        else:
            refit(tree_left, tree_first, tree_last, tree_order, lo, hi, boxes, face_boxes)
            walked, n_walked = _walked_pairs(tree_left, tree_first, tree_last, boxes, face_boxes, stack, walked,
                                             scratch_a, scratch_b, cut)
            order = tree_order
        if n_walked + 1 > len(tested):
            tested = np.empty((max(n_walked + 1, 2 * len(tested)), 2), dtype=np.int64)
        n_tested = _by_first_face(walked, n_walked, order, neighbour_offsets, neighbours, by_face, tested)
        if n_tested > len(rows):  # room for every pair of this frame to cross
            rows, row_depth = np.empty((n_tested, 3), dtype=np.int64), np.empty(n_tested)
        found = _narrow_phase(tested[:n_tested], frame, corners, triangles, offsets, tri_start, tri_count, internal,
                              tol, planes, face_planes, plane_frame, rows, row_depth, 0)
        if count + found > len(out):
            out, depth = _grown(out, count + found), _grown(depth, count + found)
        _sort_rows(rows, row_depth, found, by_face, out, depth, count, sort_rows)
        frame_pairs[frame] = found
        frame_depth[frame] = _largest(row_depth, found)
        count += found
    return out[:count].copy(), depth[:count].copy()


@njit(cache=True)
def _largest(values, n):
    """The largest of values[:n] (0 if n = 0), NaN if any is, as np.maximum.reduce."""
    best = 0.0
    for i in range(n):
        v = values[i]
        if i == 0 or v > best or v != v:
            best = v
        if best != best:
            return best
    return best


@njit(cache=True)
def _walked_pairs(left, first, last, boxes, face_boxes, stack, pairs, scratch_a, scratch_b, cut):
    """The frame's pairs of faces whose boxes meet (`broad_phase.next_pairs`: positions in the
    tree's order, in no particular order) in the first rows of `pairs`, or of a larger array if
    they did not fit: returns that array and how many."""
    k, top = 0, 1
    stack[0, 0], stack[0, 1] = 0, 0
    while True:
        top, k = next_pairs(left, first, last, boxes, face_boxes, stack, top, pairs, k, scratch_a, scratch_b, cut)
        if not top:
            return pairs, k
        pairs = _grown(pairs, 2 * len(pairs))


@njit(cache=True)
def _by_first_face(pairs, n_pairs, order, neighbour_offsets, neighbours, by_face, tested):
    """The first `n_pairs` pairs (positions i, j in `order`: the faces order[i], order[j]) as face
    pairs (a, b), a < b, that share no crease (faces that do meet along it: never tested), into
    `tested` in order of a (counted into buckets); returns how many they are. In that order the
    narrow phase reads the corners and planes of one face and of faces numbered near it, pair
    after pair, rather than all over the frame's arrays as the hierarchy's walk gives them, and
    pairs alike follow each other (the branches of their tests are predicted). `pairs` is
    rewritten as faces, its shared pairs marked -1; `tested` has a row to spare, where they go.
    Without a branch on whether a pair is kept: over half the walk's pairs share a crease."""
    n = len(by_face) // 2
    by_face[:n] = 0
    for p in range(n_pairs):
        fa, fb = order[pairs[p, 0]], order[pairs[p, 1]]
        a, b = min(fa, fb), max(fa, fb)
        shared = 0
        for k in range(neighbour_offsets[a], neighbour_offsets[a + 1]):
            shared |= neighbours[k] == b
        pairs[p, 0], pairs[p, 1] = a - (a + 1) * shared, b
        by_face[a + 1] += 1 - shared
    for f in range(1, n):
        by_face[f] += by_face[f - 1]
    spare = len(tested) - 1
    for p in range(n_pairs):
        a = pairs[p, 0]
        kept = a >= 0
        face = max(a, 0)
        slot = by_face[face]
        row = spare + (slot - spare) * kept
        tested[row, 0], tested[row, 1] = a, pairs[p, 1]
        by_face[face] = slot + kept
    return by_face[n - 1]


@njit(cache=True)
def _sort_rows(rows, row_depth, n, by_face, out, depth, start, limit):
    """One frame's n rows (and depths) put in (face_a, face_b) order into out[start:start + n]:
    counted into buckets by face_a (a face has a few crossings at most), each bucket sorted by
    face_b by insertion; by a sort when there are more than `limit`."""
    if n > limit:
        return _sort_rows_by_argsort(rows, row_depth, n, out, depth, start)
    faces = len(by_face) // 2  # by_face: each face's next slot, then where its bucket starts
    by_face[:] = 0
    for r in range(n):
        by_face[rows[r, 1] + 1] += 1
    for f in range(1, faces):
        by_face[f] += by_face[f - 1]
    by_face[faces:] = by_face[:faces]
    for r in range(n):
        a = rows[r, 1]
        slot = start + by_face[a]
        by_face[a] += 1
        for i in range(3):
            out[slot, i] = rows[r, i]
        depth[slot] = row_depth[r]
        while slot > start + by_face[faces + a] and out[slot - 1, 2] > out[slot, 2]:
            for i in range(3):
                out[slot - 1, i], out[slot, i] = out[slot, i], out[slot - 1, i]
            depth[slot - 1], depth[slot] = depth[slot], depth[slot - 1]
            slot -= 1


@njit(cache=True)
def _sort_rows_by_argsort(rows, row_depth, n, out, depth, start):
    keys = rows[:n, 1] * (rows[:n, 2].max() + 1) + rows[:n, 2]
    order = np.argsort(keys, kind="mergesort")
    out[start:start + n], depth[start:start + n] = rows[:n][order], row_depth[:n][order]


@njit(cache=True, error_model="numpy")
def _narrow_phase(pairs, frame, corners, triangles, offsets, tri_start, tri_count, internal, tol, planes,
                  face_planes, plane_frame, out, depth, count):
    """The candidate pairs of one frame tested, crossings written from row `count` of `out` and
    `depth` (which have room for all); returns the new count. A face's plane (for the depths) is
    made when it is first found crossing in the frame (plane_frame: the frame each face's plane in
    face_planes is of)."""
    for p in range(len(pairs)):
        a, b = pairs[p, 0], pairs[p, 1]
        hit = False
        for ta in range(tri_start[a], tri_start[a] + tri_count[a]):
            i0, i1, i2 = triangles[ta, 0], triangles[ta, 1], triangles[ta, 2]
            for tb in range(tri_start[b], tri_start[b] + tri_count[b]):
                j0, j1, j2 = triangles[tb, 0], triangles[tb, 1], triangles[tb, 2]
                hit = _triangles_cross(
                    corners[frame, i0, 0], corners[frame, i0, 1], corners[frame, i0, 2],
                    corners[frame, i1, 0], corners[frame, i1, 1], corners[frame, i1, 2],
                    corners[frame, i2, 0], corners[frame, i2, 1], corners[frame, i2, 2],
                    planes[ta, 0], planes[ta, 1], planes[ta, 2], planes[ta, 3], internal[ta, 0], internal[ta, 1],
                    internal[ta, 2],
                    corners[frame, j0, 0], corners[frame, j0, 1], corners[frame, j0, 2],
                    corners[frame, j1, 0], corners[frame, j1, 1], corners[frame, j1, 2],
                    corners[frame, j2, 0], corners[frame, j2, 1], corners[frame, j2, 2],
                    planes[tb, 0], planes[tb, 1], planes[tb, 2], planes[tb, 3], internal[tb, 0], internal[tb, 1],
                    internal[tb, 2], tol)
                if hit:
                    break
            if hit:
                break
        if not hit:
            continue
        for f in (a, b):
            if plane_frame[f] != frame:
                _face_plane(corners, frame, offsets, f, face_planes)
                plane_frame[f] = frame
        out[count, 0], out[count, 1], out[count, 2] = frame, a, b
        shallower = np.inf
        for side in range(2):  # d_a through b's plane, then d_b through a's: depth = the smaller
            f, other = (a, b) if side == 0 else (b, a)
            above = below = 0.0
            for c in range(offsets[f], offsets[f + 1]):
                d = ((corners[frame, c, 0] - face_planes[other, 3]) * face_planes[other, 0]
                     + (corners[frame, c, 1] - face_planes[other, 4]) * face_planes[other, 1]
                     + (corners[frame, c, 2] - face_planes[other, 5]) * face_planes[other, 2])
                above, below = max(above, d), max(below, -d)
            shallower = min(shallower, min(above, below))
        depth[count] = shallower
        count += 1
    return count


@njit(cache=True)
def _grown(rows, size):
    bigger = np.empty((max(size, 2 * len(rows)),) + rows.shape[1:], dtype=rows.dtype)
    bigger[:len(rows)] = rows
    return bigger


@njit(cache=True, error_model="numpy")
def _triangle_planes(corners, frame, triangles, planes):
    """Each fan triangle's unit normal (0 for a degenerate triangle: every point on its plane) and
    offset normal . first corner, into planes (T, 4)."""
    for t in range(len(triangles)):
        p, q, r = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        px, py, pz = corners[frame, p, 0], corners[frame, p, 1], corners[frame, p, 2]
        ux, uy, uz = corners[frame, q, 0] - px, corners[frame, q, 1] - py, corners[frame, q, 2] - pz
        vx, vy, vz = corners[frame, r, 0] - px, corners[frame, r, 1] - py, corners[frame, r, 2] - pz
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if norm > 0:
            nx, ny, nz = nx / norm, ny / norm, nz / norm
        planes[t, 0], planes[t, 1], planes[t, 2] = nx, ny, nz
        planes[t, 3] = nx * px + ny * py + nz * pz


@njit(cache=True)
def _face_boxes(corners, frame, offsets, tol, lo, hi):
    """Each face's box, its upper corner raised by `tol`: boxes a and b overlap within the tolerance
    (lo_a <= hi_b + tol and lo_b <= hi_a + tol on every axis) exactly when these intersect."""
    for f in range(len(offsets) - 1):
        for i in range(3):
            low = high = corners[frame, offsets[f], i]
            for c in range(offsets[f] + 1, offsets[f + 1]):
                low, high = min(low, corners[frame, c, i]), max(high, corners[frame, c, i])
            lo[f, i], hi[f, i] = low, high + tol


@njit(cache=True, error_model="numpy")
def _triangles_cross(p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z, pnx, pny, pnz, po, pi0, pi1, pi2,
                     q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z, qnx, qny, qnz, qo, qi0, qi1, qi2, tol):
    """Whether the interiors of triangles p and q cross (Möller's interval test), from their
    corners, unit normals and offsets, and which of their edges are fan diagonals. Most pairs
    (coplanar contact, apart) stop at the first stage, whether p crosses q's plane."""
    dp0, dp1, dp2 = (p0x * qnx + p0y * qny + p0z * qnz) - qo, (p1x * qnx + p1y * qny + p1z * qnz) - qo, \
        (p2x * qnx + p2y * qny + p2z * qnz) - qo
    sp0, sp1, sp2 = _side(dp0, tol), _side(dp1, tol), _side(dp2, tol)
    if not _crosses_plane(sp0, sp1, sp2, pi0, pi1, pi2):
        return False
    dq0, dq1, dq2 = (q0x * pnx + q0y * pny + q0z * pnz) - po, (q1x * pnx + q1y * pny + q1z * pnz) - po, \
        (q2x * pnx + q2y * pny + q2z * pnz) - po
    sq0, sq1, sq2 = _side(dq0, tol), _side(dq1, tol), _side(dq2, tol)
    if not _crosses_plane(sq0, sq1, sq2, qi0, qi1, qi2):
        return False
    lx, ly, lz = pny * qnz - pnz * qny, pnz * qnx - pnx * qnz, pnx * qny - pny * qnx
    norm = max(np.sqrt(lx * lx + ly * ly + lz * lz), _TINY)
    lx, ly, lz = lx / norm, ly / norm, lz / norm
    lo_p, hi_p = _interval(p0x * lx + p0y * ly + p0z * lz, p1x * lx + p1y * ly + p1z * lz,
                           p2x * lx + p2y * ly + p2z * lz, dp0, dp1, dp2, sp0, sp1, sp2)
    lo_q, hi_q = _interval(q0x * lx + q0y * ly + q0z * lz, q1x * lx + q1y * ly + q1z * lz,
                           q2x * lx + q2y * ly + q2z * lz, dq0, dq1, dq2, sq0, sq1, sq2)
    return min(hi_p, hi_q) - max(lo_p, lo_q) > tol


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


@njit(cache=True, error_model="numpy")
def _interval(t0, t1, t2, d0, d1, d2, s0, s1, s2):
    """The extent along the common line (corners at t0, t1, t2 on it) of where a triangle meets the
    other plane: its corners on the plane and its edges' sign changes (the caller has checked
    there are some)."""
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
@njit(cache=True, error_model="numpy", inline="always")  # inlined: a call would count references to its arrays
def _face_plane(corners, frame, offsets, f, face_planes):
    """Face f's unit normal (Newell's, about its first corner, so a far-off fold loses no digits;
    robust for any polygon) and the mean of its corners, into face_planes[f] (6,)."""
    c0 = offsets[f]
    nx = ny = nz = 0.0
    for c in range(c0 + 1, offsets[f + 1] - 1):
        ax, ay, az = (corners[frame, c, 0] - corners[frame, c0, 0], corners[frame, c, 1]
                      - corners[frame, c0, 1], corners[frame, c, 2] - corners[frame, c0, 2])
        bx, by, bz = (corners[frame, c + 1, 0] - corners[frame, c0, 0], corners[frame, c + 1, 1]
                      - corners[frame, c0, 1], corners[frame, c + 1, 2] - corners[frame, c0, 2])
        nx, ny, nz = nx + (ay * bz - az * by), ny + (az * bx - ax * bz), nz + (ax * by - ay * bx)
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    if norm > 0:
        nx, ny, nz = nx / norm, ny / norm, nz / norm
    face_planes[f, 0], face_planes[f, 1], face_planes[f, 2] = nx, ny, nz
    for i in range(3):
        total = 0.0
        for c in range(c0, offsets[f + 1]):
            total += corners[frame, c, i]
        face_planes[f, 3 + i] = total / (offsets[f + 1] - c0)
