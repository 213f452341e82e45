"""The projection solver for the spring-hinge model: average the copies, refit every face.

Each iteration (1) sets every vertex's target to the mean of its copies and (2) gives every face
the rigid motion that best fits its corners to those targets (weighted Procrustes). Both steps
lower the gap energy E = sum |r_c - mean_v|^2, so E never rises; there is no step size and
nothing to blow up. Corners with no other copy (on the sheet's edge) keep their current place as
their target, which holds a face's free turn about its hinge where it was.

For a planar face the best rotation has a closed form: with local corners p (z = 0) the cross
covariance A = sum (q - q_bar)(p - p_bar)^T is 3 x 2, the best rotation's first two columns are
the polar factor A (A^T A)^(-1/2), and for a 2 x 2 SPD matrix M,
sqrt(M) = (M + sqrt(det M) I) / sqrt(tr M + 2 sqrt(det M)). The third column is their cross
product, so the result is always a proper rotation. Since p is centred, A = sum q p^T.

Speed: a face's pose is kept as three rows (centroid, first and second rotation column; local z
is 0, so the third column never moves a corner), `rows` (N, F, 3, 3), and one iteration is a
compiled loop (numba) over faces and their corners. Measured on one thread, CPU time per
iteration: 10,000 faces, one frame, ~0.63 ms compiled against ~1.25 ms for the best whole-array
numpy form (three sparse products per iteration) and ~6.2 ms for the first numpy version; the
16-face petal fold, one frame (the carried mode corrects frame by frame), ~3.5 us against ~39 us
and ~98 us. Numpy left no headroom under the 16 ms per frame budget for 10 iterations on 10,000
faces (12.5 ms of iterations alone).

The compiled loops' vertex means and gap energy are `metrics.gaps.vertex_means` and `gap_energy`
on this layout, and their rotation math is `model.rotations`' scalar forms; tests/test_rotations.py
holds each to its whole-array form.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.rotations import (
    compiled,
    first_columns_one,
    matrix_to_quat,
    quat_conjugate,
    quat_from_first_columns_one,
    quat_from_rotvec,
    quat_multiply,
    quat_to_matrix,
    rotvec_of,
)

_first_columns, _quat_from_first_columns = compiled(first_columns_one), compiled(quat_from_first_columns_one)

REGULARISATION = 1e-12
"""Share of the current rotation added to A, so a face whose targets are collinear keeps its turn."""


class ProjectionArrays:
    """What the iteration needs from a pattern, as flat arrays (built once, cached on the pattern)."""

    def __init__(self, pattern: CreasePattern):
        f = pattern.face_of_corner
        counts = pattern.face_sizes
        local = pattern.corner_local[:, :2]
        self.p_bar = np.stack([np.bincount(f, local[:, k], minlength=pattern.n_faces) for k in (0, 1)], axis=1) / counts[:, None]
        p = local - self.p_bar[f]  # corners about the mean of their face's corners
        self.offsets, self.vertex = np.ascontiguousarray(pattern.corner_offsets), np.ascontiguousarray(pattern.vertex_of_corner)
        self.lx, self.ly = local[:, 0].copy(), local[:, 1].copy()  # local corner coordinates
        self.inv_copies = 1.0 / np.maximum(pattern.copy_count, 1)
        self.kernel_args = (
            self.offsets, self.vertex, self.lx, self.ly, p[:, 0].copy(), p[:, 1].copy(),
            1.0 / counts, self.inv_copies, self.p_bar[:, 0].copy(), self.p_bar[:, 1].copy(),
        )
        self.eps = REGULARISATION * pattern.sheet_size ** 2

    @staticmethod
    def of(pattern: CreasePattern) -> "ProjectionArrays":
        return pattern.cached(("projection", "arrays"), ProjectionArrays)


class ProjectionState:
    """Face poses of N frames as rows (N, F, 3, 3): centroid, rotation column 1, column 2."""

    def __init__(self, pattern: CreasePattern, poses: Poses):
        self.pattern = pattern
        self.arrays = ProjectionArrays.of(pattern)
        self.rows = np.empty(poses.pos.shape[:2] + (3, 3))
        _rows_from_poses(np.ascontiguousarray(poses.rot), np.ascontiguousarray(poses.pos), self.rows)
        self.previous_rows = None  # the momentum step's last rows, and the energy of the current ones
        self.energy = None

    @property
    def n_frames(self) -> int:
        return self.rows.shape[0]

    @property
    def pos(self) -> np.ndarray:
        """Centroid positions (N, F, 3) (a copy: change poses through `set_poses`)."""
        return self.rows[:, :, 0].copy()

    @property
    def mat(self) -> np.ndarray:
        """Rotation matrices (N, F, 3, 3)."""
        return _matrices(self.rows)

    def set_poses(self, mat: np.ndarray, pos: np.ndarray, active=None) -> None:
        new = np.stack([pos, mat[..., 0], mat[..., 1]], axis=2)
        if active is None:
            self.rows = np.ascontiguousarray(new)
        else:
            self.rows[active] = new[active]

    def poses(self) -> Poses:
        rot = np.empty(self.rows.shape[:2] + (4,))
        _quats_from_rows(self.rows, rot)
        return Poses(rot, self.pos)

    def corners(self) -> np.ndarray:
        a = self.arrays
        r = self.rows[:, self.pattern.face_of_corner]
        return r[:, :, 0] + a.lx[:, None] * r[:, :, 1] + a.ly[:, None] * r[:, :, 2]


def projection_step(state: ProjectionState, relaxation: float = 1.0, active=None, momentum: float = 0.0) -> None:
    """One iteration, in place, on all frames (or the `active` ones) at once.

    With `momentum` b > 0 the fit starts from the extrapolated pose x + b (x - x_previous)
    (heavy-ball acceleration of the alternating projection); a frame whose energy that step
    would raise takes the plain step instead and drops its momentum, so E still never rises.
    """
    run = np.ones(state.n_frames, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
    if momentum:
        _accelerated_step(state, run, momentum)
    else:
        rows = _plain_step(state, state.rows, run)
        if relaxation != 1.0:
            mat, pos = _relax(state.mat, state.pos, _matrices(rows), rows[:, :, 0], relaxation)
            state.set_poses(mat, pos, run)
        else:
            state.rows = rows


def _plain_step(state: ProjectionState, rows: np.ndarray, run: np.ndarray) -> np.ndarray:
    a = state.arrays
    out = np.empty_like(rows)
    _step_kernel(np.ascontiguousarray(rows), out, run, state.pattern.n_vertices, a.eps, *a.kernel_args)
    return out


def _accelerated_step(state: ProjectionState, run: np.ndarray, momentum: float) -> None:
    current = state.rows
    previous = current if state.previous_rows is None else state.previous_rows
    energy = energies(state, current) if state.energy is None else state.energy
    ahead = _plain_step(state, current + momentum * (current - previous), run)
    ahead_energy = energies(state, ahead)
    worse = ahead_energy > energy
    if worse.any():  # restart those frames: the plain step, which cannot raise E
        plain = _plain_step(state, current, run & worse)
        ahead[worse] = plain[worse]
        ahead_energy[worse] = energies(state, plain[worse])
    still = (~run)[:, None, None, None]  # frames not iterated keep their pose and their momentum
    state.previous_rows = np.where(still, previous, np.where(worse[:, None, None, None], ahead, current))
    state.rows = np.where(still, current, ahead)
    state.energy = np.where(run, ahead_energy, energy)


def energies(state: ProjectionState, rows: np.ndarray) -> np.ndarray:
    """Gap energy E = sum |r_c - mean_v|^2 of every frame of `rows`, (N,)."""
    out = np.empty(rows.shape[0])
    a = state.arrays
    _energy_kernel(np.ascontiguousarray(rows), out, state.pattern.n_vertices, a.offsets, a.vertex, a.lx, a.ly, a.inv_copies)
    return out


# ------------------------------------------------------------------ compiled loops
# Corners are stored face by face (offsets[f]:offsets[f + 1]), so each face's rows are read once
# and its fit sums live in a 9-number scratch array: no per-corner or per-face arrays in between.
@njit(cache=True)
def _step_kernel(rows, out, active, n_vertices, eps, offsets, vertex, lx, ly, px, py, inv_count, inv_copies, pbx, pby):
    means = np.zeros((n_vertices, 3))
    acc = np.zeros(9)
    for n in range(rows.shape[0]):
        if not active[n]:
            out[n] = rows[n]
            continue
        _vertex_means(rows, n, means, offsets, vertex, lx, ly, inv_copies)  # every vertex's target
        for f in range(rows.shape[1]):
            acc[:] = 0.0
            for c in range(offsets[f], offsets[f + 1]):
                _accumulate(acc, means[vertex[c]], px[c], py[c])
            _fit_face(acc, inv_count[f], rows[n, f], out[n, f], eps, pbx[f], pby[f])


@njit(cache=True)
def _energy_kernel(rows, out, n_vertices, offsets, vertex, lx, ly, inv_copies):
    means = np.zeros((n_vertices, 3))
    for n in range(rows.shape[0]):
        _vertex_means(rows, n, means, offsets, vertex, lx, ly, inv_copies)
        e = 0.0
        for f in range(rows.shape[1]):
            for c in range(offsets[f], offsets[f + 1]):
                v = vertex[c]
                for k in range(3):
                    d = rows[n, f, 0, k] + lx[c] * rows[n, f, 1, k] + ly[c] * rows[n, f, 2, k] - means[v, k]
                    e += d * d
        out[n] = e


@njit(cache=True)
def _vertex_means(rows, n, means, offsets, vertex, lx, ly, inv_copies):
    """The mean of every vertex's copies on frame n of `rows`, into `means` (V, 3)."""
    means[:] = 0.0
    for f in range(rows.shape[1]):
        for c in range(offsets[f], offsets[f + 1]):
            v, s = vertex[c], inv_copies[vertex[c]]
            for k in range(3):
                means[v, k] += (rows[n, f, 0, k] + lx[c] * rows[n, f, 1, k] + ly[c] * rows[n, f, 2, k]) * s


