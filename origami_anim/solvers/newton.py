"""The Newton solver for the spring-hinge model: exact closure at scale, in face coordinates.

Same energy as the projection and kinematic solvers: E = sum over corners |r_c - x_v|^2, with
every face a rigid pose (rotation, centroid) and x_v the mean of vertex v's copies. Levenberg-
Marquardt (Gauss-Newton with damping) over the poses of all faces and the vertex positions at
once: a corner's residual r_c - x_v depends on one face and one vertex, so the faces' 6 x 6 blocks
are eliminated face by face (a batched 6 x 6 inverse) and what is left is one sparse symmetric
system in the vertex positions, 3 unknowns a vertex, coupled only within a face. Its pattern is
the pattern's, so its symbolic Cholesky factorisation is made once per pattern (and number of
frames solved together) and reused by every iteration and frame; only the values are recomputed
(vectorised, a fixed scatter into the factor's CSC layout).

Guarantees, as the kinematic solver's: faces exactly rigid (unit quaternions, turned by exact
rotations), the root face where the frame has it (the gauge), and no crease folded through: each
crease's fold angle is followed continuously from the start (its flat folds on the side the run's
`sides` say) and kept within [-180, 180] degrees. A step that would carry a crease past 180 is
solved again with that crease held flat (its two faces' normals pulled antiparallel, a per-face
term, so the pattern and the factorisation stay), and if it still would, shortened until it does
not. Steps are kept only where they lower E (Levenberg-Marquardt: otherwise more damping).

The damping (relative to the diagonal) also fixes the null space of a mechanism: of the closed
states, the step goes to one near where it starts.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from origami_anim.errors import ConvergenceError
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses, quat_from_rotvec, quat_multiply, quat_normalize, quat_rotate
from origami_anim.model.rotations import cross

INITIAL_DAMPING = 1e-8
"""Levenberg-Marquardt damping to start from, relative to each unknown's diagonal entry."""
MIN_DAMPING = 1e-12
MAX_DAMPING = 1e8
HOLD_WEIGHT = 1.0
"""Weight of a held crease's antiparallel-normals term, relative to its faces' rotational stiffness."""
BACKTRACKS = 6
"""Halvings of a step that would still fold a crease through before the frame's step is refused."""
BACKENDS = ("cholmod", "cholespy", "splu")



def available_backends() -> tuple[str, ...]:
    """The sparse Cholesky backends importable here, best first (splu, scipy's, always)."""
    found = []
    try:
        import sksparse.cholmod  # noqa: F401
        found.append("cholmod")
    except ImportError:
        pass
    try:
        import cholespy  # noqa: F401
        found.append("cholespy")
    except ImportError:
        pass
    return tuple(found) + ("splu",)


def best_backend() -> str:
    return available_backends()[0]


# ------------------------------------------------------------------ the fixed sparsity pattern
class VertexSystem:
    """The vertex system's CSC layout for `frames` frames solved together (block-diagonal), and
    the scatter from each within-face corner pair's 3 x 3 block to the CSC data."""

    def __init__(self, pattern: CreasePattern, frames: int):
        self.size = 3 * pattern.n_vertices
        c, d = _face_corner_pairs_ordered(pattern)
        self.first, self.second = c, d
        vc, vd = pattern.vertex_of_corner[c], pattern.vertex_of_corner[d]
        k = np.arange(3)
        rows = (3 * vc[:, None, None] + k[None, :, None]) + 0 * k[None, None, :]  # (Q, 3, 3)
        cols = (3 * vd[:, None, None] + k[None, None, :]) + 0 * k[None, :, None]
        diag = np.arange(self.size)
        rows = np.concatenate([rows.ravel(), diag])
        cols = np.concatenate([cols.ravel(), diag])
        keys, inverse = np.unique(cols * self.size + rows, return_inverse=True)  # column-major: CSC order
        self.nnz = len(keys)
        self.block_slots, self.diag_slots = inverse[:-self.size], inverse[-self.size:]
        row_one = (keys % self.size).astype(np.int32)
        col_one = keys // self.size
        indptr_one = np.searchsorted(col_one, np.arange(self.size + 1)).astype(np.int32)
        self.frames = frames
        offsets = np.arange(frames)
        self.indices = (row_one[None] + (offsets * self.size)[:, None].astype(np.int32)).ravel()
        self.indptr = np.concatenate([(indptr_one[:-1][None] + (offsets * self.nnz)[:, None]).ravel(),
                                      [frames * self.nnz]]).astype(np.int32)
        table, real = pattern.padded_face_corners
        s = table.shape[1]
        self.real_pairs = real[:, :, None] & real[:, None, :]  # (F, S, S) in the order of first/second
        self.real_slots = np.flatnonzero(real.ravel())  # padded slots -> corners (faces are contiguous runs)
        self.slots = (np.concatenate([self.block_slots, self.diag_slots])[None]
                      + (offsets * self.nnz)[:, None]).ravel()

    def matrix(self, blocks: np.ndarray, diagonal: np.ndarray) -> sparse.csc_matrix:
        """The block-diagonal matrix of (N, Q, 3, 3) corner-pair blocks plus a (N, 3V) diagonal."""
        values = np.concatenate([blocks.reshape(self.frames, -1), diagonal], axis=1).ravel()
        data = np.bincount(self.slots, weights=values, minlength=self.frames * self.nnz)
        n = self.frames * self.size
        return sparse.csc_matrix((data, self.indices, self.indptr), shape=(n, n))


