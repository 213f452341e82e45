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

Method. Broad phase: face pairs whose bounding boxes overlap in the same frame; all pairs at once
for small patterns, for large ones a k-d tree of the faces' bounding spheres (one tree for all
frames, each frame shifted along x so that frames never meet). Narrow phase: every candidate
pair of fan triangles at once, by Möller's interval test ("A fast triangle-triangle intersection
test", 1997): where each triangle crosses the other's plane is a segment on the line common to
both planes, and the interiors cross where the two segments overlap by more than the tolerance.
A fan diagonal lies inside its face, so a triangle that meets the other plane along a diagonal
crosses it (its neighbour across the diagonal is on the plane's other side).

What zero thickness cannot show is the order of coplanar layers. A flap folded to the wrong side
of a flat stack whose layers all lie in one plane hangs beyond all of them and meets them only
along its hinge: a touch. Opening the stack's flat folds by a hair (179 degrees for 180) fans the
layers out in their order, and then the same flap crosses them (see the Petal fold tests).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners

REL_TOLERANCE = 1e-9
"""Default tolerance as a fraction of the sheet size (the diagonal of the crease pattern)."""

ALL_PAIRS_MAX_FACES = 32
"""Up to this many faces the broad phase tests all face pairs; above it a k-d tree (measured:
the two break even near 32 faces over 120 frames; at 200 faces the tree is 3 times faster)."""

FACES_PER_STEP = 1 << 18
"""Frames are measured in groups of about this many faces in all (bounds memory)."""

PAIRS_PER_STEP = 1 << 17
"""Candidate triangle pairs tested per narrow-phase step (bounds memory)."""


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
    step = max(1, FACES_PER_STEP // pattern.n_faces)
    found = [_offending(pattern, corners[s:s + step], tol) + [s, 0, 0] for s in range(0, n_frames, step)]
    offending = np.concatenate(found) if found else np.zeros((0, 3), dtype=np.int64)
    pair_depth = _depths(pattern, corners, offending)
    pairs = np.bincount(offending[:, 0], minlength=n_frames)
    depth = np.zeros(n_frames)
    if len(offending):
        hit_frames, starts = np.unique(offending[:, 0], return_index=True)
        depth[hit_frames] = np.maximum.reduceat(pair_depth, starts)
    return PenetrationResult(pairs, depth, offending, pair_depth)


def _offending(pattern: CreasePattern, corners: np.ndarray, tol: float) -> np.ndarray:
    """(frame, face_a, face_b) of every penetrating pair in these frames."""
    lo, hi = _face_boxes(pattern, corners)
    frame, fa, fb = _candidate_faces(pattern, lo, hi, tol)
    frame, ta, tb = _triangle_pairs(pattern, frame, fa, fb)
    triangles = _Triangles.of(pattern, corners)
    hit = np.zeros(len(frame), dtype=bool)
    for s in range(0, len(frame), PAIRS_PER_STEP):
        part = slice(s, s + PAIRS_PER_STEP)
        hit[part] = _triangles_cross(pattern, triangles, frame[part], ta[part], tb[part], tol)
    return _unique_face_pairs(pattern, frame[hit], ta[hit], tb[hit])


# ------------------------------------------------------ per-pattern tables
class _Tables:
    """Index arrays the test needs, derived once per pattern."""

    def __init__(self, pattern: CreasePattern):
        self.n_faces = n = pattern.n_faces
        left, right = pattern.crease_faces.T
        self.adjacent_keys = np.unique(np.minimum(left, right) * n + np.maximum(left, right))
        self.tri_count = pattern.face_sizes - 2
        self.all_triangles = bool((self.tri_count == 1).all())  # then triangle index = face index
        self.tri_start = pattern.corner_offsets[:-1] - 2 * np.arange(n)
        self.tri_internal = _internal_edges(pattern)
        self.face_corners, self.real_slot = pattern.padded_face_corners
        self._all_pairs = None

    def not_adjacent(self, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
        return ~np.isin(fa * self.n_faces + fb, self.adjacent_keys)

    def all_pairs(self) -> np.ndarray:
        if self._all_pairs is None:
            fa, fb = np.triu_indices(self.n_faces, k=1)
            keep = self.not_adjacent(fa, fb)
            self._all_pairs = np.stack([fa[keep], fb[keep]])
        return self._all_pairs


def _tables(pattern: CreasePattern) -> _Tables:
    """The pattern's tables, cached on it (as its other derived arrays are)."""
    return pattern.cached(("penetration", "tables"), _Tables)


def _internal_edges(pattern: CreasePattern) -> np.ndarray:
    """(T, 3): whether triangle edge k (vertex k to k+1) is a fan diagonal, inside its face."""
    first, c, _ = pattern.triangles.T
    local = c - first
    size = pattern.face_sizes[pattern.triangle_face]
    return np.stack([local > 1, np.zeros_like(local, dtype=bool), local < size - 2], axis=1)


# ------------------------------------------------------------ broad phase
def _face_boxes(pattern: CreasePattern, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    starts = pattern.corner_offsets[:-1]
    return np.minimum.reduceat(corners, starts, axis=1), np.maximum.reduceat(corners, starts, axis=1)


def _candidate_faces(pattern: CreasePattern, lo: np.ndarray, hi: np.ndarray, tol: float):
    """(frame, face_a, face_b) with face_a < face_b, not sharing a crease, boxes overlapping."""
    if pattern.n_faces <= ALL_PAIRS_MAX_FACES:
        fa, fb = _tables(pattern).all_pairs()
        overlap = ((lo[:, fa] <= hi[:, fb] + tol) & (lo[:, fb] <= hi[:, fa] + tol)).all(axis=-1)
        frame, p = np.nonzero(overlap)
        return frame, fa[p], fb[p]
    return _tree_candidates(pattern, lo, hi, tol)


def _tree_candidates(pattern: CreasePattern, lo: np.ndarray, hi: np.ndarray, tol: float):
    n_frames, n_faces, _ = lo.shape
    centre = 0.5 * (lo + hi)
    reach = np.linalg.norm(hi - lo, axis=-1).max() + tol  # twice the largest bounding-sphere radius
    points = centre.reshape(-1, 3).copy()
    # frames side by side along x, further apart than any pair the query returns
    spacing = np.ptp(points[:, 0]) + 2.0 * reach + pattern.sheet_size
    points[:, 0] += np.repeat(np.arange(n_frames), n_faces) * spacing
    i, j = cKDTree(points).query_pairs(reach, output_type="ndarray").T
    i, j = _overlapping(lo.reshape(-1, 3), hi.reshape(-1, 3), i, j, tol)
    frame, fa, fb = i // n_faces, i % n_faces, j % n_faces  # i < j within one frame: fa < fb
    keep = _tables(pattern).not_adjacent(fa, fb)
    return frame[keep], fa[keep], fb[keep]


def _overlapping(lo: np.ndarray, hi: np.ndarray, i: np.ndarray, j: np.ndarray, tol: float):
    """The pairs (i, j) of boxes (rows of lo, hi) that overlap within `tol`, one axis at a time: each
    axis tests only the pairs the last one kept (the spheres' pairs are mostly boxes apart)."""
    for axis in range(3):
        low, high = np.ascontiguousarray(lo[:, axis]), np.ascontiguousarray(hi[:, axis])
        keep = (np.take(low, i) <= np.take(high, j) + tol) & (np.take(low, j) <= np.take(high, i) + tol)
        i, j = i[keep], j[keep]
    return i, j


def _triangle_pairs(pattern: CreasePattern, frame: np.ndarray, fa: np.ndarray, fb: np.ndarray):
    """Every pair of fan triangles of the candidate face pairs: (frame, triangle_a, triangle_b)."""
    t = _tables(pattern)
    if t.all_triangles:
        return frame, fa, fb
    na, nb = t.tri_count[fa], t.tri_count[fb]
    m = na * nb
    owner = np.repeat(np.arange(len(fa)), m)
    local = np.arange(int(m.sum())) - np.repeat(np.cumsum(m) - m, m)
    nb_owner = nb[owner]
    return frame[owner], t.tri_start[fa][owner] + local // nb_owner, t.tri_start[fb][owner] + local % nb_owner


# ----------------------------------------------------------- narrow phase
@dataclass(frozen=True)
class _Triangles:
    """Every triangle of every frame, flattened to index frame * T + triangle."""

    points: np.ndarray  # (N T, 3, 3)
    normals: np.ndarray  # (N T, 3) unit; 0 for a degenerate triangle (every point on its plane)
    offsets: np.ndarray  # (N T,) normal . first vertex
    per_frame: int

    @staticmethod
    def of(pattern: CreasePattern, corners: np.ndarray) -> "_Triangles":
        points = np.take(corners, pattern.triangles, axis=1).reshape(-1, 3, 3)  # take: contiguous, reshape free
        n = np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n /= np.where(norm > 0, norm, 1.0)
        return _Triangles(points, n, np.einsum("mi,mi->m", n, points[:, 0]), len(pattern.triangles))


def _triangles_cross(pattern, triangles: _Triangles, frame, ta, tb, tol) -> np.ndarray:
    """Whether the interiors of triangles ta and tb cross in their frames (Möller's interval test).

    Each stage runs only on the pairs the last one kept: most candidates (coplanar contact, apart)
    stop at the first, whether triangle a crosses b's plane."""
    internal = _tables(pattern).tri_internal
    ka, kb = frame * triangles.per_frame + ta, frame * triangles.per_frame + tb
    d_p, s_p = _to_plane(triangles, ka, kb, tol)
    m = np.flatnonzero(_crosses_plane(s_p, np.take(internal, ta, axis=0)))
    d_p, s_p, ka, kb = d_p[m], s_p[m], ka[m], kb[m]
    d_q, s_q = _to_plane(triangles, kb, ka, tol)
    both = np.flatnonzero(_crosses_plane(s_q, np.take(internal, np.take(tb, m), axis=0)))
    m, ka, kb = m[both], ka[both], kb[both]
    d_p, s_p, d_q, s_q = d_p[both], s_p[both], d_q[both], s_q[both]
    p, q = (np.take(triangles.points, k, axis=0) for k in (ka, kb))  # take: far faster than p[k]
    line = np.cross(np.take(triangles.normals, ka, axis=0), np.take(triangles.normals, kb, axis=0))
    line /= np.maximum(np.linalg.norm(line, axis=1, keepdims=True), np.finfo(float).tiny)
    lo_p, hi_p = _interval(np.einsum("mij,mj->mi", p, line), d_p, s_p)
    lo_q, hi_q = _interval(np.einsum("mij,mj->mi", q, line), d_q, s_q)
    hit = np.zeros(len(frame), dtype=bool)
    hit[m] = np.minimum(hi_p, hi_q) - np.maximum(lo_p, lo_q) > tol
    return hit


def _to_plane(triangles: _Triangles, k: np.ndarray, other: np.ndarray, tol: float):
    """Signed distances (M, 3) of triangles k's vertices to triangles other's planes, and their sides."""
    points = np.take(triangles.points, k, axis=0)
    d = np.einsum("mij,mj->mi", points, np.take(triangles.normals, other, axis=0)) - np.take(triangles.offsets, other)[:, None]
    return d, _sides(d, tol)


def _sides(d: np.ndarray, tol: float) -> np.ndarray:
    return (d > tol).astype(np.int8) - (d < -tol)


def _crosses_plane(s: np.ndarray, internal: np.ndarray) -> np.ndarray:
    """Whether the face passes through the plane within this triangle.

    Vertices on both sides; or two vertices on the plane and their edge a fan diagonal (the face
    then crosses the plane along it). A whole edge or a lone vertex on the plane is a touch.
    """
    s0, s1, s2 = s.T  # columns, not reductions over an axis of 3: those are slow in numpy
    both_sides = ((s0 > 0) | (s1 > 0) | (s2 > 0)) & ((s0 < 0) | (s1 < 0) | (s2 < 0))
    on0, on1, on2 = s0 == 0, s1 == 0, s2 == 0
    along_diagonal = ((on0 & on1 & ~on2 & internal[:, 0])
                      | (on1 & on2 & ~on0 & internal[:, 1])
                      | (on2 & on0 & ~on1 & internal[:, 2]))
    return both_sides | along_diagonal


def _interval(t: np.ndarray, d: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The extent along the common line (projections t) of where a triangle meets the other plane.

    Its points are the vertices on the plane and the edges' sign changes; the caller has checked
    there are some. Column by column with fmin/fmax (which skip NaN): nanmin over an axis of 6 is slow.
    """
    t, d, s = t.T, d.T, s.T  # columns: vertex k, and edge k from vertex k to k + 1
    points = [np.where(s[k] == 0, t[k], np.nan) for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, j in ((0, 1), (1, 2), (2, 0)):
            points.append(np.where(s[k] * s[j] < 0, t[k] + d[k] / (d[k] - d[j]) * (t[j] - t[k]), np.nan))
    lo, hi = points[0], points[0].copy()
    for column in points[1:]:  # 5 columns: the candidate points of one triangle, not faces or frames
        np.fmin(lo, column, out=lo)
        np.fmax(hi, column, out=hi)
    return lo, hi


# ------------------------------------------------------------- the pairs
def _unique_face_pairs(pattern: CreasePattern, frame, ta, tb) -> np.ndarray:
    n = pattern.n_faces
    fa, fb = pattern.triangle_face[ta], pattern.triangle_face[tb]
    keys = np.unique((frame * n + fa) * n + fb)
    return np.stack([keys // (n * n), keys // n % n, keys % n], axis=1).astype(np.int64)


def _depths(pattern: CreasePattern, corners: np.ndarray, offending: np.ndarray) -> np.ndarray:
    frame, fa, fb = offending.T
    t = _tables(pattern)
    flat, per_frame = corners.reshape(-1, 3), corners.shape[1]
    ring_a, ring_b = (np.take(flat, frame[:, None] * per_frame + np.take(t.face_corners, f, axis=0), axis=0)
                      for f in (fa, fb))  # (M, S, 3)
    plane_a, plane_b = _plane(ring_a, t.real_slot[fa]), _plane(ring_b, t.real_slot[fb])
    return np.minimum(_reach_through(ring_a, plane_b), _reach_through(ring_b, plane_a))


def _plane(ring: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each face's plane (unit normal, centre) from its padded corners (M, S, 3), real slots `weight`.

    Slot by slot (S is a face's size, a handful): numpy reduces a short middle axis slowly."""
    slots = [ring[:, k] for k in range(ring.shape[1])]
    rel = [slot - slots[0] for slot in slots]  # about a corner, so a far-off fold loses no digits
    normal = sum(np.cross(a, b) for a, b in zip(rel, rel[1:] + rel[:1]))  # Newell: robust for any polygon
    norm = np.linalg.norm(normal, axis=1, keepdims=True)
    normal /= np.where(norm > 0, norm, 1.0)
    weights = [w[:, None] for w in weight.T.astype(float)]
    centre = sum(slot * w for slot, w in zip(slots, weights)) / sum(weights)
    return normal, centre


def _reach_through(pts: np.ndarray, plane: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """d_face: how far a face (its corners pts) reaches through the other's plane on its shallower side."""
    normal, centre = plane
    s = np.einsum("msj,mj->sm", pts - centre[:, None], normal)  # (S, M): slot by slot below
    above, below = np.maximum(s[0], 0), np.maximum(-s[0], 0)
    for side in s[1:]:
        np.maximum(above, side, out=above)
        np.maximum(below, -side, out=below)
    return np.minimum(above, below)
