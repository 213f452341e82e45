"""The coupled global step with the faces' rotations in it (projection's `global_step: gauss-newton`).

The Laplacian step (`projection.LaplacianSystem`) solves the vertex targets m and the faces'
translations t with the rotations R held; what it leaves is a smooth field of small turns, which
the face-by-face fit closes slowly. Here every face may also turn by a small rotation w_f about its
own frame, R_f (I + [w_f]x): one Gauss-Newton step over (m, t, w) of E(R, t, m) + mu |m - g|^2_K,
E = sum_c |R_f p_c + t_f - m_v|^2. With p centred in its face the translations decouple from w
(sum_c p_c = 0) and are eliminated as in the Laplacian step; the normal equations are

    [ A    -B ] [m]   [b]     A = L + mu K and b: the Laplacian step's matrix and right-hand side,
    [ -B^T  H ] [w] = [0]     (B w)_v = sum over v's corners c of R_f (w_f x p_c),
                              H_f = sum_c [p_c]x^T [p_c]x (3 x 3, p_c in the face's rest frame).

A and H do not depend on the poses (A is factorised once per pattern, H inverted once per face);
only B does, through R_f. Eliminating w face by face leaves the Schur complement
S m = (A - B H^-1 B^T) m = b, which conjugate gradients solve, preconditioned by A's factorisation,
for `CG_ITERATIONS` iterations from the Laplacian step's targets m0 = A^-1 b (its residual is
b - S m0 = B H^-1 B^T m0): no factorisation per frame. The targets found replace m0, and the fit
turns the faces (to about R_f (I + [w_f]x), which it finds by itself from the targets).

The step is a linear model, so its fit may raise E where the Laplacian step's cannot: m0 is kept
beside it as the safe targets, and a frame whose energy rose takes the fit to m0 instead (the
projection kernel's energy guard), so E still never rises.
"""
from __future__ import annotations

import numpy as np
from numba import njit

CG_ITERATIONS = 2
"""Conjugate-gradient iterations per step: 2 leave 0.18-0.48 % of a perturbed gap after 10 steps at
1,024 and 10,000 faces (1: 0.48-0.84 %, 3: 0.10-0.27 %; `benchmarks/projection.py --cg-iterations
1 2 3 4`), for 3 solves with A's factor and 3 products with S per step (each more: +20-35 % time)."""

FAST = {"contract", "arcp", "nsz", "reassoc"}


class RotationSystem:
    """Gauss-Newton targets of a pattern from the Laplacian system's factor (`laplacian`, with its
    held faces: they do not turn, their w is 0) and every face's fixed 3 x 3 H^-1."""

    def __init__(self, pattern, laplacian):
        from origami_anim.solvers.projection import ProjectionArrays

        self.laplacian = laplacian
        a = ProjectionArrays.of(pattern).kernel_args
        self.offsets, self.vertex, self.px, self.py = a[0], a[1], a[4], a[5]
        face = pattern.face_of_corner
        sxx, syy, sxy = (np.bincount(face, w, minlength=pattern.n_faces)
                         for w in (self.px ** 2, self.py ** 2, self.px * self.py))
        h = np.zeros((pattern.n_faces, 3, 3))
        h[:, 0, 0], h[:, 1, 1], h[:, 2, 2] = syy, sxx, sxx + syy
        h[:, 0, 1] = h[:, 1, 0] = -sxy
        self.h_inv = np.linalg.inv(h)
        self.h_inv[laplacian.held] = 0.0
        matrix = laplacian.matrix
        self.indptr, self.indices, self.data = matrix.indptr, matrix.indices, matrix.data

    @staticmethod
    def of(pattern, laplacian) -> "RotationSystem":
        return pattern.cached(("projection", "rotations", tuple(np.flatnonzero(laplacian.held))),
                              lambda p: RotationSystem(p, laplacian))

    def solve_targets(self, arrays, x: np.ndarray, g: np.ndarray, rhs: np.ndarray, out: np.ndarray,
                      safe: np.ndarray) -> None:
        """out (V, 3, N): the Gauss-Newton targets of every frame; safe: the Laplacian step's."""
        lap = self.laplacian
        lap.solve_targets(arrays, x, g, rhs, safe)
        m = out
        m[:] = safe
        r = np.empty_like(m)
        self._rotation_part(x, m, r, 0.0, 1.0)  # b - S m0 = B H^-1 B^T m0 (A m0 = b)
        z = np.empty_like(m)
        lap.precondition(r, z)
        p = z.copy()
        q = np.empty_like(m)
        rz = _frame_dot(r, z)
        for k in range(CG_ITERATIONS):
            self._rotation_part(x, p, q, 1.0, -1.0)  # q = S p
            alpha = _ratio(rz, _frame_dot(p, q))
            m += alpha * p
            if k == CG_ITERATIONS - 1:
                break
            r -= alpha * q
            lap.precondition(r, z)
            rz, rz_previous = _frame_dot(r, z), rz
            p *= _ratio(rz, rz_previous)
            p += z
        if not lap.held.any():
            from origami_anim.solvers.projection import _keep_centre

            _keep_centre(out, g, lap.copies)

    def _rotation_part(self, x, m, out, a_share, b_share):
        """out = a_share A m + b_share B H^-1 B^T m, every frame."""
        _schur_product(x, m, out, a_share, b_share, self.indptr, self.indices, self.data, self.offsets, self.vertex,
                       self.px, self.py, self.h_inv)


