"""Geometry checks of a crease pattern: what `validate` reports about the sheet itself.

`pattern_problems(pattern)` returns (field, message) pairs, `field` as `faces[k]`, `vertices[k]`
or `faces`, which the loaders map back to the lines of the file. Every test works on whole arrays
(all corners, all faces, all candidate pairs at once). Tolerances are relative to the sheet's size
(the diagonal of its bounding box), so a 1e-3 and a 1e3 sheet give the same answers.
A face gets one message, the most basic thing wrong with it: crossing itself, zero area,
clockwise order, not convex. Overlaps are looked for only between faces without such a problem.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from origami_anim.model.pattern import CreasePattern

MAX_COORDINATE = 1e9  # sheet coordinates beyond this lose the precision the checks rely on
MIN_SHEET_SIZE = 1e-6  # a smaller sheet (its bounding box's diagonal) underflows the solvers' products
MAX_OFFSET = 1e6  # sheet sizes a vertex may lie from the origin: beyond, rounding opens the creases
MAX_PER_KIND = 10  # problems of one kind listed before the rest is summed up in one line
COINCIDENT = 1e-9  # vertices closer than this times the sheet size are the same point
ZERO_AREA = 1e-13  # face area below this times the sheet size squared is zero
TURN = 1e-9  # sine of the smallest turn at a corner that counts as turning inward
OVERLAP = 1e-9  # interiors overlapping deeper than this times the sheet size intersect


def pattern_problems(pattern: CreasePattern) -> list[tuple[str, str]]:
    scale = pattern.sheet_size if np.isfinite(pattern.sheet_size) and pattern.sheet_size > 0 else 1.0
    problems: list[tuple[str, str]] = _scale_problems(pattern)
    if problems:
        return problems  # the tolerances below are relative to a size that cannot be computed with
    problems += _vertex_problems(pattern, scale)
    bad_faces, face_problems = _face_problems(pattern, scale)
    problems += face_problems
    problems += _edge_problems(pattern)
    problems += _overlap_problems(pattern, scale, ~bad_faces)
    problems += _component_problems(pattern)
    return problems


def _listed(items, describe, what: str) -> list[tuple[str, str]]:
    """Problems for the first few items (describe(item) -> (field, message)), then one line for the rest."""
    out = [describe(item) for item in items[:MAX_PER_KIND]]
    if len(items) > MAX_PER_KIND:
        out.append((out[-1][0], f"... and {len(items) - MAX_PER_KIND} more {what} like these"))
    return out


def _point(p) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in p) + ")"


# ------------------------------------------------------------------ scale
def _scale_problems(pattern: CreasePattern) -> list[tuple[str, str]]:
    """The sheet's size, and how far it lies from the origin, in the range that can be computed."""
    size = float(pattern.sheet_size)
    if not size >= MIN_SHEET_SIZE:
        return [("vertices", f"the sheet is {size:.3g} across (its bounding box's diagonal), smaller than "
                 f"{MIN_SHEET_SIZE:g}; results are equal up to scale, so give the pattern in larger units "
                 "(a unit square is 1 x 1)")]
    far = float(np.abs(pattern.vertices).max())
    if far > MAX_OFFSET * size:
        k = int(np.flatnonzero((np.abs(pattern.vertices) == far).any(axis=1))[0])
        return [(f"vertices[{k}]", f"vertex {k} lies {far / size:.3g} sheet sizes from the origin (the sheet is "
                 f"{size:.3g} across); at most {MAX_OFFSET:g} can be computed without rounding opening the "
                 "creases: move the sheet near the origin")]
    return []


# ------------------------------------------------------------------ vertices
def _vertex_problems(pattern: CreasePattern, scale: float) -> list[tuple[str, str]]:
    used = np.flatnonzero(pattern.copy_count > 0)
    pairs = cKDTree(pattern.vertices[used]).query_pairs(COINCIDENT * scale, output_type="ndarray")
    if not len(pairs):
        return []
    pairs = np.sort(used[pairs], axis=1)
    pairs = pairs[np.lexsort((pairs[:, 0], pairs[:, 1]))]
    return _listed(pairs, lambda p: (f"vertices[{p[1]}]", f"vertex {p[1]} coincides with vertex {p[0]} at "
                                     f"{_point(pattern.vertices[p[0]])}; faces that meet there must share one "
                                     "vertex index, not two copies of the point"), "coincident vertices")