@njit(cache=True)
def _accumulate(acc, target, px, py):
    """Add one corner's target to its face's sums: sum q (0:3), sum q p_x (3:6), sum q p_y (6:9)."""
    for k in range(3):
        acc[k] += target[k]
        acc[3 + k] += target[k] * px
        acc[6 + k] += target[k] * py


@njit(cache=True)
def _fit_face(acc, inv_count, current, out, eps, pbx, pby):
    """One face's best rigid fit (rows into `out`) from its sums; `eps` of its current columns
    regularises A. Scalar code: small temporary arrays would cost more than the arithmetic."""
    m00 = m01 = m11 = 0.0
    for k in range(3):
        a0 = acc[3 + k] + eps * current[1, k]
        a1 = acc[6 + k] + eps * current[2, k]
        m00 += a0 * a0
        m01 += a0 * a1
        m11 += a1 * a1
    # (A^T A)^(-1/2) = t (M + s I)^(-1) with s = sqrt(det M), t = sqrt(tr M + 2 s) (module docstring)
    s = np.sqrt(max(m00 * m11 - m01 * m01, 0.0))
    b00, b11 = m00 + s, m11 + s
    g = np.sqrt(m00 + m11 + 2.0 * s) / (b00 * b11 - m01 * m01)
    i00, i01, i11 = b11 * g, -m01 * g, b00 * g
    for k in range(3):
        a0 = acc[3 + k] + eps * current[1, k]
        a1 = acc[6 + k] + eps * current[2, k]
        u = a0 * i00 + a1 * i01
        w = a0 * i01 + a1 * i11
        out[1, k] = u
        out[2, k] = w
        out[0, k] = acc[k] * inv_count - u * pbx - w * pby  # centroid = q_bar - R p_bar