def _frame_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per frame (last axis) the dot product over vertices and coordinates."""
    return np.einsum("vkn,vkn->n", a, b)


def _ratio(top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
    """top / bottom per frame, 0 where bottom is not positive (a closed frame: nothing to do)."""
    return np.divide(top, bottom, out=np.zeros_like(top), where=bottom > 1e-300)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _schur_product(x, m, out, a_share, b_share, indptr, indices, data, offsets, vertex, px, py, h_inv):
    """out (V, 3, N) = a_share A m + b_share B H^-1 B^T m (module docstring): A in CSR over vertices
    (the same for the three coordinates), then face by face y = B^T m = sum_c p_c x (R_f^T m_v),
    z = H_f^-1 y, and out_v += b_share R_f (z x p_c) at each corner."""
    n_frames = x.shape[2]
    kn = 3 * n_frames
    m2, out2 = m.reshape(m.shape[0], kn), out.reshape(out.shape[0], kn)
    for v in range(m.shape[0]):
        for i in range(kn):
            out2[v, i] = 0.0
        if a_share != 0.0:
            for j in range(indptr[v], indptr[v + 1]):
                w, col = a_share * data[j], indices[j]
                for i in range(kn):
                    out2[v, i] += w * m2[col, i]
    normal = np.empty((3, n_frames))
    y = np.empty((3, n_frames))
    for f in range(x.shape[0]):
        if h_inv[f, 2, 2] == 0.0:  # a held face does not turn
            continue
        for n in range(n_frames):
            normal[0, n] = x[f, 4, n] * x[f, 8, n] - x[f, 5, n] * x[f, 7, n]
            normal[1, n] = x[f, 5, n] * x[f, 6, n] - x[f, 3, n] * x[f, 8, n]
            normal[2, n] = x[f, 3, n] * x[f, 7, n] - x[f, 4, n] * x[f, 6, n]
            y[0, n] = y[1, n] = y[2, n] = 0.0
        for c in range(offsets[f], offsets[f + 1]):
            v, cx, cy = vertex[c], px[c], py[c]
            for n in range(n_frames):
                m0, m1, m2_ = m[v, 0, n], m[v, 1, n], m[v, 2, n]
                q0 = x[f, 3, n] * m0 + x[f, 4, n] * m1 + x[f, 5, n] * m2_
                q1 = x[f, 6, n] * m0 + x[f, 7, n] * m1 + x[f, 8, n] * m2_
                q2 = normal[0, n] * m0 + normal[1, n] * m1 + normal[2, n] * m2_
                y[0, n] += cy * q2
                y[1, n] -= cx * q2
                y[2, n] += cx * q1 - cy * q0
        for n in range(n_frames):
            z0 = b_share * (h_inv[f, 0, 0] * y[0, n] + h_inv[f, 0, 1] * y[1, n] + h_inv[f, 0, 2] * y[2, n])
            z1 = b_share * (h_inv[f, 1, 0] * y[0, n] + h_inv[f, 1, 1] * y[1, n] + h_inv[f, 1, 2] * y[2, n])
            z2 = b_share * (h_inv[f, 2, 0] * y[0, n] + h_inv[f, 2, 1] * y[1, n] + h_inv[f, 2, 2] * y[2, n])
            y[0, n], y[1, n], y[2, n] = z0, z1, z2
        for c in range(offsets[f], offsets[f + 1]):
            v, cx, cy = vertex[c], px[c], py[c]
            for n in range(n_frames):
                c0, c1, c2 = -y[2, n] * cy, y[2, n] * cx, y[0, n] * cy - y[1, n] * cx  # z x p, p = (cx, cy, 0)
                for k in range(3):
                    out[v, k, n] += x[f, 3 + k, n] * c0 + x[f, 6 + k, n] * c1 + normal[k, n] * c2