# --------------------------------------------------------------------- faces
def _corner_turns(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """Signed turning angle at every corner and the sine of it (edge lengths normalised out)."""
    nxt, prev = pattern.next_corner, pattern.previous_corner
    p = pattern.corner_xy
    a = p - p[prev]
    b = p[nxt] - p
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.einsum("ij,ij->i", a, b)
    lengths = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        sine = np.where(lengths > 0, cross / lengths, 0.0)
    return np.arctan2(cross, dot), sine


def _face_problems(pattern: CreasePattern, scale: float) -> tuple[np.ndarray, list[tuple[str, str]]]:
    """Per-face shape problems, and which faces have one."""
    n, f = pattern.n_faces, pattern.face_of_corner
    turn, sine = _corner_turns(pattern)
    winding = np.rint(np.bincount(f, turn, minlength=n) / (2 * np.pi)).astype(int)
    area = pattern.signed_areas
    orientation = np.where(winding < 0, -1.0, 1.0)
    inward = (sine * orientation[f] < -TURN) | ((np.abs(sine) <= TURN) & (np.abs(turn) > np.pi / 2))
    on_a_line = np.bincount(f, np.abs(sine) > TURN, minlength=n) == 0
    zero = (np.abs(area) <= ZERO_AREA * scale**2) & on_a_line
    crossing = ~zero & (np.abs(winding) != 1)
    clockwise = ~crossing & ~zero & (area < 0)
    concave = ~crossing & ~zero & ~clockwise & (np.bincount(f, inward, minlength=n) > 0)
    first_inward = np.full(n, -1)
    corners = np.flatnonzero(inward)[::-1]  # last write wins: the first inward corner of each face
    first_inward[f[corners]] = pattern.vertex_of_corner[corners]
    bad = crossing | zero | clockwise | concave
    problems = _listed(np.flatnonzero(bad), lambda k: (
        f"faces[{k}]", _face_message(pattern, k, crossing, zero, clockwise, first_inward)), "faces")
    return bad, problems


def _face_message(pattern, k, crossing, zero, clockwise, first_inward) -> str:
    face = list(pattern.faces[k])
    if crossing[k]:
        return (f"face {face} crosses itself (its sides intersect); list its vertices in order around "
                "the face, counter-clockwise")
    if zero[k]:
        return f"face {face} has zero area (its corners lie on one line); remove it or move its vertices"
    if clockwise[k]:
        return (f"face {face} is listed clockwise (signed area {pattern.signed_areas[k]:.6g}); list its "
                f"vertices counter-clockwise, e.g. {face[::-1]}")
    return (f"face {face} is not convex (it turns inward at vertex {first_inward[k]}); faces must be convex "
            "polygons: split it into convex faces along a crease")


# --------------------------------------------------------------------- edges
def _edge_problems(pattern: CreasePattern) -> list[tuple[str, str]]:
    crowded = np.flatnonzero(pattern.edge_face_count > 2)

    def describe(e):
        faces = sorted(set(pattern.face_of_corner[pattern.edge_of_corner == e].tolist()))
        i, j = pattern.edges[e]
        return (f"faces[{faces[-1]}]", f"edge {i}-{j} is a side of {len(faces)} faces {faces}; an edge "
                "borders at most two faces of a crease pattern")
    return _listed(crowded, describe, "crowded edges")


# ------------------------------------------------------------------ overlaps
def _padded_polygons(pattern: CreasePattern) -> np.ndarray:
    """(F, m, 2) corners, shorter faces padded by repeating their last corner."""
    m = int(pattern.face_sizes.max())
    idx = np.minimum(np.arange(m)[None, :], pattern.face_sizes[:, None] - 1) + pattern.corner_offsets[:-1, None]
    return pattern.corner_xy[idx]


def candidate_pairs(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Pairs (i, j) of discs that may intersect, found from the larger disc of each pair.

    Two discs meet only if their centres are closer than r_i + r_j <= 2 max(r_i, r_j), so a ball
    query of radius 2 r around each disc finds every pair without an all-pairs search.
    """
    if len(centers) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    found = cKDTree(centers).query_ball_point(centers, 2 * radii, return_sorted=False)
    counts = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
    j = np.fromiter(itertools.chain.from_iterable(found), dtype=np.int64, count=int(counts.sum()))
    i = np.repeat(np.arange(len(centers)), counts)
    larger = (radii[j] < radii[i]) | ((radii[j] == radii[i]) & (j > i))
    i, j = i[larger], j[larger]
    near = np.linalg.norm(centers[i] - centers[j], axis=1) < radii[i] + radii[j]
    return np.stack([i[near], j[near]], axis=1)


def _overlap_problems(pattern: CreasePattern, scale: float, good: np.ndarray) -> list[tuple[str, str]]:
    faces = np.flatnonzero(good)
    if len(faces) < 2:
        return []
    polygons = _padded_polygons(pattern)[faces]
    centers = polygons.mean(axis=1)
    radii = np.linalg.norm(polygons - centers[:, None], axis=2).max(axis=1)
    pairs = candidate_pairs(centers, radii)
    lo, hi = polygons.min(axis=1), polygons.max(axis=1)
    boxes_overlap = (np.minimum(hi[pairs[:, 0]], hi[pairs[:, 1]]) - np.maximum(lo[pairs[:, 0]], lo[pairs[:, 1]]))
    pairs = pairs[(boxes_overlap > OVERLAP * scale).all(axis=1)]
    hits = [pairs[c:c + 20000][_interiors_intersect(polygons, pairs[c:c + 20000], OVERLAP * scale)]
            for c in range(0, len(pairs), 20000)]
    hits = faces[np.concatenate(hits)] if hits else np.zeros((0, 2), dtype=np.int64)
    hits = np.sort(hits, axis=1)
    hits = hits[np.lexsort((hits[:, 1], hits[:, 0]))]
    return _listed(hits, lambda h: (f"faces[{h[1]}]", f"face {h[1]} overlaps face {h[0]} (their interiors "
                                    "intersect in the pattern); the faces of a crease pattern tile the sheet "
                                    "without overlapping"), "overlapping faces")


def _interiors_intersect(polygons: np.ndarray, pairs: np.ndarray, tolerance: float) -> np.ndarray:
    """Separating-axis test for convex polygons: no edge normal of either separates them."""
    a, b = polygons[pairs[:, 0]], polygons[pairs[:, 1]]
    edges = np.concatenate([np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b], axis=1)  # (P, 2m, 2)
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    pa = np.einsum("pkd,pcd->pkc", normals, a)
    pb = np.einsum("pkd,pcd->pkc", normals, b)
    overlap = np.minimum(pa.max(-1), pb.max(-1)) - np.maximum(pa.min(-1), pb.min(-1))
    overlap = np.where(length[..., 0] > 0, overlap, np.inf)  # padding edges separate nothing
    return overlap.min(axis=1) > tolerance


# ---------------------------------------------------------------- components
def face_components(pattern: CreasePattern) -> np.ndarray:
    """Label of the connected piece of every face, joined across shared edges.

    Built from shared edges directly (not `face_adjacency`), so it also works on patterns with
    clockwise faces, where the left/right sides of a crease are not defined.
    """
    order = np.argsort(pattern.edge_of_corner, kind="stable")
    edges = pattern.edge_of_corner[order]
    same = edges[1:] == edges[:-1]
    a, b = pattern.face_of_corner[order][:-1][same], pattern.face_of_corner[order][1:][same]
    n = pattern.n_faces
    graph = sparse.csr_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    _, labels = sparse.csgraph.connected_components(graph, directed=False)
    return labels


def _component_problems(pattern: CreasePattern) -> list[tuple[str, str]]:
    labels = face_components(pattern)
    count = int(labels.max()) + 1
    if count == 1:
        return []
    pieces = []
    for c in range(min(count, 4)):
        members = np.flatnonzero(labels == c)
        listed = ", ".join(map(str, members[:6])) + (", ..." if len(members) > 6 else "")
        pieces.append(f"[{listed}]")
    more = f" and {count - 4} more" if count > 4 else ""
    return [("faces", f"the pattern falls apart into {count} pieces that no crease joins (faces "
             f"{' | '.join(pieces)}{more}); faces are joined by a crease where they share both vertex "
             "indices of a side, so use one vertex index where pieces meet")]
