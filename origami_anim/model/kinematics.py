"""Fold angles <-> face poses.

Sign convention (FOLD): a crease's fold angle is positive for a valley, negative for a mountain,
seen from the sheet's top side (+z of the flat sheet). Folding a crease by rho turns the face on
one side about the crease line by rho, lifting it toward the top side for a valley.

`forward` places faces from fold angles over a breadth-first spanning tree of faces, one tree
level per array step (all frames and all faces of a level at once). Creases outside the tree are
not used: where the angles do not close around an interior vertex, those creases open, and that
gap is what correction is for.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.rotations import axis_angle_one, compiled, multiply_one, rotate_one

_axis_angle, _multiply, _rotate = compiled(axis_angle_one), compiled(multiply_one), compiled(rotate_one)

FLAT_TOLERANCE = 1e-4
"""Radians from +-pi within which a measured fold counts as flat and `fold_sides` takes its side
from elsewhere: the one tolerance of measuring, solving and drawing. Rounding alone leaves a flat
fold within 1e-12 of pi, but a solver's not-quite-closed flat fold sits anywhere from 1e-9 to 1e-3
from it (the Petal fold's corrected frames), and the sign there is where its residual leans, not a
side: drawn from it, a layer flips for a frame. The tolerance is below the metrics'
FOLD_THROUGH_TOLERANCE (1.7e-4), so reading a fold this close to pi as flat hides no fold-through
the metrics count."""


def crease_axes(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction i -> j of every crease and its first point, in crease-pattern coords (K, 3)."""
    i, j = pattern.creases.T
    a = np.zeros((pattern.n_creases, 3))
    b = np.zeros((pattern.n_creases, 3))
    a[:, :2], b[:, :2] = pattern.vertices[i], pattern.vertices[j]
    d = b - a
    return d / np.linalg.norm(d, axis=1, keepdims=True), a


def forward(pattern: CreasePattern, angles: np.ndarray, root: int = 0, root_rot=None, root_pos=None) -> Poses:
    """Face poses from fold angles (N, K) in radians, root face at (root_rot, root_pos) (N, 4)/(N, 3).

    The root defaults to its flat crease-pattern place.
    """
    angles = np.ascontiguousarray(np.atleast_2d(np.asarray(angles, dtype=float)))
    n = angles.shape[0]
    flat = Poses.flat(pattern, n)
    rot, pos = flat.rot.copy(), flat.pos.copy()
    if root_rot is not None:
        rot[:, root] = root_rot
    if root_pos is not None:
        pos[:, root] = root_pos
    _forward_kernel(angles, rot, pos, *_tree_tables(pattern, root))
    return Poses(rot, pos)


def _tree_tables(pattern: CreasePattern, root: int):
    """What the compiled walk down the tree needs, per pattern and root (once)."""
    def build(pattern: CreasePattern):
        tree = pattern.spanning_tree(root)
        direction, point = crease_axes(pattern)
        children = np.ascontiguousarray(tree.order[1:])
        creases = tree.crease[children]
        # Turn the axis so the child lies on its left: then +rho lifts it toward the top side.
        side = np.where(pattern.crease_faces[creases, 0] == children, 1.0, -1.0)
        centroid = np.zeros((pattern.n_faces, 3))
        centroid[:, :2] = pattern.centroids
        return (children, np.ascontiguousarray(tree.parent[children]), np.ascontiguousarray(creases),
                np.ascontiguousarray(direction[creases] * side[:, None]), np.ascontiguousarray(point[creases]),
                centroid)

    return pattern.cached(("forward", root), build)


@njit(cache=True)
def _forward_kernel(angles, rot, pos, children, parents, creases, axes, points, centroid):
    """Place every face from its parent, parents first (breadth-first order), frame by frame:
    the child turns by its crease's angle about the crease line, then moves with the parent."""
    for n in range(angles.shape[0]):
        for t in range(len(children)):
            g, p = children[t], parents[t]
            fold = _axis_angle(axes[t], angles[n, creases[t]])
            # the child's centroid folded about the crease line, in the parent's frame
            v = _rotate(fold, centroid[g] - points[t]) + points[t] - centroid[p]
            pos[n, g] = pos[n, p] + _rotate(rot[n, p], v)
            rot[n, g] = _multiply(rot[n, p], fold)


def fold_angles(pattern: CreasePattern, poses: Poses, hint=None) -> np.ndarray:
    """Signed fold angle of every crease (N, K), radians in [-pi, pi].

    Measured from the left face's frame: rho = atan2(n_R . (n_L x e), n_R . n_L), with e the
    crease direction carried by the left face. A flat fold (|rho| ~ pi) has no side of its own
    in the geometry; `hint` (K,) or (N, K) of signs, e.g. from the assignment or the previous
    frame, decides it (see `fold_sides` where it gives none), so +-180 never comes from rounding.
    """
    m = poses.matrices()
    left, right = pattern.crease_faces.T
    direction, _ = crease_axes(pattern)
    n_left = m[:, left][..., 2]
    n_right = m[:, right][..., 2]
    e = np.einsum("nkij,kj->nki", m[:, left], direction)
    return _signed_angle(n_left, n_right, e, hint)


def face_normals(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """Unit normals of every face from its corners (Newell's method, exact for planar faces), (N, F, 3)."""
    out = np.empty((len(corners), pattern.n_faces, 3))
    _newell_normals(np.ascontiguousarray(corners, dtype=float), pattern.corner_offsets, out)
    return out


@njit(cache=True, error_model="numpy")  # a degenerate face or crease: NaN, as numpy gives
def _newell_normals(corners, offsets, out):
    """out[n, f] = the unit sum over face f's corners of corner x next corner (one pass, no temporaries)."""
    for n in range(corners.shape[0]):
        _frame_normals(corners, n, offsets, out[n])


@njit(cache=True, error_model="numpy")
def _frame_normals(corners, n, offsets, out):
    """Frame n's face normals into out (F, 3)."""
    for f in range(len(offsets) - 1):
        x = y = z = 0.0
        last = offsets[f + 1] - 1
        for c in range(offsets[f], last + 1):
            d = c + 1 if c < last else offsets[f]
            px, py, pz, qx, qy, qz = corners[n, c, 0], corners[n, c, 1], corners[n, c, 2], corners[n, d, 0], \
                corners[n, d, 1], corners[n, d, 2]
            x, y, z = x + (py * qz - pz * qy), y + (pz * qx - px * qz), z + (px * qy - py * qx)
        norm = np.sqrt(x * x + y * y + z * z)
        out[f, 0], out[f, 1], out[f, 2] = x / norm, y / norm, z / norm


def fold_angles_from_corners(pattern: CreasePattern, corners: np.ndarray, hint=None, normals=None) -> np.ndarray:
    """`fold_angles` measured on corner positions (N, C, 3): works for faces that bend too.
    `normals` (N, F, 3): the faces' normals, when the caller has them already."""
    return _flat_side(crease_angles(pattern, corners, normals), hint)


def crease_angles(pattern: CreasePattern, corners: np.ndarray, normals=None) -> np.ndarray:
    """Every crease's angle (N, K) in [-pi, pi] on corners (N, C, 3), frame by frame, before a flat
    fold is given its side: rho = atan2(n_R . (n_L x e), n_R . n_L), e the crease's unit direction
    on the left face's copies of its ends (one compiled pass over the creases)."""
    corners = np.ascontiguousarray(corners, dtype=float)
    out = np.empty((len(corners), pattern.n_creases))
    faces, ends = pattern.cached(("kinematics", "crease faces and ends"), _crease_faces_and_ends)
    if normals is None:  # each frame's normals made in one (F, 3) array, not all frames' at once
        _crease_angles_of_corners(corners, pattern.corner_offsets, faces, ends, out)
    else:
        _crease_angles(corners, np.ascontiguousarray(normals, dtype=float), faces, ends, out)
    return out


def _crease_faces_and_ends(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """Each crease's two faces and its ends on the left face's corners, contiguous (made once)."""
    return np.ascontiguousarray(pattern.crease_faces), np.ascontiguousarray(pattern.crease_corners[:, 0])


@njit(cache=True, error_model="numpy")
def _crease_angles_of_corners(corners, offsets, faces, ends, out):
    normals = np.empty((len(offsets) - 1, 3))
    for n in range(corners.shape[0]):
        _frame_normals(corners, n, offsets, normals)
        _frame_crease_angles(corners, n, normals, faces, ends, out)


@njit(cache=True, error_model="numpy")  # a degenerate face or crease: NaN, as numpy gives
def _crease_angles(corners, normals, faces, ends, out):
    for n in range(corners.shape[0]):
        _frame_crease_angles(corners, n, normals[n], faces, ends, out)


@njit(cache=True, error_model="numpy")
def _frame_crease_angles(corners, n, normals, faces, ends, out):
    """Frame n's crease angles into out[n], from its face normals (F, 3)."""
    for k in range(len(faces)):  # numbers, not row views: a view a crease costs numba's reference counting
        left, right = faces[k, 0], faces[k, 1]
        a0, a1, a2 = normals[left, 0], normals[left, 1], normals[left, 2]
        b0, b1, b2 = normals[right, 0], normals[right, 1], normals[right, 2]
        i, j = ends[k, 0], ends[k, 1]
        ex, ey, ez = corners[n, j, 0] - corners[n, i, 0], corners[n, j, 1] - corners[n, i, 1], \
            corners[n, j, 2] - corners[n, i, 2]
        length = np.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex / length, ey / length, ez / length
        sin = b0 * (a1 * ez - a2 * ey) + b1 * (a2 * ex - a0 * ez) + b2 * (a0 * ey - a1 * ex)
        out[n, k] = np.arctan2(sin, b0 * a0 + b1 * a1 + b2 * a2)


def _signed_angle(n_left: np.ndarray, n_right: np.ndarray, e: np.ndarray, hint) -> np.ndarray:
    """rho = atan2(n_R . (n_L x e), n_R . n_L) per crease, (N, K), a flat fold's side from `hint`."""
    return _flat_side(_unsided_angle(n_left, n_right, e), hint)


def _unsided_angle(n_left: np.ndarray, n_right: np.ndarray, e: np.ndarray) -> np.ndarray:
    sin = np.einsum("nki,nki->nk", n_right, np.cross(n_left, e))
    cos = np.einsum("nki,nki->nk", n_right, n_left)
    return np.arctan2(sin, cos)


def sided_angles(rho: np.ndarray, hint) -> np.ndarray:
    """rho (`crease_angles`) with every flat fold on the side `fold_sides` gives it."""
    return fold_sides(rho, hint) * np.abs(rho)


_flat_side = sided_angles


def fold_sides(angles: np.ndarray, hint=None, tolerance: float = FLAT_TOLERANCE) -> np.ndarray:
    """The side of every fold, +1 valley-wise, -1 mountain-wise, of angles (N, K) in [-pi, pi].

    A fold further than `tolerance` from +-pi has its angle's sign. A flat one has no side of its
    own in the geometry (rounding would give one, and differently for a fold and a moved copy of
    it), so it takes, in turn: the sign of `hint` (K,) or (N, K) where it gives one (e.g. the
    assignment, or the previous frame); the side the crease had on the nearest frame before it,
    else after it, that had one; else valley.
    """
    angles = np.asarray(angles, dtype=float)
    decisive = np.pi - np.abs(angles) >= tolerance
    sides = np.where(decisive, np.where(angles < 0, -1.0, 1.0), 0.0)
    if hint is not None:
        sides = np.where(decisive, sides, np.broadcast_to(np.sign(np.asarray(hint, dtype=float)), angles.shape))
    if sides.ndim == 2 and len(sides) > 1:
        sides = _fill_from_nearest(sides, sides != 0)
    return np.where(sides == 0, 1.0, sides)


def _fill_from_nearest(values: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Replace unknown entries (N, K) by the last known one before them in time, else the next after."""
    out, known = values.copy(), known.copy()
    n, cols = len(values), np.arange(values.shape[1])
    for t in (np.arange(n), np.arange(n)[::-1]):
        v, k = out[t], known[t]
        last = np.maximum.accumulate(np.where(k, np.arange(n)[:, None], -1), axis=0)
        out[t] = np.where(last >= 0, v[np.maximum(last, 0), cols], v)
        known[t] = last >= 0
    return out


def assignment_signs(pattern: CreasePattern) -> np.ndarray:
    """+1 for valley, -1 for mountain, 0 otherwise, per crease."""
    table = {"V": 1.0, "M": -1.0}
    return np.array([table.get(a, 0.0) for a in pattern.crease_assignment])