def _face_corner_pairs_ordered(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """Every ordered pair (c, d) of corners of one face, c == d included, (Q,) each."""
    table, real = pattern.padded_face_corners
    s = table.shape[1]
    c = np.broadcast_to(table[:, :, None], (len(table), s, s))
    d = np.broadcast_to(table[:, None, :], (len(table), s, s))
    keep = real[:, :, None] & real[:, None, :]
    return c[keep], d[keep]


def vertex_system(pattern: CreasePattern, frames: int) -> VertexSystem:
    return pattern.cached(("newton-system", frames), lambda p: VertexSystem(p, frames))


class Factorisation:
    """A sparse Cholesky of matrices of one fixed pattern: analysed once, refactored per solve."""

    def __init__(self, backend: str):
        if backend not in BACKENDS:
            raise ValueError(f"newton: backend {backend!r} is not one of {', '.join(BACKENDS)}")
        self.backend = backend
        self.owner = None  # the state whose matrix the numeric factor holds
        self._symbolic = None  # cholmod: the analysis, kept for every later matrix of the pattern
        self._solve = None

    def factorise(self, matrix: sparse.csc_matrix, owner) -> None:
        self.owner = owner
        if self.backend == "cholmod":
            self._solve = self._cholmod(matrix)
        elif self.backend == "cholespy":
            import cholespy

            solver = cholespy.CholeskySolverD(matrix.shape[0], matrix.indptr, matrix.indices, matrix.data,
                                              cholespy.MatrixType.CSC)

            def solve(rhs):
                out = np.zeros_like(rhs)
                solver.solve(np.ascontiguousarray(rhs), out)
                return out

            self._solve = solve
        else:
            from scipy.sparse.linalg import splu

            self._solve = splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options={"SymmetricMode": True}).solve

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._solve(rhs)

    def _cholmod(self, matrix):
        from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze

        if self._symbolic is None:  # the fill-reducing ordering and the factor's pattern, once
            self._symbolic = analyze(matrix, mode="supernodal", ordering_method="nesdis")
        try:
            self._symbolic.cholesky_inplace(matrix)
        except CholmodNotPositiveDefiniteError as error:
            raise ConvergenceError(f"newton: the damped system is not positive definite ({error})") from error
        return self._symbolic


def factorisation(pattern: CreasePattern, frames: int, backend: str) -> Factorisation:
    return pattern.cached(("newton-factor", frames, backend), lambda p: Factorisation(backend))


# ------------------------------------------------------------------ state
class NewtonState:
    """Face poses of N frames, each crease's continuous fold angle, per-frame damping."""

    def __init__(self, pattern: CreasePattern, poses: Poses, root: int = 0, sides=None, backend: str | None = None):
        self.pattern = pattern
        self.root = root
        self.rot = quat_normalize(poses.rot.copy())
        self.pos = poses.pos.copy()
        n = len(self.rot)
        hint = kinematics.assignment_signs(pattern) if sides is None else np.sign(sides)
        self.angles = kinematics.fold_angles(pattern, Poses(self.rot, self.pos), hint)  # (N, K) within [-pi, pi]
        self.damping = np.full(n, INITIAL_DAMPING)
        self.backend = backend or best_backend()
        self.system = vertex_system(pattern, n)
        self.factor = factorisation(pattern, n, self.backend)
        self.linear = None  # the last factorised system
        self.held_count = 0  # crease-frames held flat so far
        self.shortened = 0  # steps shortened so no crease folds through
        self._corners = None

    def poses(self) -> Poses:
        return Poses(self.rot.copy(), self.pos.copy())

    def corners(self) -> np.ndarray:
        if self._corners is None:
            self._corners = corners_of(self.pattern, self.rot, self.pos)
        return self._corners


