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

Acceleration. The iteration is a fixed-point map on the vertex targets m: g = G(m), the means of
the faces fitted to m. Two accelerations mix the next target from past ones, and both keep the
guard: a frame whose accelerated step would raise E takes the plain step (m = g) instead and
drops its history, so E still never rises.
- Anderson acceleration (Peng et al. 2018, "Anderson acceleration for geometry optimization and
  physics simulation"), `anderson` = h > 0: m' = g - dG gamma, gamma the least-squares fit of the
  residual f = g - m by the last h residual differences dF (dG: the differences of g). It
  targets the slow, long-wavelength modes the plain projection leaves.
- heavy-ball momentum b (`anderson` = 0): m' = g + b (g - g_previous). The means are linear in
  the poses, so this is exactly the fit from the extrapolated poses x + b (x - x_previous).

Speed. A face's pose is kept as nine numbers (centroid, first and second rotation column; local
z is 0, so the third column never moves a corner), laid out `x` (F, 9, N) with the frames
innermost: the topology (corner -> vertex, local coordinates) is read once per corner for all
frames that share it, and the loops over frames vectorise. One iteration is three compiled
passes: the vertex pass (residuals, Anderson's dot products and mixing), the fit pass (gather
targets, fit every face) and the means pass, which also gives the new E (the energy test of the
guard costs no pass of its own: E = sum_c |r_c - m_v|^2 - sum_v k_v |g_v - m_v|^2, both terms of
the gap's size, so nothing cancels).
benchmarks/projection.py measures it against the machine's memory bandwidth and the previous
kernel.

The coupled global step (`global_step: laplacian`, a local-global / projective-dynamics form).
The vertex means move information one face per iteration, so long-wavelength errors close
slowly. E is also the minimum over the targets m and the faces' translations t of
E(R, t, m) = sum_c |R_f p_c + t_f - m_v|^2 (p centred in its face); with the rotations R held,
the best t_f is the mean of its corners' targets and the best m solves the Laplacian system
(L + mu K) m = sum_c R_f p_c + mu K g, L = sum_f S_f^T (I - 11^T / n_f) S_f over each face's
vertices, K the copy counts, g the current means (the small proximal weight mu fixes the
sheet's free translation and keeps a closed frame where it is). L is the same for every frame of
a pattern: it is factorised once (cholespy) and each iteration solves it for all frames' 3 N
right-hand sides. The targets so solved replace the means; the fit and the acceleration are
the same. E cannot rise on the plain step: the solve lowers E(R, t, m) from the current poses
and means (a feasible point), the fit lowers it again, and the new poses' own E is at most that.
`global_step: gauss-newton` (solvers/rotation_step.py) also solves the faces' small turns with the
targets, by conjugate gradients preconditioned with the same factor; its targets are a linear
model's, so every frame-step is guarded, the Laplacian targets (`safe`) its fallback.

The compiled loops' vertex means and gap energy are `metrics.gaps.vertex_means` and `gap_energy`
on this layout, and their rotation math is `model.rotations`' scalar forms; tests/test_rotations.py
holds each to its whole-array form.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.solvers.catalog import GLOBAL_STEPS
from origami_anim.model.rotations import (
    compiled,
    first_columns_one,
    matrix_to_quat,
    power_one,
    quat_conjugate,
    quat_from_first_columns_one,
    quat_from_rotvec,
    quat_multiply,
    quat_to_matrix,
    rotvec_of,
)

_first_columns, _quat_from_first_columns = compiled(first_columns_one), compiled(quat_from_first_columns_one)
_power = compiled(power_one)

FAST = {"contract", "arcp", "nsz", "reassoc"}
"""numba's fast-math flags for the loops: fused multiply-adds and reordering, but not the no-NaN /
no-Inf assumptions, so a blow-up still shows as NaN and the guard's comparisons stay honest."""

REGULARISATION = 1e-12
"""Share of the current rotation added to A, so a face whose targets are collinear keeps its turn."""

PROXIMAL = 1e-6
"""mu of the coupled step, per copy: the weight pulling the targets toward the current means (fixes
the free translation of the sheet; small beside L's smallest other eigenvalue, ~1e-3 at 10,000 faces)."""

ANDERSON_REGULARISATION = 1e-10
"""Share of the residual-difference Gram matrix's trace added to its diagonal (Tikhonov): a history
whose differences are nearly parallel gives a small, not a huge, mixing."""

# Stages of a frame's acceleration (`ProjectionState.stage`).
FRESH, TARGETED, ACCELERATED = 0, 1, 2
"""FRESH: no target yet (poses set from outside); TARGETED: its poses are the fit to `m`; ACCELERATED:
also a residual of a previous step (`f_previous`, `g_previous`), so history can grow."""


class ProjectionArrays:
    """What the iteration needs from a pattern, as flat arrays (built once, cached on the pattern)."""

    def __init__(self, pattern: CreasePattern):
        f = pattern.face_of_corner
        counts = pattern.face_sizes
        local = pattern.corner_local[:, :2]
        p_bar = np.stack([np.bincount(f, local[:, k], minlength=pattern.n_faces) for k in (0, 1)], axis=1) / counts[:, None]
        p = local - p_bar[f]  # corners about the mean of their face's corners
        self.lx, self.ly = local[:, 0].copy(), local[:, 1].copy()  # local corner coordinates
        copies = np.maximum(pattern.copy_count, 1).astype(float)
        self.kernel_args = (
            np.ascontiguousarray(pattern.corner_offsets), np.ascontiguousarray(pattern.vertex_of_corner),
            self.lx, self.ly, p[:, 0].copy(), p[:, 1].copy(), 1.0 / counts, 1.0 / copies, copies,
            p_bar[:, 0].copy(), p_bar[:, 1].copy(),
        )
        self.eps = REGULARISATION * pattern.sheet_size ** 2

    @staticmethod
    def of(pattern: CreasePattern) -> "ProjectionArrays":
        return pattern.cached(("projection", "arrays"), ProjectionArrays)


class LaplacianSystem:
    """The coupled global step's matrix L + mu K of a pattern, factorised once (cached on the pattern,
    one per set of held faces): `solve_targets(x, g, out)` gives every frame's targets from its
    poses x and means g. A held face (the pin effect) keeps its translation too: its corners are
    fixed targets in the solve (no centring in L, its corners' places on the right-hand side)."""

    def __init__(self, pattern: CreasePattern, held: tuple = ()):
        import cholespy
        from scipy import sparse

        c, v = pattern.n_corners, pattern.n_vertices
        to_vertex = sparse.csr_matrix((np.ones(c), (np.arange(c), pattern.vertex_of_corner)), shape=(c, v))
        self.held = np.zeros(pattern.n_faces, dtype=np.bool_)
        self.held[list(held)] = True
        centring = np.where(self.held, 0.0, 1.0 / pattern.face_sizes)
        face_vertex = pattern.corner_to_face @ to_vertex  # (F, V): a face's corners at each vertex
        copies = np.asarray(to_vertex.sum(axis=0)).ravel()
        self.copies, self.mu_copies = copies, PROXIMAL * np.maximum(copies, 1)  # a vertex of no face stays put
        matrix = (sparse.diags(copies + self.mu_copies) - face_vertex.T @ sparse.diags(centring) @ face_vertex).tocsr()
        matrix.sort_indices()
        self.matrix = matrix  # A = L + mu K, for the Gauss-Newton step's products (`rotation_step`)
        self._solver = cholespy.CholeskySolverD(v, matrix.indptr.astype(np.int32), matrix.indices.astype(np.int32),
                                                matrix.data.astype(float), cholespy.MatrixType.CSR)

    @staticmethod
    def of(pattern: CreasePattern, held=()) -> "LaplacianSystem":
        held = tuple(sorted(int(f) for f in held))
        return pattern.cached(("projection", "laplacian", held), lambda p: LaplacianSystem(p, held))

    def solve_targets(self, arrays: "ProjectionArrays", x: np.ndarray, g: np.ndarray, rhs: np.ndarray,
                      out: np.ndarray) -> None:
        """out (V, 3, N): the targets minimising E(R, t, m) + mu |m - g|^2_K for the rotations of x."""
        a = arrays.kernel_args
        _coupled_rhs(x, g, rhs, a[0], a[1], a[2], a[3], a[4], a[5], self.mu_copies, self.held)
        v = rhs.shape[0]
        self._solver.solve(rhs.reshape(v, -1), out.reshape(v, -1))
        if not self.held.any():  # held faces fix the translation themselves
            _keep_centre(out, g, self.copies)

    def precondition(self, r: np.ndarray, out: np.ndarray) -> None:
        """out (V, 3, N) = A^-1 r, every frame and coordinate at once."""
        v = r.shape[0]
        self._solver.solve(r.reshape(v, -1), out.reshape(v, -1))


class ProjectionState:
    """Face poses of N frames, `x` (F, 9, N): centroid, rotation column 1, column 2, frames innermost;
    with each frame's vertex means `g` (V, 3, N), gap energy, and its acceleration's history."""

    def __init__(self, pattern: CreasePattern, poses: Poses, global_step: str = "means", held=()):
        """`held`: the faces the pin effect puts back after every step (the coupled solve fixes them)."""
        if global_step not in GLOBAL_STEPS:
            raise ValueError(f"global_step: {' | '.join(GLOBAL_STEPS)}, got {global_step!r}")
        self.pattern = pattern
        self.arrays = ProjectionArrays.of(pattern)
        self.coupled = LaplacianSystem.of(pattern, held) if global_step != "means" else None
        self.rotations = None
        if global_step == "gauss-newton":
            from origami_anim.solvers.rotation_step import RotationSystem

            self.rotations = RotationSystem.of(pattern, self.coupled)
        n, f = poses.pos.shape[:2]
        self.x = np.empty((f, 9, n))
        _x_from_poses(np.ascontiguousarray(poses.rot), np.ascontiguousarray(poses.pos), self.x)
        v = pattern.n_vertices
        self.g, self.g_next = np.empty((v, 3, n)), np.empty((v, 3, n))
        self.m, self.f_previous, self.g_previous = np.empty((v, 3, n)), np.empty((v, 3, n)), np.empty((v, 3, n))
        self._energy = np.empty(n)
        self.rhs, self.solved = (np.empty((v, 3, n)), np.empty((v, 3, n))) if self.coupled else (None, None)
        # the Gauss-Newton step's safe targets (the Laplacian step's), which the guard falls back to
        self.safe, self.safe_solved = (np.empty((v, 3, n)), np.empty((v, 3, n))) if self.rotations else (None, None)
        self.stage = np.full(n, FRESH, dtype=np.int64)
        self.depth, self.iteration = 0, 0
        self._history(0)
        self._measure()

    def _history(self, depth: int) -> None:
        """Anderson's ring of the last `depth` residual and mean differences, and their Gram matrix."""
        v, _, n = self.g.shape
        h = max(depth, 1)
        self.depth = depth
        self.d_f, self.d_g = np.zeros((depth, v, 3, n)), np.zeros((depth, v, 3, n))  # 0 * a column not yet written is 0
        self.gram, self.valid = np.zeros((n, h, h)), np.zeros((n, h), dtype=np.bool_)
        self.work = _workspace(n, h)

    def _measure(self) -> None:
        """Means of the current poses from scratch (after they were set from outside). Their energy
        comes with the first iteration's pass (inf until then): a first step is plain, unguarded."""
        a = self.arrays
        _means_energy(self.x, None, self.g, self._energy, *a.kernel_args[:4], *a.kernel_args[7:9])
        self.solve_targets()
        self.g_previous[:] = self.g  # a first step mixes 0 times (g - g_previous): finite, not garbage
        self.m[:] = self.g
        self.stage[:] = FRESH
        self.valid[:] = False

    def solve_targets(self, frames=None) -> None:
        """With the coupled global step: `g`, the means of the current poses, becomes the solved
        targets (of every frame, or of the `frames` mask); else nothing (the targets are the means)."""
        if self.coupled is None:
            return
        if self.rotations is None:
            self.coupled.solve_targets(self.arrays, self.x, self.g, self.rhs, self.solved)
        else:
            self.rotations.solve_targets(self.arrays, self.x, self.g, self.rhs, self.solved, self.safe_solved)
            self._put(self.safe, self.safe_solved, frames)
        self._put(self.g, self.solved, frames)

    @staticmethod
    def _put(out: np.ndarray, solved: np.ndarray, frames) -> None:
        if frames is None:
            out[:] = solved
        else:
            _take(out, solved, frames)

    @property
    def energy(self) -> np.ndarray:
        """Gap energy of every frame's current poses (N,), inf until the first iteration."""
        return self._energy

    @energy.setter
    def energy(self, value) -> None:
        if value is None:  # callers that moved the poses say it is stale: the acceleration starts over
            self.stage[:] = FRESH
            self._energy[:] = np.inf
        else:
            self._energy = np.asarray(value, dtype=float)

    @property
    def n_frames(self) -> int:
        return self.x.shape[2]

    @property
    def rows(self) -> np.ndarray:
        """Poses as rows (N, F, 3, 3): centroid, first and second rotation column (a copy)."""
        f, _, n = self.x.shape
        return np.ascontiguousarray(self.x.reshape(f, 3, 3, n).transpose(3, 0, 1, 2))

    @rows.setter
    def rows(self, rows: np.ndarray) -> None:
        self.x = np.ascontiguousarray(np.asarray(rows).transpose(1, 2, 3, 0).reshape(self.x.shape))
        self._measure()

    @property
    def pos(self) -> np.ndarray:
        """Centroid positions (N, F, 3) (a copy: change poses through `set_poses`)."""
        return np.ascontiguousarray(self.x[:, 0:3].transpose(2, 0, 1))

    @property
    def mat(self) -> np.ndarray:
        """Rotation matrices (N, F, 3, 3)."""
        return _matrices(self.rows)

    def set_poses(self, mat: np.ndarray, pos: np.ndarray, active=None) -> None:
        new = np.stack([pos, mat[..., 0], mat[..., 1]], axis=2)
        if active is None:
            self.rows = new
        else:
            rows = self.rows
            rows[active] = new[active]
            self.rows = rows

    def put_back(self, faces: np.ndarray, reference: "ProjectionState") -> None:
        """Move `faces` back to their poses in `reference` (the acceleration starts again)."""
        self.x[faces] = reference.x[faces]
        self._measure()

    def poses(self) -> Poses:
        f, _, n = self.x.shape
        rot = np.empty((n, f, 4))
        _quats_from_x(self.x, rot)
        return Poses(rot, self.pos)

    def corners(self) -> np.ndarray:
        a = self.arrays
        r = self.rows[:, self.pattern.face_of_corner]
        return r[:, :, 0] + a.lx[:, None] * r[:, :, 1] + a.ly[:, None] * r[:, :, 2]


def projection_step(state: ProjectionState, relaxation: float = 1.0, active=None, momentum: float = 0.0,
                    anderson: int = 0) -> None:
    """One iteration, in place, on all frames (or the `active` ones) at once.

    `anderson` > 0: Anderson acceleration over that many past steps; else `momentum` b > 0: the
    heavy-ball step. A frame whose accelerated step would raise its energy takes the plain step
    instead and drops its history, so E still never rises. `relaxation` w != 1 moves w of the way
    to the plain step's fit (over-relaxation, unguarded, without acceleration)."""
    run = np.ones(state.n_frames, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
    if relaxation != 1.0:
        mat0, pos0 = state.mat, state.pos
        _advance(state, run, 0, 0.0)
        mat, pos = _relax(mat0, pos0, state.mat, state.pos, relaxation)
        state.set_poses(mat, pos, run)
    else:
        _advance(state, run, anderson, momentum)


def _advance(state: ProjectionState, run: np.ndarray, anderson: int, momentum: float) -> None:
    if anderson != state.depth:
        state._history(anderson)
        state.stage[state.stage == ACCELERATED] = TARGETED
    a = state.arrays
    guarded = state.rotations is not None  # its targets can raise E: every frame-step is guarded
    if guarded and not np.isfinite(state.energy[run]).all():
        state.energy = energies_of_x(state, state.x)  # a first step needs the energy it must not exceed
    _iteration(state.x, state.g, state.safe if guarded else state.g, guarded, state.g_next, state.m,
               state.f_previous, state.g_previous,
               state.d_f, state.d_g, state.gram, state.valid, state.stage, state.energy, run,
               state.iteration % max(anderson, 1), anderson, momentum, state.work, a.eps, *a.kernel_args)
    if anderson == 0:
        state.g_previous, state.g, state.g_next = state.g, state.g_next, state.g_previous
    else:
        state.g, state.g_next = state.g_next, state.g
    state.solve_targets(run)  # the inactive frames' targets were kept: theirs stay
    state.iteration += 1


def energies(state: ProjectionState, rows: np.ndarray) -> np.ndarray:
    """Gap energy E = sum |r_c - mean_v|^2 of every frame of `rows` (N, F, 3, 3), (N,)."""
    return energies_of_x(state, np.ascontiguousarray(np.asarray(rows).transpose(1, 2, 3, 0).reshape(
        rows.shape[1], 9, rows.shape[0])))


def energies_of_x(state: ProjectionState, x: np.ndarray) -> np.ndarray:
    """Gap energy of every frame of poses laid out as `state.x` (F, 9, N), (N,)."""
    a = state.arrays
    means, out = np.empty((2, state.pattern.n_vertices, 3, x.shape[2])), np.empty(x.shape[2])
    _means_energy(x, None, means[0], out, *a.kernel_args[:4], *a.kernel_args[7:9])
    _means_energy(x, means[0], means[1], out, *a.kernel_args[:4], *a.kernel_args[7:9])
    return out


def carried(state_arrays: ProjectionArrays, n_vertices: int, raw: Poses, weights: np.ndarray, iterations: int,
            anderson: int, momentum: float) -> tuple[np.ndarray, np.ndarray]:
    """The carried correction (correction.py's `carry: true`), frame after frame in one compiled
    loop: each frame starts from its raw poses moved by `weights[j]` of the previous frame's
    correction (slerped from identity), and runs `iterations` accelerated iterations. Returns the
    corrected (rot, pos) of every frame."""
    a = state_arrays
    rot, pos = np.empty_like(raw.rot), np.empty_like(raw.pos)
    _carried_loop(np.ascontiguousarray(raw.rot), np.ascontiguousarray(raw.pos), np.ascontiguousarray(weights, float),
                  rot, pos, n_vertices, iterations, anderson, momentum, a.eps, *a.kernel_args)
    return rot, pos


# ------------------------------------------------------------------ compiled loops
# Corners are stored face by face (offsets[f]:offsets[f + 1]). Every array's last axis is the
# frame: the inner loops run over frames, so each corner's topology is read once for all of them.
@njit(cache=True, error_model="numpy", fastmath=FAST)
def _iteration(x, g, safe, guarded, g_next, m, f_previous, g_previous, d_f, d_g, gram, valid, stage, energy,
               active, slot, depth, momentum, work, eps, offsets, vertex, lx, ly, px, py, inv_count, inv_copies,
               copies, pbx, pby):
    """One guarded iteration of the `active` frames, the poses x in place, g_next their new means
    (the other frames keep theirs, copied). `safe`: the targets whose fit cannot raise E (g itself,
    but for the Gauss-Newton step, whose targets g are a linear model's: then `guarded`, every
    frame whose E rose takes the fit to `safe`, not only the accelerated ones). Heavy ball (depth
    0): the caller then rotates (g_previous, g, g_next) <- (g, g_next, g_previous); Anderson: swaps
    g and g_next. The passes run on every frame (branch-free, so they vectorise)."""
    n_frames = x.shape[2]
    flags, numbers, acc, e3, mixing = work
    accelerated, redo, new_energy, beta = flags[2], flags[3], numbers[0], numbers[2]
    _mix(g, m, f_previous, g_previous, d_f, d_g, gram, valid, stage, active, slot, depth, flags, mixing)
    kept = x.copy() if not active.all() else x[:0]
    heavy_ball = depth == 0
    if heavy_ball:  # targets g + b (g - g_previous), mixed as the fit reads them: no vertex pass
        for n in range(n_frames):
            accelerated[n] = active[n] and momentum > 0.0 and stage[n] != FRESH  # g_previous is there
            beta[n] = momentum if accelerated[n] else 0.0
        _fit(x, g, g_previous, beta, x, g_next, new_energy, eps, offsets, vertex, lx, ly, px, py, inv_count,
             inv_copies, copies, pbx, pby, acc, e3, numbers[1])
    else:
        beta[:] = 0.0
        _fit(x, m, m, beta, x, g_next, new_energy, eps, offsets, vertex, lx, ly, px, py, inv_count, inv_copies,
             copies, pbx, pby, acc, e3, numbers[1])
    for n in range(n_frames):
        redo[n] = (accelerated[n] or (guarded and active[n])) and new_energy[n] > energy[n]
    if redo.any():  # the plain step (targets safe) from the same poses, which cannot raise E
        for v in range(m.shape[0]):
            for k in range(3):
                for n in range(n_frames):
                    if redo[n]:
                        m[v, k, n] = safe[v, k, n]
        beta[:] = 0.0
        # the rejected poses' own turn regularises the plain fit (x holds them now; eps is 1e-12)
        x_plain, g_plain, plain_energy = x.copy(), np.empty_like(g), np.empty(n_frames)
        _fit(x_plain, m, m, beta, x_plain, g_plain, plain_energy, eps, offsets, vertex, lx, ly, px, py, inv_count,
             inv_copies, copies, pbx, pby, acc, e3, numbers[1])
        _take(x, x_plain, redo)
        _take(g_next, g_plain, redo)
        _take(g if heavy_ball else g_previous, g_plain, redo)  # no momentum into the next step either
        for n in range(n_frames):
            if redo[n]:
                new_energy[n] = plain_energy[n]
                stage[n] = TARGETED
                valid[n, :] = False
    if not active.all():
        rest = ~active
        _take(x, kept, rest)
        _take(g_next, g, rest)
        if heavy_ball:
            _take(g, g_previous, rest)  # g becomes g_previous: theirs stays
    for n in range(n_frames):
        if active[n] and stage[n] == FRESH:
            stage[n] = TARGETED
    for n in range(n_frames):
        if active[n]:
            energy[n] = new_energy[n]


@njit(cache=True)
def _take(out, source, frames):
    """out[..., n] = source[..., n] for the chosen frames n (last axis)."""
    a, b = out.reshape(-1, out.shape[-1]), source.reshape(-1, source.shape[-1])
    for i in range(a.shape[0]):
        for n in range(a.shape[1]):
            if frames[n]:
                a[i, n] = b[i, n]


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _mix(g, m, f_previous, g_previous, d_f, d_g, gram, valid, stage, active, slot, depth, flags, mixing):
    """Anderson's next target `m` of every active frame from its means g and history (depth > 0);
    into flags[2] which frames were accelerated (the others take the plain m = g, unguarded)."""
    n_frames = g.shape[2]
    h = d_f.shape[0]
    push, residual, accelerated = flags[0], flags[1], flags[2]
    dots, rhs, gamma = mixing[0], mixing[1], mixing[2]  # <d_f[j], new d_f>, <d_f[j], f>, the mixing
    accelerated[:] = False
    if depth == 0:
        return
    dots[:] = 0.0
    rhs[:] = 0.0
    gamma[:] = 0.0
    for n in range(n_frames):
        residual[n] = active[n] and stage[n] >= TARGETED
        push[n] = residual[n] and stage[n] == ACCELERATED
    for v in range(g.shape[0]):
        for k in range(3):
            for n in range(n_frames):
                if residual[n]:
                    f = g[v, k, n] - m[v, k, n]
                    if push[n]:
                        d_f[slot, v, k, n] = f - f_previous[v, k, n]
                        d_g[slot, v, k, n] = g[v, k, n] - g_previous[v, k, n]
                        for j in range(h):
                            dots[n, j] += d_f[j, v, k, n] * d_f[slot, v, k, n]
                            rhs[n, j] += d_f[j, v, k, n] * f
                    f_previous[v, k, n] = f
                    g_previous[v, k, n] = g[v, k, n]
    for n in range(n_frames):
        if push[n]:
            valid[n, slot] = True
            for j in range(h):
                gram[n, slot, j] = dots[n, j]
                gram[n, j, slot] = dots[n, j]
            accelerated[n] = _least_squares(gram[n], rhs[n], valid[n], gamma[n])
        elif residual[n]:
            stage[n] = ACCELERATED
    for v in range(g.shape[0]):
        for k in range(3):
            for n in range(n_frames):
                if active[n]:
                    t = g[v, k, n]
                    for j in range(h):
                        t -= gamma[n, j] * d_g[j, v, k, n]
                    m[v, k, n] = t


@njit(cache=True)
def _workspace(n_frames, h):
    """Scratch of one iteration, made once: flags (push, residual, accelerated, redo), energies and
    the heavy ball's share per frame,
    a face's fit sums, the energy's partial sums, and Anderson's dot products and mixing."""
    return (np.zeros((4, n_frames), dtype=np.bool_), np.zeros((3, n_frames)), np.zeros((9, n_frames)),
            np.zeros((2, 3 * n_frames)), np.zeros((3, n_frames, h)))


@njit(cache=True)
def _least_squares(gram, rhs, valid, gamma):
    """gamma over the valid history columns: (Gram + lambda I) gamma = rhs by Cholesky; False (and
    gamma 0) when nothing to mix."""
    h = gram.shape[0]
    idx = np.nonzero(valid)[0]
    q = idx.size
    if q == 0:
        return False
    a = np.empty((q, q))
    b = np.empty(q)
    trace = 0.0
    for i in range(q):
        trace += gram[idx[i], idx[i]]
    if not trace > 0.0:
        return False
    lam = ANDERSON_REGULARISATION * trace
    for i in range(q):
        b[i] = rhs[idx[i]]
        for j in range(q):
            a[i, j] = gram[idx[i], idx[j]]
        a[i, i] += lam
    for i in range(q):  # Cholesky in place (lower)
        for j in range(i + 1):
            s = a[i, j]
            for p in range(j):
                s -= a[i, p] * a[j, p]
            if i == j:
                if not s > 0.0:
                    return False
                a[i, i] = np.sqrt(s)
            else:
                a[i, j] = s / a[j, j]
    for i in range(q):
        s = b[i]
        for p in range(i):
            s -= a[i, p] * b[p]
        b[i] = s / a[i, i]
    for i in range(q - 1, -1, -1):
        s = b[i]
        for p in range(i + 1, q):
            s -= a[p, i] * b[p]
        b[i] = s / a[i, i]
    for j in range(h):
        gamma[j] = 0.0
    for i in range(q):
        gamma[idx[i]] = b[i]
    return True


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _fit(x, a, b, beta, out, g, energy, eps, offsets, vertex, lx, ly, px, py, inv_count, inv_copies, copies, pbx, pby,
         acc, e3, e):
    """Every face's best rigid fit to the targets t = a + beta (a - b) (beta per frame: the heavy
    ball's a = g, b = g_previous; else a = b = m), into `out`, and in the same loop the new poses'
    vertex means g and gap energy about t (as `_means_energy`): one pass over the corners. The
    inner loops run over (coordinate, frame) pairs, 3 N contiguous numbers."""
    n_frames = x.shape[2]
    kn = 3 * n_frames
    a2, b2, g2 = a.reshape(a.shape[0], kn), b.reshape(b.shape[0], kn), g.reshape(g.shape[0], kn)
    out2 = out.reshape(out.shape[0], 3, kn)
    acc2 = acc.reshape(3, kn)  # sum t, sum t p_x, sum t p_y
    part, share = e3[0], e3[1]
    for i in range(kn):
        part[i] = 0.0
        share[i] = beta[i % n_frames]
    g[:] = 0.0
    for f in range(x.shape[0]):
        acc[:] = 0.0
        for c in range(offsets[f], offsets[f + 1]):
            v, cx, cy = vertex[c], px[c], py[c]
            for i in range(kn):
                t = a2[v, i] + share[i] * (a2[v, i] - b2[v, i])
                acc2[0, i] += t
                acc2[1, i] += t * cx
                acc2[2, i] += t * cy
        _fit_face(acc, inv_count[f], x, out, f, eps, pbx[f], pby[f])
        for c in range(offsets[f], offsets[f + 1]):
            v, cx, cy, s = vertex[c], lx[c], ly[c], inv_copies[vertex[c]]
            for i in range(kn):
                r = out2[f, 0, i] + cx * out2[f, 1, i] + cy * out2[f, 2, i]
                d = r - (a2[v, i] + share[i] * (a2[v, i] - b2[v, i]))
                part[i] += d * d
                g2[v, i] += r * s
    for n in range(n_frames):
        e[n] = part[n] + part[n_frames + n] + part[2 * n_frames + n]
    _energy_about_targets(g, a, b, beta, e, energy, copies)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _fit_face(acc, inv_count, x, out, f, eps, pbx, pby):
    """One face's best rigid fit on every frame (into out[f]) from its sums; `eps` of its current
    columns x[f] regularises A. Scalar code: small temporary arrays would cost more than the arithmetic."""
    for n in range(acc.shape[1]):
        a00, a01 = acc[3, n] + eps * x[f, 3, n], acc[6, n] + eps * x[f, 6, n]
        a10, a11 = acc[4, n] + eps * x[f, 4, n], acc[7, n] + eps * x[f, 7, n]
        a20, a21 = acc[5, n] + eps * x[f, 5, n], acc[8, n] + eps * x[f, 8, n]
        m00 = a00 * a00 + a10 * a10 + a20 * a20
        m01 = a00 * a01 + a10 * a11 + a20 * a21
        m11 = a01 * a01 + a11 * a11 + a21 * a21
        # (A^T A)^(-1/2) = t (M + s I)^(-1) with s = sqrt(det M), t = sqrt(tr M + 2 s) (module docstring)
        s = np.sqrt(max(m00 * m11 - m01 * m01, 0.0))
        b00, b11 = m00 + s, m11 + s
        g = np.sqrt(m00 + m11 + 2.0 * s) / (b00 * b11 - m01 * m01)
        i00, i01, i11 = b11 * g, -m01 * g, b00 * g
        u0, w0 = a00 * i00 + a01 * i01, a00 * i01 + a01 * i11
        u1, w1 = a10 * i00 + a11 * i01, a10 * i01 + a11 * i11
        u2, w2 = a20 * i00 + a21 * i01, a20 * i01 + a21 * i11
        out[f, 3, n], out[f, 4, n], out[f, 5, n], out[f, 6, n], out[f, 7, n], out[f, 8, n] = u0, u1, u2, w0, w1, w2
        out[f, 0, n] = acc[0, n] * inv_count - u0 * pbx - w0 * pby  # centroid = q_bar - R p_bar
        out[f, 1, n] = acc[1, n] * inv_count - u1 * pbx - w1 * pby
        out[f, 2, n] = acc[2, n] * inv_count - u2 * pbx - w2 * pby


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _means_energy(x, m, g, energy, offsets, vertex, lx, ly, inv_copies, copies):
    """Means g (V, 3, N) of every vertex's copies and the gap energy of every frame of x, computed
    about the targets m (any reference works; one near the means keeps it exact):
    E = sum_c |r_c - m_v|^2 - sum_v k_v |g_v - m_v|^2. With m None, the means alone (energy inf)."""
    n_frames = x.shape[2]
    e = np.zeros(n_frames)
    g[:] = 0.0
    for f in range(x.shape[0]):
        for c in range(offsets[f], offsets[f + 1]):
            v, cx, cy, s = vertex[c], lx[c], ly[c], inv_copies[vertex[c]]
            for k in range(3):
                for n in range(n_frames):
                    r = x[f, k, n] + cx * x[f, 3 + k, n] + cy * x[f, 6 + k, n]
                    if m is not None:
                        d = r - m[v, k, n]
                        e[n] += d * d
                    g[v, k, n] += r * s
    if m is None:
        energy[:] = np.inf
    else:
        _energy_about_targets(g, m, m, np.zeros(n_frames), e, energy, copies)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _energy_about_targets(g, a, b, beta, e, energy, copies):
    """energy = e - sum_v k_v |g_v - t_v|^2 (e: sum_c |r_c - t_v|^2, t = a + beta (a - b)), per frame."""
    for v in range(g.shape[0]):
        for k in range(3):
            for n in range(g.shape[2]):
                d = g[v, k, n] - (a[v, k, n] + beta[n] * (a[v, k, n] - b[v, k, n]))
                e[n] -= copies[v] * d * d
    for n in range(g.shape[2]):
        energy[n] = max(e[n], 0.0)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _coupled_rhs(x, g, rhs, offsets, vertex, lx, ly, px, py, mu_copies, held):
    """The coupled step's right-hand side (V, 3, N): sum over a vertex's corners of R_f p_c (p about
    its face's centre; a held face's corner: its place), plus mu k_v g_v."""
    n_frames = x.shape[2]
    for v in range(rhs.shape[0]):
        for k in range(3):
            for n in range(n_frames):
                rhs[v, k, n] = mu_copies[v] * g[v, k, n]
    for f in range(x.shape[0]):
        fixed = 1.0 if held[f] else 0.0
        for c in range(offsets[f], offsets[f + 1]):
            v = vertex[c]
            cx, cy = (lx[c], ly[c]) if held[f] else (px[c], py[c])
            for k in range(3):
                for n in range(n_frames):
                    rhs[v, k, n] += fixed * x[f, k, n] + cx * x[f, 3 + k, n] + cy * x[f, 6 + k, n]


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _keep_centre(m, g, copies):
    """Shift every frame's targets m so their copy-weighted centre is the means g's. The exact solve
    keeps it (L's rows sum to 0 and sum_c R_f p_c = 0), but its rounding along the free translation
    is 1 / mu times larger than elsewhere: 1e-8 of drift on a closed frame, without this."""
    n_frames = m.shape[2]
    shift = np.zeros((3, n_frames))
    total = 0.0
    for v in range(m.shape[0]):
        total += copies[v]
        for k in range(3):
            for n in range(n_frames):
                shift[k, n] += copies[v] * (g[v, k, n] - m[v, k, n])
    for v in range(m.shape[0]):
        for k in range(3):
            for n in range(n_frames):
                m[v, k, n] += shift[k, n] / total


@njit(cache=True)
def _carried_loop(raw_rot, raw_pos, weights, out_rot, out_pos, n_vertices, iterations, depth, momentum, eps,
                  offsets, vertex, lx, ly, px, py, inv_count, inv_copies, copies, pbx, pby):
    n_faces = raw_rot.shape[1]
    h = max(depth, 1)
    x = np.empty((n_faces, 9, 1))
    g, g_next = np.empty((n_vertices, 3, 1)), np.empty((n_vertices, 3, 1))
    m, f_previous, g_previous = np.zeros((n_vertices, 3, 1)), np.zeros((n_vertices, 3, 1)), np.zeros((n_vertices, 3, 1))
    d_f, d_g = np.zeros((h, n_vertices, 3, 1)), np.zeros((h, n_vertices, 3, 1))
    gram, valid = np.zeros((1, h, h)), np.zeros((1, h), dtype=np.bool_)
    energy, stage, active = np.zeros(1), np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.bool_)
    work = _workspace(1, h)
    d_rot, d_pos = np.zeros((n_faces, 4)), np.zeros((n_faces, 3))
    d_rot[:, 3] = 1.0
    start_rot, start_pos = np.empty((1, n_faces, 4)), np.empty((1, n_faces, 3))
    for j in range(raw_rot.shape[0]):
        for f in range(n_faces):  # the raw pose moved by weights[j] of the carried correction
            sx, sy, sz, sw = _power(d_rot[f, 0], d_rot[f, 1], d_rot[f, 2], d_rot[f, 3], weights[j])
            rx, ry, rz, rw = raw_rot[j, f, 0], raw_rot[j, f, 1], raw_rot[j, f, 2], raw_rot[j, f, 3]
            start_rot[0, f, 0] = sw * rx + sx * rw + sy * rz - sz * ry
            start_rot[0, f, 1] = sw * ry - sx * rz + sy * rw + sz * rx
            start_rot[0, f, 2] = sw * rz + sx * ry - sy * rx + sz * rw
            start_rot[0, f, 3] = sw * rw - sx * rx - sy * ry - sz * rz
            for k in range(3):
                start_pos[0, f, k] = raw_pos[j, f, k] + weights[j] * d_pos[f, k]
        _x_from_poses(start_rot, start_pos, x)
        _means_energy(x, None, g, energy, offsets, vertex, lx, ly, inv_copies, copies)
        g_previous[:] = g
        stage[0] = FRESH
        valid[:] = False
        for i in range(iterations):
            _iteration(x, g, g, False, g_next, m, f_previous, g_previous, d_f, d_g, gram, valid, stage, energy,
                       active, i % h, depth, momentum, work, eps, offsets, vertex, lx, ly, px, py, inv_count,
                       inv_copies, copies, pbx, pby)
            if depth == 0:
                g_previous, g, g_next = g, g_next, g_previous
            else:
                g, g_next = g_next, g
        _quats_from_x(x, out_rot[j:j + 1])
        for f in range(n_faces):  # this frame's correction, the short way
            ox, oy, oz, ow = out_rot[j, f, 0], out_rot[j, f, 1], out_rot[j, f, 2], out_rot[j, f, 3]
            rx, ry, rz, rw = -raw_rot[j, f, 0], -raw_rot[j, f, 1], -raw_rot[j, f, 2], raw_rot[j, f, 3]
            cx = ow * rx + ox * rw + oy * rz - oz * ry
            cy = ow * ry - ox * rz + oy * rw + oz * rx
            cz = ow * rz + ox * ry - oy * rx + oz * rw
            cw = ow * rw - ox * rx - oy * ry - oz * rz
            sign = -1.0 if cw < 0.0 else 1.0
            d_rot[f, 0], d_rot[f, 1], d_rot[f, 2], d_rot[f, 3] = sign * cx, sign * cy, sign * cz, sign * cw
            for k in range(3):
                out_pos[j, f, k] = x[f, k, 0]
                d_pos[f, k] = x[f, k, 0] - raw_pos[j, f, k]


@njit(cache=True)
def _x_from_poses(rot, pos, x):
    """Poses x (F, 9, N) of scalar-last unit quaternions (N, F, 4) and centroids (N, F, 3)."""
    for f in range(rot.shape[1]):  # frames inner: each face's nine rows are written once, together
        for n in range(rot.shape[0]):
            for k in range(3):
                x[f, k, n] = pos[n, f, k]
            (x[f, 3, n], x[f, 4, n], x[f, 5, n], x[f, 6, n], x[f, 7, n], x[f, 8, n]) = _first_columns(
                rot[n, f, 0], rot[n, f, 1], rot[n, f, 2], rot[n, f, 3])


@njit(cache=True)
def _quats_from_x(x, out):
    """Scalar-last unit quaternions (N, F, 4) of the rotations whose first columns x holds."""
    for f in range(x.shape[0]):
        for n in range(x.shape[2]):
            out[n, f, 0], out[n, f, 1], out[n, f, 2], out[n, f, 3] = _quat_from_first_columns(
                x[f, 3, n], x[f, 4, n], x[f, 5, n], x[f, 6, n], x[f, 7, n], x[f, 8, n])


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


def hold_faces(state: ProjectionState, faces: np.ndarray, rot: np.ndarray, pos: np.ndarray) -> None:
    """`faces` put back at poses (rot (N, P, 4), pos (N, P, 3)) after a step (the pin effect), and
    the means and gap energy the next step starts from taken again; the acceleration's history
    stays (the held faces are a constraint of the map it accelerates, not a jump from outside)."""
    held = np.empty((len(faces), 9, state.n_frames))
    _x_from_poses(np.ascontiguousarray(rot), np.ascontiguousarray(pos), held)
    state.x[faces] = held
    a = state.arrays
    _means_energy(state.x, None, state.g, state._energy, *a.kernel_args[:4], *a.kernel_args[7:9])
    _means_energy(state.x, state.g.copy(), state.g, state._energy, *a.kernel_args[:4], *a.kernel_args[7:9])
    state.solve_targets()
