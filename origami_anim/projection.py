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
product, so the result is always a proper rotation.
"""
from __future__ import annotations

import numpy as np

from .gaps import face_sums, vertex_means
from .pattern import CreasePattern
from .poses import Poses, matrix_to_quat, quat_conjugate, quat_from_rotvec, quat_multiply, quat_to_matrix

REGULARISATION = 1e-12
"""Share of the current rotation added to A, so a face whose targets are collinear keeps its turn."""


class ProjectionState:
    def __init__(self, pattern: CreasePattern, poses: Poses):
        self.pattern = pattern
        self.mat = quat_to_matrix(poses.rot)  # rotation matrices: each fit makes them anew
        self.pos = poses.pos.copy()
        counts = np.bincount(pattern.face_of_corner, minlength=pattern.n_faces)
        self._p_bar = np.stack([np.bincount(pattern.face_of_corner, pattern.corner_local[:, k], minlength=pattern.n_faces)
                                for k in (0, 1)], axis=1) / counts[:, None]
        self._p = pattern.corner_local[:, :2] - self._p_bar[pattern.face_of_corner]  # (C, 2)
        self._counts = counts
        self._scale = pattern.sheet_size ** 2

    def poses(self) -> Poses:
        return Poses(matrix_to_quat(self.mat), self.pos)

    def corners(self) -> np.ndarray:
        f = self.pattern.face_of_corner
        return self.pos[:, f] + np.einsum("ncij,cj->nci", self.mat[:, f], self.pattern.corner_local)


def projection_step(state: ProjectionState, relaxation: float = 1.0, active=None) -> None:
    """One iteration, in place, on all frames (or the `active` ones) at once."""
    pattern = state.pattern
    corners = state.corners()
    targets = vertex_means(pattern, corners)[:, pattern.vertex_of_corner]  # (N, C, 3)
    mat_fit, pos_fit = best_rigid_fit(state, targets)
    if relaxation != 1.0:
        mat_fit, pos_fit = _relax(state.mat, state.pos, mat_fit, pos_fit, relaxation)
    if active is None:
        state.mat, state.pos = mat_fit, pos_fit
    else:
        state.mat[active], state.pos[active] = mat_fit[active], pos_fit[active]


def best_rigid_fit(state: ProjectionState, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pattern = state.pattern
    f = pattern.face_of_corner
    q_bar = face_sums(pattern, targets) / state._counts[:, None]  # (N, F, 3)
    q = targets - q_bar[:, f]
    # A[:, :, :, k] = sum over the face's corners of q * p_k  -> (N, F, 3, 2)
    a = np.stack([face_sums(pattern, q * state._p[None, :, k, None]) for k in (0, 1)], axis=-1)
    a = a + REGULARISATION * state._scale * state.mat[..., :2]
    r12 = a @ _inverse_sqrt_2x2(np.swapaxes(a, -1, -2) @ a)
    r3 = np.cross(r12[..., 0], r12[..., 1])
    rot_m = np.concatenate([r12, r3[..., None]], axis=-1)
    # centroid = q_bar - R p_bar (local coordinates are centroid-relative)
    p_bar3 = np.zeros((pattern.n_faces, 3))
    p_bar3[:, :2] = state._p_bar
    pos = q_bar - np.einsum("nfij,fj->nfi", rot_m, p_bar3)
    return rot_m, pos


def _inverse_sqrt_2x2(m: np.ndarray) -> np.ndarray:
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    s = np.sqrt(np.maximum(det, 0.0))
    t = np.sqrt(m[..., 0, 0] + m[..., 1, 1] + 2.0 * s)
    root = (m + s[..., None, None] * np.eye(2)) / t[..., None, None]
    # inverse of the 2 x 2 root
    d = root[..., 0, 0] * root[..., 1, 1] - root[..., 0, 1] * root[..., 1, 0]
    inv = np.empty_like(root)
    inv[..., 0, 0] = root[..., 1, 1]
    inv[..., 1, 1] = root[..., 0, 0]
    inv[..., 0, 1] = -root[..., 0, 1]
    inv[..., 1, 0] = -root[..., 1, 0]
    return inv / d[..., None, None]


def _relax(mat0, pos0, mat1, pos1, omega: float):
    """Move `omega` of the way from (mat0, pos0) to the fit: omega > 1 over-relaxes."""
    rot0 = matrix_to_quat(mat0)
    d = quat_multiply(matrix_to_quat(mat1), quat_conjugate(rot0))
    d = np.where(d[..., 3:] < 0, -d, d)
    v, w = d[..., :3], d[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    scale = np.where(s > 1e-15, angle / np.where(s > 1e-15, s, 1.0), 2.0)
    step = quat_from_rotvec(omega * v * scale[..., None])
    return quat_to_matrix(quat_multiply(step, rot0)), pos0 + omega * (pos1 - pos0)