@njit(cache=True)
def _rows_from_poses(rot, pos, rows):
    """Rows (centroid, first and second rotation column) of scalar-last unit quaternions."""
    for n in range(rot.shape[0]):
        for f in range(rot.shape[1]):
            rows[n, f, 0] = pos[n, f]
            (rows[n, f, 1, 0], rows[n, f, 1, 1], rows[n, f, 1, 2],
             rows[n, f, 2, 0], rows[n, f, 2, 1], rows[n, f, 2, 2]) = _first_columns(
                rot[n, f, 0], rot[n, f, 1], rot[n, f, 2], rot[n, f, 3])


@njit(cache=True)
def _quats_from_rows(rows, out):
    """Scalar-last unit quaternions of the rotations whose first columns are rows 1 and 2."""
    for n in range(rows.shape[0]):
        for f in range(rows.shape[1]):
            out[n, f, 0], out[n, f, 1], out[n, f, 2], out[n, f, 3] = _quat_from_first_columns(
                rows[n, f, 1, 0], rows[n, f, 1, 1], rows[n, f, 1, 2], rows[n, f, 2, 0], rows[n, f, 2, 1], rows[n, f, 2, 2])


# --------------------------------------------------------------- whole-array helpers
def _matrices(rows: np.ndarray) -> np.ndarray:
    u, w = rows[:, :, 1], rows[:, :, 2]
    return np.stack([u, w, np.cross(u, w)], axis=-1)


def _relax(mat0, pos0, mat1, pos1, omega: float):
    """Move `omega` of the way from (mat0, pos0) to the fit: omega > 1 over-relaxes."""
    rot0 = matrix_to_quat(mat0)
    d = quat_multiply(matrix_to_quat(mat1), quat_conjugate(rot0))
    d = np.where(d[..., 3:] < 0, -d, d)  # the short way
    step = quat_from_rotvec(omega * rotvec_of(d))
    return quat_to_matrix(quat_multiply(step, rot0)), pos0 + omega * (pos1 - pos0)