def corners_of(pattern, rot, pos) -> np.ndarray:
    f = pattern.face_of_corner
    return pos[:, f] + quat_rotate(rot[:, f], pattern.corner_local)


def residuals(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """r_c - x_v for every corner, x_v its vertex's mean (the best vertex for these poses), (N, C, 3)."""
    from origami_anim.metrics.gaps import to_vertex_mean

    return -to_vertex_mean(pattern, corners)


def energy(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    r = residuals(pattern, corners)
    return np.einsum("nci,nci->n", r, r)


# ------------------------------------------------------------------ one step
class Linearisation:
    """One factorised system: each face's inverse block K_f (N, F, 6, 6), the padded corner maps
    B_c = [I, -[a_c]x] (N, F, 3S, 6) it was made with, and the vertex system's factor."""

    def __init__(self, inverse, corner_maps, owner):
        self.inverse, self.corner_maps, self.owner = inverse, corner_maps, owner
        self.projected = corner_maps @ inverse  # P = B K, (N, F, 3S, 6)


def newton_step(state: NewtonState, active=None) -> None:
    """One Levenberg-Marquardt step on all frames (or the `active` ones), in place.

    Every step factorises its system anew (values only: the symbolic analysis is the pattern's).
    Reusing a factor for the next step (a chord step) was tried: a mechanism's near-null directions
    turn with the step, and the stale factor's tiny damping there makes the chord step useless."""
    pattern = state.pattern
    corners = state.corners()
    arms = corners - state.pos[:, pattern.face_of_corner]  # (N, C, 3): R_f l_c
    rho = residuals(pattern, corners)
    before = np.einsum("nci,nci->n", rho, rho)
    grad = _face_gradient(pattern, arms, rho)
    _linearise(state, arms, np.zeros(state.angles.shape, dtype=bool))
    delta = _step(state, grad)
    trial = _trial(state, delta)
    crossed = _crossed(state, trial)
    if crossed.any():  # solve again with those creases held flat
        state.held_count += int(crossed.sum())
        _linearise(state, arms, crossed, grad)
        delta = _step(state, grad)
        trial = _trial(state, delta)
    delta, trial = _shorten(state, delta, trial)
    rot, pos, angles, corners_after = trial
    after = energy(pattern, corners_after)
    keep = (after <= before) & np.isfinite(after)
    keep &= ~_crossed(state, trial).any(axis=1)
    if active is not None:
        keep &= active
    state.rot = np.where(keep[:, None, None], rot, state.rot)
    state.pos = np.where(keep[:, None, None], pos, state.pos)
    state.angles = np.where(keep[:, None], angles, state.angles)
    state._corners = np.where(keep[:, None, None], corners_after, corners)
    grow = ~keep if active is None else (~keep & active)
    state.damping = np.clip(np.where(keep, state.damping / 10.0, np.where(grow, state.damping * 10.0, state.damping)),
                            MIN_DAMPING, MAX_DAMPING)


def _linearise(state: NewtonState, arms: np.ndarray, held: np.ndarray, grad=None) -> None:
    """Assemble and factorise the damped vertex system at these arms (faces eliminated)."""
    pattern = state.pattern
    hess = _face_hessian(pattern, arms)
    if held.any():
        _add_holds(state, held, hess, grad)
    lam = state.damping[:, None, None]
    diag = np.diagonal(hess, axis1=2, axis2=3)
    floor = 1e-12 * (1.0 + diag.max(axis=2, keepdims=True))
    hess = hess + (lam * diag + floor)[..., None] * np.eye(6)
    inverse = np.linalg.inv(hess)
    inverse[:, state.root] = 0.0  # the gauge: the root face does not move
    maps = _corner_maps(pattern, arms)
    linear = Linearisation(inverse, maps, state)
    # S = diag(copies (1 + lambda)) - sum over faces of B_c K_f B_d^T for corners c, d of one face
    within = linear.projected @ np.swapaxes(maps, -1, -2)  # (N, F, 3S, 3S)
    n, f, s3 = within.shape[:3]
    s = s3 // 3
    blocks = -within.reshape(n, f, s, 3, s, 3).transpose(0, 1, 2, 4, 3, 5)[:, state.system.real_pairs]
    copies = pattern.copy_count.astype(float)
    diagonal = np.repeat(copies, 3)[None] * (1.0 + state.damping[:, None])
    state.factor.factorise(state.system.matrix(blocks, diagonal), owner=state)
    state.linear = linear


def _step(state: NewtonState, grad: np.ndarray) -> np.ndarray:
    """The step of every face (N, F, 6) [translation, rotation] of the factorised system for `grad`."""
    pattern = state.pattern
    linear = state.linear
    n = len(grad)
    table, _ = pattern.padded_face_corners
    # rhs_v = -sum over copies c of v of B_c K_f g_f
    pg = (linear.projected @ grad[..., None])[..., 0].reshape(n, pattern.n_faces, -1, 3)
    rhs = -_padded_vertex_sums(state, pg)
    dx = state.factor.solve(rhs.reshape(-1)).reshape(n, -1, 3)
    # delta_f = K_f (-g_f + sum_d B_d^T dx_v(d))
    dx_corners = dx[:, pattern.vertex_of_corner[table]].reshape(n, pattern.n_faces, -1)
    push = (np.swapaxes(linear.corner_maps, -1, -2) @ dx_corners[..., None])[..., 0]
    return (linear.inverse @ (push - grad)[..., None])[..., 0]


def _corner_maps(pattern, arms) -> np.ndarray:
    """B_c = [I, -[a_c]x] of every face's corners, padded slots zero, (N, F, 3S, 6)."""
    table, real = pattern.padded_face_corners
    a = arms[:, table] * real[None, :, :, None]  # (N, F, S, 3)
    n, f, s = a.shape[:3]
    maps = np.zeros((n, f, s, 3, 6))
    maps[..., :3] = np.eye(3) * real[None, :, :, None, None]
    maps[..., 3:] = -_skew(a)
    return maps.reshape(n, f, 3 * s, 6)


def _padded_vertex_sums(state, per_slot) -> np.ndarray:
    """Sum (N, F, S, 3) per padded corner slot over each vertex's real copies -> (N, V, 3)."""
    system = state.system
    n = per_slot.shape[0]
    flat = per_slot.reshape(n, -1, 3)[:, system.real_slots]
    return apply_sparse_vertices(state.pattern, flat)


def apply_sparse_vertices(pattern, per_corner):
    from origami_anim.metrics.gaps import apply_sparse

    return apply_sparse(pattern.corner_to_vertex, per_corner)


def _face_gradient(pattern, arms, rho) -> np.ndarray:
    """g_f = sum_c B_c^T rho_c = [sum rho_c, sum a_c x rho_c], (N, F, 6)."""
    return np.concatenate([_face_sums(pattern, rho), _face_sums(pattern, cross(arms, rho))], axis=-1)


def _face_hessian(pattern, arms) -> np.ndarray:
    """H_f = sum_c B_c^T B_c, (N, F, 6, 6)."""
    return _face_blocks(pattern, arms, None)[0]


def _face_blocks(pattern, arms, rho):
    """Per face H_f = sum_c B_c^T B_c (N, F, 6, 6) and g_f = sum_c B_c^T rho_c (N, F, 6)."""
    n, f = arms.shape[0], pattern.n_faces
    count = pattern.face_sizes.astype(float)
    sum_arm = _face_sums(pattern, arms)
    outer = _face_sums(pattern, (arms[..., :, None] * arms[..., None, :]).reshape(n, -1, 9)).reshape(n, f, 3, 3)
    sq = np.trace(outer, axis1=2, axis2=3)
    hess = np.zeros((n, f, 6, 6))
    hess[:, :, :3, :3] = count[None, :, None, None] * np.eye(3)
    skew = _skew(sum_arm)
    hess[:, :, :3, 3:] = -skew
    hess[:, :, 3:, :3] = skew
    hess[:, :, 3:, 3:] = sq[..., None, None] * np.eye(3) - outer
    return hess, None if rho is None else _face_gradient(pattern, arms, rho)


def _add_holds(state: NewtonState, held, hess, grad) -> None:
    """Held creases: each of the two faces' normals pulled toward minus the other's (flat), a term
    on each face alone: w (n_f + n_other), d n_f = omega_f x n_f."""
    if not held.any():
        return
    pattern = state.pattern
    frame, crease = np.nonzero(held)
    left, right = pattern.crease_faces[crease].T
    normals = quat_rotate(state.rot, np.array([0.0, 0.0, 1.0]))  # (N, F, 3)
    rot_scale = np.trace(hess[:, :, 3:, 3:], axis1=2, axis2=3) / 3.0  # (N, F)
    for face, other in ((left, right), (right, left)):
        nf, no = normals[frame, face], normals[frame, other]
        w2 = HOLD_WEIGHT * rot_scale[frame, face]
        block = w2[:, None, None] * (np.eye(3) - nf[:, :, None] * nf[:, None, :])
        np.add.at(hess, (frame, face, slice(3, 6), slice(3, 6)), block)
        if grad is not None:
            np.add.at(grad, (frame, face, slice(3, 6)), w2[:, None] * cross(nf, no))


def _trial(state: NewtonState, delta: np.ndarray, scale=None):
    """Poses, continuous fold angles and corners after `delta` (times `scale` (N,) per frame)."""
    if scale is not None:
        delta = delta * scale[:, None, None]
    rot = quat_normalize(quat_multiply(quat_from_rotvec(delta[..., 3:]), state.rot))
    pos = state.pos + delta[..., :3]
    raw = _raw_fold_angles(state.pattern, rot)
    angles = state.angles + _wrap(raw - state.angles)
    return rot, pos, angles, corners_of(state.pattern, rot, pos)


def _crossed(state: NewtonState, trial) -> np.ndarray:
    """(N, K) creases the trial carries past +-180 degrees."""
    return np.abs(trial[2]) > np.pi


def _shorten(state: NewtonState, delta, trial):
    """Frames whose step still folds a crease through: the step shortened until none does."""
    scale = np.ones(len(delta))
    for _ in range(BACKTRACKS):
        bad = _crossed(state, trial).any(axis=1)
        if not bad.any():
            break
        state.shortened += int(bad.sum())
        scale = np.where(bad, scale * 0.5, scale)
        trial = _trial(state, delta, scale)
    return delta * scale[:, None, None], trial


def _raw_fold_angles(pattern: CreasePattern, rot: np.ndarray) -> np.ndarray:
    """atan2 fold angles (N, K) of the faces' rotations, no flat-side rule (the continuity does that)."""
    left, right = pattern.crease_faces.T
    direction, _ = kinematics.crease_axes(pattern)
    z = np.array([0.0, 0.0, 1.0])
    n_left = quat_rotate(rot[:, left], z)
    n_right = quat_rotate(rot[:, right], z)
    e = quat_rotate(rot[:, left], direction)
    sin = np.einsum("nki,nki->nk", n_right, cross(n_left, e))
    cos = np.einsum("nki,nki->nk", n_right, n_left)
    return np.arctan2(sin, cos)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x for (..., 3) -> (..., 3, 3)."""
    out = np.zeros(v.shape + (3,))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def _skew_times(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    """[a]x @ m for a (..., 3) and m (..., 3, K): row i of the product is a x (column of m)."""
    return np.swapaxes(cross(a[..., None, :], np.swapaxes(m, -1, -2)), -1, -2)


def _times_skew(m: np.ndarray, a: np.ndarray) -> np.ndarray:
    """m @ [a]x for m (..., K, 3) and a (..., 3): row r of the product is (row r of m) x a... as
    m [a]x = -(([a]x)^T m^T)^T = ( a x m_r ) per row with the sign of a cross product's order."""
    return cross(m, a[..., None, :])


def _face_sums(pattern, per_corner):
    from origami_anim.metrics.gaps import face_sums

    return face_sums(pattern, per_corner)


def _vertex_sums(pattern, per_corner):
    from origami_anim.metrics.gaps import apply_sparse

    return apply_sparse(pattern.corner_to_vertex, per_corner)


def worst_gaps(state: NewtonState) -> np.ndarray:
    return gap_stats(state.pattern, state.corners())[0]


def check_converged(state: NewtonState, tolerance: float, first_frame: int = 0) -> None:
    """Raise ConvergenceError naming the frames whose worst gap is still above `tolerance`."""
    gaps = worst_gaps(state)
    bad = ~(gaps <= tolerance)
    if bad.any():
        frames = (np.flatnonzero(bad) + first_frame).tolist()
        listed = ", ".join(map(str, frames[:5])) + (", ..." if len(frames) > 5 else "")
        raise ConvergenceError(
            f"correction (spring-hinge/newton): frame {listed} still has a gap of {float(gaps[bad].max()):.3g} "
            f"> tolerance {tolerance:g} after its iterations (damping reached {float(state.damping[bad].max()):.3g}); "
            "raise iterations (or iterations: {until: gap, max: n}), or use solver: projection")
