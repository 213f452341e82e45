"""The Newton solver for the spring-hinge model: exact closure at scale, in face coordinates.

Same energy as the projection and kinematic solvers: E = sum over corners |r_c - x_v|^2, with
every face a rigid pose (rotation, centroid) and x_v the mean of vertex v's copies. Levenberg-
Marquardt (Gauss-Newton with damping) over the poses of all faces and the vertex positions at
once: a corner's residual r_c - x_v depends on one face and one vertex, so the faces' 6 x 6 blocks
are eliminated face by face (a batched 6 x 6 inverse) and what is left is one sparse symmetric
system in the vertex positions, 3 unknowns a vertex, coupled only within a face. Its pattern is
the pattern's, so its symbolic Cholesky factorisation (MKL PARDISO where pypardiso is installed,
solvers/pardiso.py; else CHOLMOD, cholespy, splu) is made once per pattern and reused by every
iteration and frame; each frame still open factorises its own values (a compiled scatter into the
layout's CSC values), a closed frame nothing. A step that holds no crease adds its geodesic
acceleration (the corners' second-order term along it, solved with the same factor), and a kept
step that removed much less energy than its linear model promised raises the damping.

Fewer factorisations (a factorisation is most of a step's cost at scale): on patterns of
PRESTART_FACES faces or more, with no effect that moves faces, the frames start from 20 of the
projection solver's iterations (`projected_start`, the root face put back rigidly), ~1e-6..1e-4 of
the sheet from closure; and a frame within CHORD_GAP of closure first tries a chord step, its
previous factor's step for the current gradient (`_chord_steps`), kept only where it removes at
least 90 % of the energy (a one-parameter mechanism such as the Miura-ori; a grid's many free
directions turn too far between steps for it, and it falls back to a full step).

Guarantees, as the kinematic solver's: faces exactly rigid (unit quaternions, turned by exact
rotations), the root face where the frame has it (the gauge), and no crease folded through: each
crease's fold angle is followed continuously from the start (its flat folds on the side the run's
`sides` say) and kept within [-180, 180] degrees. A step that would carry a crease past 180 is
solved again with that crease held flat: each of its two faces keeps a corner of the other (a
wing) in its plane, one more residual row of that face and that vertex, so faces are still
eliminated one by one, exactly, and the layout (which has room for the holds of every crease
near flat on the run's frames) and its analysis stay; a step that holds nothing, most of them,
solves a sparser layout without those attachments (its own analysis, also made once). If the step still would, it is shortened
until it does not. Steps are kept only where they lower E (Levenberg-Marquardt: otherwise the
frame tries again at once with more damping).

The damping (relative to the diagonal) also fixes the null space of a mechanism: of the closed
states, the step goes to one near where it starts.
"""
from __future__ import annotations

import copy

import numpy as np
from numba import njit
from scipy import sparse

from origami_anim.errors import ConvergenceError
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses, quat_normalize, quat_rotate
from origami_anim.model.rotations import SMALL_ROTATION, cross, quat_conjugate, quat_multiply
from origami_anim.solvers.projection import FAST

INITIAL_DAMPING = 1e-6
"""Levenberg-Marquardt damping to start from, relative to each unknown's diagonal entry, over the
number of faces (at most 1e-8): a pattern's soft modes (stiffness ~ 1 / cells^2) move only under a
damping below theirs, and a step that overshoots along one is halved (`HALVINGS`) rather than
refused. A fixed 1e-8 took 5 iterations on the perturbed 100 x 100 Miura-ori and 18 on the grid;
1e-10 3 and 6 (benchmarks/exact.py)."""
MIN_DAMPING = 1e-12
MAX_DAMPING = 1e8
HOLD_WEIGHT = 100.0
"""Weight of a held crease's fold-angle term, times its length squared (a turn times a length is a
displacement, as the gap terms are): stiff, as a crease is held only where the free step would
fold it through."""
FLAT_SLACK = 1e-6
"""Radians past +-180 a step may leave a crease (its faces coplanar to 1e-6 of their size): a flat
fold closed by rotating faces cannot land on exactly 180, and a hold pulls it back to it. Far
below the metrics' FOLD_THROUGH_TOLERANCE (1.7e-4) and kinematics.FLAT_TOLERANCE (1e-4), within
which a fold counts as flat, on the side `sides` gives it."""
SLACK_LIMIT = 1e-4
"""The most a crease may go past flat during a step: kinematics.FLAT_TOLERANCE, below the metrics'
FOLD_THROUGH_TOLERANCE."""
HOLDABLE_MARGIN = 1.0
"""Radians from +-180 within which a crease, on some frame of the run, may be held flat by a step
(0.5 missed the Petal fold's creases at 136 degrees that its frames close to 180)."""
HOLD_ROUNDS = 3
"""Solves per step at most: free, then with the creases it would fold through held, and again."""
ROUNDING = 1e-14
"""Copies this close (times the sheet size) are closed: a step there is kept, not retried."""
TRIES = 6
"""Attempts per iteration of a frame whose step is refused, each at ten times the damping."""
BACKTRACKS = 6
"""Halvings of a step that would still fold a crease through before the frame's step is refused."""
BACKENDS = ("pardiso", "cholmod", "cholespy", "splu")
HALVINGS = 3
"""Halvings of a step that raised the energy, tried before the frame's step is refused (a new
factorisation at ten times the damping): most such steps overshot along a soft mode."""



GAIN_LOW = 0.75
"""A kept step that removed less than this share of the energy its linear model promised raises
the damping for the next (x10), as a halved one does; otherwise the damping falls (/10). Near
closure on the 10,000-face grid the model promised ~1e-9 of the energy left and the step left
40-70 % (rounding, amplified by 1 / damping along the mechanism's free directions): at the floor
(1e-12) a frame crept from 3e-8 to 1e-9 over 6 steps; one step at 1e-10 or 1e-11 closes it
(benchmarks/exact.py, grid perturbed: 9 -> 5 iterations). A fixed floor of 1e-11 instead cost the
Miura-ori an iteration (3 -> 4) and the Petal fold its closure."""


def initial_damping(pattern: CreasePattern) -> float:
    return float(np.clip(INITIAL_DAMPING / pattern.n_faces, MIN_DAMPING, 1e-8))



def available_backends() -> tuple[str, ...]:
    """The sparse Cholesky backends importable here, best first (splu, scipy's, always): MKL PARDISO
    factorises the 10,000-face vertex system in about 0.4 of CHOLMOD's time (solvers/pardiso.py)."""
    from origami_anim.solvers import pardiso

    found = ["pardiso"] if pardiso.available() else []
    try:
        import sksparse.cholmod  # noqa: F401  (importable: the backend is there)
        found.append("cholmod")
    except ImportError:
        pass
    try:
        import cholespy  # noqa: F401  (importable: the backend is there)
        found.append("cholespy")
    except ImportError:
        pass
    return tuple(found) + ("splu",)


def best_backend() -> str:
    return available_backends()[0]


# ------------------------------------------------------------------ the fixed sparsity pattern
class VertexSystem:
    """The vertex system's CSC layout for `frames` frames solved together (block-diagonal).

    Each face is attached to vertices: its corners' (S slots, padded), then one slot per crease
    of it that may be held flat (`holdable`), the other face's wing vertex (E slots, padded). A
    face's elimination couples every pair of its attachments, so the layout holds a 3 x 3 block
    for each pair, and the diagonal: the same whether a step holds a crease or not."""

    def __init__(self, pattern: CreasePattern, frames: int, holdable: np.ndarray):
        self.size = 3 * pattern.n_vertices
        self.frames = frames
        table, real = pattern.padded_face_corners
        self.corner_slots = table.shape[1]
        self.real_corner_slots = np.flatnonzero(real.ravel())  # padded slots -> corners (contiguous runs)
        self.hold_creases = np.flatnonzero(holdable)
        wing_vertex, wing_real, self.hold_slot = _hold_attachments(pattern, self.hold_creases)
        vertex = np.concatenate([pattern.vertex_of_corner[table], wing_vertex], axis=1)  # (F, S + E)
        self.attached = np.concatenate([real, wing_real], axis=1)
        self.attached_vertex = np.where(self.attached, vertex, 0)
        self.pairs = self.attached[:, :, None] & self.attached[:, None, :]  # (F, A, A)
        va = np.broadcast_to(vertex[:, :, None], self.pairs.shape)[self.pairs]
        vb = np.broadcast_to(vertex[:, None, :], self.pairs.shape)[self.pairs]
        k = np.arange(3)
        rows = np.broadcast_to(3 * va[:, None, None] + k[None, :, None], (len(va), 3, 3))
        cols = np.broadcast_to(3 * vb[:, None, None] + k[None, None, :], (len(va), 3, 3))
        diag = np.arange(self.size)
        keys, inverse = np.unique(np.concatenate([cols.ravel(), diag]) * self.size
                                  + np.concatenate([rows.ravel(), diag]), return_inverse=True)  # CSC order
        self.nnz = len(keys)
        row_one = (keys % self.size).astype(np.int32)
        indptr_one = np.searchsorted(keys // self.size, np.arange(self.size + 1)).astype(np.int32)
        offsets = np.arange(frames)
        self.indices = (row_one[None] + (offsets * self.size)[:, None].astype(np.int32)).ravel()
        self.indptr = np.concatenate([(indptr_one[:-1][None] + (offsets * self.nnz)[:, None]).ravel(),
                                      [frames * self.nnz]]).astype(np.int32)
        self.slots = (inverse[None] + (offsets * self.nnz)[:, None]).ravel()
        # one frame's data index of every (face, attachment a, attachment b, i, j) entry, -1 off the pattern
        self.block_slots = np.full(self.pairs.shape + (3, 3), -1, dtype=np.int64)
        self.block_slots[self.pairs] = inverse[:len(va) * 9].reshape(-1, 3, 3)
        self.diagonal_slots = inverse[len(va) * 9:]

    def matrix(self, data: np.ndarray) -> sparse.csc_matrix:
        """The block-diagonal matrix of all frames from its (N nnz,) values in this layout: a shallow
        copy of one matrix of the layout with these values (scipy's constructor checks the index
        arrays, 5 ms a matrix at 10,000 faces)."""
        template = self.__dict__.get("_template")
        if template is None:
            n = self.frames * self.size
            template = self._template = sparse.csc_matrix((data, self.indices, self.indptr), shape=(n, n))
        out = copy.copy(template)
        out.data = data
        return out


def _hold_attachments(pattern: CreasePattern, creases: np.ndarray):
    """For the holdable creases: each face's wing attachments, (F, E) vertices and mask, and for
    every (crease, side) the slot (S + e) its hold takes on that side's face, (H, 2)."""
    table, _ = pattern.padded_face_corners
    s = table.shape[1]
    wing, _ = _wings(pattern, creases)  # (H, 2) a corner of each face off the crease
    faces = pattern.crease_faces[creases].ravel()  # (2H,) face of (crease, side)
    other_wing = wing[:, ::-1].ravel()  # that face's hold keeps the other face's wing in its plane
    order = np.argsort(faces, kind="stable")
    counts = np.bincount(faces, minlength=pattern.n_faces)
    rank = np.empty(len(faces), dtype=np.int64)
    rank[order] = np.arange(len(faces)) - np.repeat(np.cumsum(counts) - counts, counts)
    e = int(counts.max(initial=0))
    vertex = np.zeros((pattern.n_faces, e), dtype=np.int64)
    real = np.zeros((pattern.n_faces, e), dtype=bool)
    vertex[faces, rank] = pattern.vertex_of_corner[other_wing]
    real[faces, rank] = True
    return vertex, real, (s + rank).reshape(-1, 2)


def _wings(pattern: CreasePattern, creases: np.ndarray):
    """For each crease, a corner of each of its two faces off the crease line (H, 2)."""
    ends = pattern.crease_corners[creases]  # (H, 2, 2): per face its corners of i and j
    after_j = pattern.next_corner[ends[..., 1]]
    wing = np.where(after_j == ends[..., 0], pattern.next_corner[ends[..., 0]], after_j)
    return wing, pattern.crease_faces[creases]


def vertex_system(pattern: CreasePattern, frames: int, holdable: np.ndarray) -> VertexSystem:
    key = np.packbits(holdable).tobytes()
    return pattern.cached(("newton-system", frames, key), lambda p: VertexSystem(p, frames, holdable))


def holdable_creases(angles: np.ndarray) -> np.ndarray:
    """(K,) creases within HOLDABLE_MARGIN of flat on any of the frames (N, K): those a step may
    need to hold (the layout has room for their holds; a crease far from flat costs nothing)."""
    return (np.pi - np.abs(np.atleast_2d(angles)) < HOLDABLE_MARGIN).any(axis=0)


class Factorisation:
    """A vertex-system layout's sparse Cholesky analysis for one backend, made once (cholmod: the
    fill-reducing ordering and the factor's pattern) and shared by every frame's `FrameFactor`."""

    def __init__(self, backend: str):
        if backend not in BACKENDS:
            raise ValueError(f"newton: backend {backend!r} is not one of {', '.join(BACKENDS)}")
        self.backend = backend
        self._symbolic = None  # cholmod: the analysis, kept for every later matrix of the pattern
        self._pool = None  # pardiso: the layout's handles (an analysis each) and their factor slots

    def slot(self, matrix: sparse.csc_matrix):
        """pardiso: a factor slot on this layout's analysis (made at the first matrix)."""
        if self._pool is None:
            from origami_anim.solvers.pardiso import Pool

            self._pool = Pool(matrix.indptr, matrix.indices)
        return self._pool.slot()

    def analysis(self, matrix: sparse.csc_matrix):
        """cholmod's symbolic factor of this layout (made at the first matrix), else None."""
        if self.backend == "cholmod" and self._symbolic is None:
            from sksparse.cholmod import analyze

            self._symbolic = analyze(matrix, mode="supernodal", ordering_method="nesdis")
        return self._symbolic


class FrameFactor:
    """One frame's numeric factor of a layout's matrices: refactored (values only, where the backend
    allows) for each solve, on a copy of the layout's shared analysis (`Factorisation`)."""

    def __init__(self, shared: Factorisation):
        self.shared = shared
        self._numeric = None  # cholmod: this frame's factor (a copy of the analysis, refilled); pardiso: its slot
        self._solve = None
        self.faces = None  # (inverse, maps, projected) of its frame it was made with, for a chord step
        self.parts = None  # its frame's linearisation arrays, refilled at each factorisation (`_frame_buffers`)

    @property
    def backend(self) -> str:
        return self.shared.backend

    def factorise(self, matrix: sparse.csc_matrix) -> None:
        """Factorise `matrix` (of this layout) for the next solves."""
        if self.backend == "pardiso":
            if self._numeric is None:
                self._numeric = self.shared.slot(matrix)
            self._numeric.factorise(matrix)
            self._solve = self._numeric.solve
        elif self.backend == "cholmod":
            self._solve = self._cholmod(matrix)
        elif self.backend == "cholespy":
            import cholespy

            # its own copies: cholespy aborts on arrays that view a larger one (a frame's slice)
            solver = cholespy.CholeskySolverD(matrix.shape[0], matrix.indptr.copy(), matrix.indices.copy(),
                                              matrix.data.copy(), cholespy.MatrixType.CSC)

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
        from sksparse.cholmod import CholmodNotPositiveDefiniteError

        if self._numeric is None:
            self._numeric = self.shared.analysis(matrix).copy()
        try:
            self._numeric.cholesky_inplace(matrix)
        except CholmodNotPositiveDefiniteError as error:
            raise ConvergenceError(f"newton: the damped system is not positive definite ({error})") from error
        return self._numeric


def factorisation(system: VertexSystem, backend: str) -> Factorisation:
    """One per vertex-system layout and backend: the symbolic analysis is made once for it."""
    cache = system.__dict__.setdefault("factorisations", {})
    return cache.setdefault(backend, Factorisation(backend))


# ------------------------------------------------------------------ a cheap start
PRESTART_ITERATIONS = 20
"""Projection iterations (the coupled global step, Anderson over 5 steps) run on the frames before
their first Newton step, where no effect moves faces (pin, contact) and the pattern has at least
PRESTART_FACES faces: at 10,000 faces (~3 ms an iteration and frame) they take the perturbed
Miura-ori from 2.7e-4 of the sheet to 1e-6 and the mid-fold grid from 8.7e-2 to 7e-5, so the first
factorisation starts nearer closure (benchmarks/exact.py: the mid-fold grid 24 -> 12 frame
factorisations). With the root face held in them instead (put back after every step) they closed
10x less and the 1,024-face grid's mid-fold Newton stalled at 2e-4 after 20 of them."""
PRESTART_ANDERSON = 5
PRESTART_FACES = 1_000
"""Below this the projection saves no factorisation (100 faces: the same iterations) and only
moves the closed state: the sheet drifts a little along its mechanism in them (the rms move from
the start up to 20 % larger on the perturbed Miura-ori, 0.4-18 % smaller on the mid-fold starts)."""


def projected_start(pattern: CreasePattern, poses: Poses, root: int, angles: np.ndarray,
                    iterations: int | None = None) -> tuple[Poses, np.ndarray, np.ndarray]:
    """The frames after `iterations` projection steps, each moved rigidly so its root face is where
    it started (the gauge), which frames took them (N,), and the frames' fold angles (N, K): a
    frame keeps its own start where the projection is not finite or carries a crease past flat
    (its fold `angles`, followed continuously), so no crease is folded through and a NaN start is
    still refused."""
    from origami_anim.solvers import projection

    iterations = PRESTART_ITERATIONS if iterations is None else iterations
    state = projection.ProjectionState(pattern, poses, "laplacian")
    for _ in range(iterations):
        projection.projection_step(state, anderson=PRESTART_ANDERSON)
    moved = state.poses()
    turn = quat_multiply(poses.rot[:, root], quat_conjugate(moved.rot[:, root]))[:, None]  # (N, 1, 4)
    rot = quat_normalize(quat_multiply(turn, moved.rot))
    pos = poses.pos[:, root:root + 1] + quat_rotate(turn, moved.pos - moved.pos[:, root:root + 1])
    rot[:, root], pos[:, root] = poses.rot[:, root], poses.pos[:, root]  # exactly, not to rounding
    with np.errstate(invalid="ignore"):
        after = angles + _wrap(kinematics.fold_angles(pattern, Poses(rot, pos), np.sign(angles)) - angles)
        through = ((np.abs(after) > np.pi + FLAT_SLACK) & (np.abs(after) > np.abs(angles))).any(axis=1)
    took = np.isfinite(rot).all(axis=(1, 2)) & np.isfinite(pos).all(axis=(1, 2)) & ~through
    keep = took[:, None, None]
    return (Poses(np.where(keep, rot, poses.rot), np.where(keep, pos, poses.pos)), took,
            np.where(took[:, None], after, angles))


# ------------------------------------------------------------------ state
class NewtonState:
    """Face poses of N frames, each crease's continuous fold angle, per-frame damping."""

    def __init__(self, pattern: CreasePattern, poses: Poses, root: int = 0, sides=None, backend: str | None = None,
                 holdable=None, prestart: bool = False):
        """`sides` (K,) or (N, K): each crease's side (flat folds start on it); `holdable` (K,):
        the creases a step may hold flat (by default those near flat on these frames); `prestart`:
        the frames start from `projected_start` (where no effect moves faces)."""
        self.pattern = pattern
        self.root = root
        self.rot = quat_normalize(poses.rot.copy())
        self.pos = poses.pos.copy()
        n = len(self.rot)
        hint = kinematics.assignment_signs(pattern) if sides is None else np.sign(sides)
        self.angles = kinematics.fold_angles(pattern, Poses(self.rot, self.pos), hint)  # (N, K) within [-pi, pi]
        self.prestarted = np.zeros(n, dtype=bool)  # frames that started from the projection's iterations
        self.chordless = np.zeros(n, dtype=bool)  # frames whose chord step was refused once: full steps only
        if prestart and PRESTART_ITERATIONS > 0 and pattern.n_faces >= PRESTART_FACES:
            start, self.prestarted, self.angles = projected_start(pattern, Poses(self.rot, self.pos), root, self.angles)
            self.rot, self.pos = start.rot, start.pos
        self.damping = np.full(n, initial_damping(pattern))
        self.backend = backend or best_backend()
        holdable = holdable_creases(self.angles) if holdable is None else np.asarray(holdable, dtype=bool)
        # one frame's layouts: each frame factorises its own matrix, on the layout's one analysis,
        # so a step factorises only the frames still open
        self.system = vertex_system(pattern, 1, holdable)  # with room for the holds: a step that holds creases
        # a step that holds none (most) solves the sparser layout without the holds' attachments
        self.free_system = vertex_system(pattern, 1, np.zeros_like(holdable)) if holdable.any() else self.system
        self.factors = [FrameFactor(factorisation(self.system, self.backend)) for _ in range(n)]
        self.free_factors = ([FrameFactor(factorisation(self.free_system, self.backend)) for _ in range(n)]
                             if self.free_system is not self.system else list(self.factors))
        self.linear = None  # the last factorised system
        self.held_count = 0  # crease-frames held flat so far
        self.shortened = 0  # steps shortened so no crease folds through
        self.factorisations = 0  # numeric factorisations of the vertex system, one a frame
        self.halved = 0  # frame steps that raised the energy and were halved until they did not
        self.refused = 0  # frame steps refused (energy up or a crease through) and retried damped
        self.accelerated = 0  # frame steps taken with their geodesic acceleration
        self.chords = 0  # frame steps taken on the frame's previous factor (`_chord_steps`), no factorisation
        self._corners = None
        self.fixed = None  # faces a step leaves where they are besides the root (the pin effect)

    COUNTERS = ("held_count", "shortened", "factorisations", "halved", "refused", "accelerated", "chords")
    PER_FRAME = ("rot", "pos", "angles", "damping", "prestarted", "chordless")

    @property
    def factor(self):
        """The first frame's factor (a one-frame state's: effects/contact_barrier.py wraps it)."""
        return self.factors[0]

    @factor.setter
    def factor(self, value):
        self.factors[0] = value

    @property
    def free_factor(self):
        return self.free_factors[0]

    @free_factor.setter
    def free_factor(self, value):
        self.free_factors[0] = value

    def subset(self, frames: np.ndarray) -> "NewtonState":
        """The state of these frames only (their factors shared), for `absorb` to take back."""
        part = copy.copy(self)
        for name in self.PER_FRAME:
            setattr(part, name, getattr(self, name)[frames])
        part._corners = self.corners()[frames]
        part.factors = [self.factors[k] for k in frames]
        part.free_factors = [self.free_factors[k] for k in frames]
        for name in self.COUNTERS:
            setattr(part, name, 0)
        return part

    def absorb(self, part: "NewtonState", frames: np.ndarray) -> None:
        for name in self.PER_FRAME:
            values = getattr(self, name).copy()
            values[frames] = getattr(part, name)
            setattr(self, name, values)
        corners = self.corners().copy()
        corners[frames] = part.corners()
        self._corners = corners
        for name in self.COUNTERS:
            setattr(self, name, getattr(self, name) + getattr(part, name))
        self.linear = part.linear

    def poses(self) -> Poses:
        return Poses(self.rot.copy(), self.pos.copy())

    def corners(self) -> np.ndarray:
        if self._corners is None:
            self._corners = corners_of(self.pattern, self.rot, self.pos)
        return self._corners


def corners_of(pattern, rot, pos) -> np.ndarray:
    f = pattern.face_of_corner
    return pos[:, f] + quat_rotate(rot[:, f], pattern.corner_local)


def energy(pattern: CreasePattern, corners: np.ndarray) -> np.ndarray:
    """E per frame, (N,): one compiled pass (`_residual_terms`)."""
    return _residual_terms(pattern, corners)[0]


def _residual_terms(pattern: CreasePattern, values: np.ndarray, arms: np.ndarray | None = None):
    """For per-corner `values` (N, C, 3) (corners, or any field on them), rho_c = v_c - mean over
    v's copies: sum |rho|^2 per frame (N,) and, with `arms`, each face's g_f = [sum rho_c,
    sum a_c x rho_c] (N, F, 6) (else None): rho_c = r_c - x_v for corners, x_v its vertex's mean (the
    best vertex for these poses). One compiled pass for what took eight whole-array passes."""
    n = len(values)
    out = np.zeros(n)
    grad = np.zeros((n, pattern.n_faces if arms is not None else 0, 6))
    _residual_pass(np.ascontiguousarray(values, dtype=float),
                   np.ascontiguousarray(arms) if arms is not None else np.zeros((0, 0, 3)),
                   pattern.face_of_corner, pattern.vertex_of_corner, pattern.copy_count, out, grad)
    return out, (grad if arms is not None else None)


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _residual_pass(values, arms, face_of_corner, vertex_of_corner, copy_count, energy_out, grad):
    n, c_count = values.shape[0], values.shape[1]
    means = np.zeros((copy_count.shape[0], 3))
    gradient = arms.shape[0] > 0
    for k in range(n):
        means[:] = 0.0
        for c in range(c_count):
            v = vertex_of_corner[c]
            for i in range(3):
                means[v, i] += values[k, c, i]
        for v in range(means.shape[0]):
            w = 1.0 / max(copy_count[v], 1)
            for i in range(3):
                means[v, i] *= w
        total = 0.0
        for c in range(c_count):
            v = vertex_of_corner[c]
            rx = values[k, c, 0] - means[v, 0]
            ry = values[k, c, 1] - means[v, 1]
            rz = values[k, c, 2] - means[v, 2]
            total += rx * rx + ry * ry + rz * rz
            if gradient:
                f = face_of_corner[c]
                ax, ay, az = arms[k, c, 0], arms[k, c, 1], arms[k, c, 2]
                grad[k, f, 0] += rx
                grad[k, f, 1] += ry
                grad[k, f, 2] += rz
                grad[k, f, 3] += ay * rz - az * ry
                grad[k, f, 4] += az * rx - ax * rz
                grad[k, f, 5] += ax * ry - ay * rx
        energy_out[k] = total


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _moved_linearly(corners, arms, delta, face_of_corner, curve, out):
    """Per corner: `out` = corners + dp_f + w_f x a_c (curve false: the step's linear
    model), or w_f x (w_f x a_c) (curve true: its second-order term, the geodesic acceleration's)."""
    for k in range(corners.shape[0]):
        for c in range(corners.shape[1]):
            f = face_of_corner[c]
            wx, wy, wz = delta[k, f, 3], delta[k, f, 4], delta[k, f, 5]
            ax, ay, az = arms[k, c, 0], arms[k, c, 1], arms[k, c, 2]
            tx, ty, tz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax  # w x a
            if curve:
                out[k, c, 0] = wy * tz - wz * ty
                out[k, c, 1] = wz * tx - wx * tz
                out[k, c, 2] = wx * ty - wy * tx
            else:
                out[k, c, 0] = corners[k, c, 0] + delta[k, f, 0] + tx
                out[k, c, 1] = corners[k, c, 1] + delta[k, f, 1] + ty
                out[k, c, 2] = corners[k, c, 2] + delta[k, f, 2] + tz


# ------------------------------------------------------------------ one step
class Linearisation:
    """One factorised system's face parts, a list with one array per frame (each frame's factor
    owns its own, `_frame_buffers`): each face's inverse block K_f (F, 6, 6), its attachments'
    maps A (F, 3A, 6) (B_c = [I, -[a_c]x] for corners, holds' rows after) and P = A K (F, 3A, 6),
    and the holds it was made with."""

    def __init__(self, inverse, corner_maps, projected):
        self.inverse, self.corner_maps = inverse, corner_maps
        self.hold = None  # the held creases' (blocks, right-hand sides), if any
        self.projected = projected  # P = A K


def newton_step(state: NewtonState, active=None) -> None:
    """One Levenberg-Marquardt step on all frames (or the `active` ones), in place: a frame whose
    step is refused (the energy would rise, or a crease fold through) tries again at once with
    ten times the damping, up to TRIES times, so an iteration is one kept step where one exists."""
    pending = np.ones(len(state.rot), dtype=bool) if active is None else np.asarray(active, dtype=bool).copy()
    pending &= ~_chord_steps(state, pending)
    for _ in range(TRIES):
        if not pending.any():
            return
        pending = _try_step(state, pending)


CHORD_GAP = 5e-8
"""A frame whose worst gap is at most this (times the sheet's size) first tries a chord step: the
step of its previous factor (`FrameFactor.faces`) for the current gradient, two solves and no
factorisation. Near closure the Hessian barely moves; further out a stale factor's near-null
directions (the mechanism's, under a damping of 1e-10) carry the gradient far off: on the
1,024-face grid from gaps of 1e-6..4e-5 the chord step raised the energy 1e4-1e9 times, on the
Miura-ori from 2.5e-9 it removed 99.9 % of it."""
CHORD_GAIN = 0.1
"""A chord step is kept where it leaves at most this share of the frame's energy (and folds no
crease through); otherwise the frame takes a full step in the same iteration, and full steps only
after it (`NewtonState.chordless`: on the 10,000-face grid every chord step was refused)."""


def _chord_steps(state: NewtonState, pending: np.ndarray) -> np.ndarray:
    """The `pending` frames near closure that took a chord step (their iteration done), (N,)."""
    pattern = state.pattern
    ready = np.array([getattr(factor, "faces", None) is not None for factor in state.free_factors]) & ~state.chordless
    if state.fixed is not None or getattr(state, "vertices", None) is not None or not (pending & ready).any():
        return np.zeros(len(pending), dtype=bool)  # pinned faces, contact's held vertices: full steps only
    floor = pattern.n_corners * (ROUNDING * pattern.sheet_size) ** 2  # closed to rounding: stays put
    gaps = worst_gaps(state)
    chord = pending & ready & ~state.chordless & (gaps <= CHORD_GAP * pattern.sheet_size)
    chord &= energy(pattern, state.corners()) > floor
    if not chord.any():
        return chord
    frames = np.flatnonzero(chord)
    part = state.subset(frames)
    linear = state.linear
    kept = _chord_step(part, floor)
    state.absorb(part, frames)
    state.linear = linear
    # a refused chord step means the frame's free directions turn too far between steps (a grid's
    # many, not the Miura-ori's one): the frame takes full steps from now on
    state.chordless[frames[~kept]] = True
    out = np.zeros(len(pending), dtype=bool)
    out[frames[kept]] = True
    return out


def _chord_step(state: NewtonState, floor: float) -> np.ndarray:
    """Each frame's step on its previous factor, kept (in place) where it leaves at most CHORD_GAIN
    of the energy and folds no crease through; returns which were kept (N,)."""
    pattern = state.pattern
    corners = state.corners()
    arms = corners - state.pos[:, pattern.face_of_corner]
    before, grad = _residual_terms(pattern, corners, arms)
    factors = state.free_factors
    linear = _made_with(factors)
    linear.system, linear.factors, linear.factor = state.free_system, factors, factors[0]
    state.linear = linear
    state.slack = _slack(state)
    delta = _step(state, grad)
    trial = _trial(state, delta)
    after = energy(pattern, trial[3])
    keep = ((after <= CHORD_GAIN * before) | (after <= floor)) & np.isfinite(after) & ~_crossed(state, trial).any(axis=1)
    rot, pos, angles, corners_after = trial
    state.rot = np.where(keep[:, None, None], rot, state.rot)
    state.pos = np.where(keep[:, None, None], pos, state.pos)
    state.angles = np.where(keep[:, None], angles, state.angles)
    state._corners = np.where(keep[:, None, None], corners_after, corners)
    state.chords += int(keep.sum())
    return keep


def _made_with(factors) -> "Linearisation":
    """The face parts the `factors` were made with, one frame each (their own arrays, no copy: at
    10,000 faces a copy of 4 frames' parts, 58 MB, took 8-44 ms)."""
    return Linearisation(*([factor.faces[i] for factor in factors] for i in range(3)))


def _on_frames(state: NewtonState, frames: np.ndarray, step) -> np.ndarray:
    """`step` (a state -> refused (n,) function) run on a subset of the frames, the rest untouched."""
    part = state.subset(frames)
    refused = step(part)
    state.absorb(part, frames)
    out = np.zeros(len(state.rot), dtype=bool)
    out[frames] = refused
    return out


def _try_step(state: NewtonState, active: np.ndarray) -> np.ndarray:
    """One Levenberg-Marquardt step of the `active` frames; returns those whose step was refused.
    Only those frames are assembled and factorised (a state of them alone, `NewtonState.subset`).

    Every step here factorises its system anew (values only: the symbolic analysis is the
    pattern's). A frame's previous factor serves only near closure (`_chord_steps`, before this):
    further out a mechanism's near-null directions turn with the step, and the stale factor's tiny
    damping there carries the gradient far off."""
    if not active.all():
        return _on_frames(state, np.flatnonzero(active), lambda part: _try_step(part, np.ones(len(part.rot), bool)))
    pattern = state.pattern
    corners = state.corners()
    arms = corners - state.pos[:, pattern.face_of_corner]  # (N, C, 3): R_f l_c
    before, grad = _residual_terms(pattern, corners, arms)
    if not np.isfinite(before).all():
        raise ConvergenceError(f"newton: frame {', '.join(map(str, np.flatnonzero(~np.isfinite(before))[:5]))} has a "
                               "face pose that is not finite (NaN/Inf): nothing to close from")
    floor = pattern.n_corners * (ROUNDING * pattern.sheet_size) ** 2  # closed to rounding
    open_ = before > floor  # a closed frame stays put: its step would be rounding over damping
    if not open_.any():
        return open_
    if not open_.all():
        return _try_step(state, open_)
    state.slack = _slack(state)
    held = np.zeros(state.angles.shape, dtype=bool)
    holdable = np.zeros(state.angles.shape[1], dtype=bool)
    holdable[state.system.hold_creases] = True
    for _ in range(HOLD_ROUNDS):
        _linearise(state, arms, held)
        delta = _step(state, grad)
        trial = _trial(state, delta)
        more = _crossed(state, trial) & holdable & ~held
        if not more.any():
            break
        held |= more  # solve again with those creases held flat too
        state.held_count += int(more.sum())
    if GEODESIC and state.linear.hold is None:
        delta, trial = _accelerated(state, arms, delta, trial)
    delta, trial = _shorten(state, delta, trial)
    after = energy(pattern, trial[3])
    delta, trial, after, overshot = _backtrack(state, delta, trial, before, after, floor, active)
    rot, pos, angles, corners_after = trial
    keep = ((after <= before) | (after <= floor)) & np.isfinite(after)
    keep &= ~_crossed(state, trial).any(axis=1)
    keep &= active
    state.rot = np.where(keep[:, None, None], rot, state.rot)
    state.pos = np.where(keep[:, None, None], pos, state.pos)
    state.angles = np.where(keep[:, None], angles, state.angles)
    state._corners = np.where(keep[:, None, None], corners_after, corners)
    grow = ~keep & active
    state.refused += int(grow.sum())
    removed, promised = _gain(state, corners, arms, delta, before, after)
    poor = removed < GAIN_LOW * promised
    shrink = np.where(overshot | poor, 0.1, 10.0)  # a step that had to be shortened, or fell short: more damping next
    state.damping = np.clip(np.where(keep, state.damping / shrink, np.where(grow, state.damping * 10.0, state.damping)),
                            MIN_DAMPING, MAX_DAMPING)
    return grow & (state.damping < MAX_DAMPING)


GEODESIC = True
"""Steps that hold no crease add their geodesic acceleration (`_accelerated`): one more solve with
the same factor. On the 10,000-face cases (benchmarks/exact.py) the grid's mid-fold in-betweens
closed in 7 iterations instead of 13, the perturbed grid in 4 instead of 5, the mid-fold Miura-ori
in 4 instead of 5; the perturbed Miura-ori kept its 3."""
ACCELERATION_RATIO = 0.75
"""The acceleration is kept where 2 |d2| / |d| is at most this (Transtrum and Sethna's alpha): a
larger correction means the step's quadratic model does not hold there."""


def _accelerated(state: NewtonState, arms, delta, trial):
    """The step plus its geodesic acceleration (Transtrum and Sethna 2012): the second-order term
    of the corners along the step, c'' = w x (w x a_c) (a face turned on the left by exp(t w)),
    solved with the same factor, d2 = -1/2 H^-1 J^T c''; kept per frame where
    2 |d2| / |d| <= ACCELERATION_RATIO and it folds no crease through that the plain step did not."""
    pattern = state.pattern
    curve = np.empty(arms.shape)
    _moved_linearly(arms, arms, np.ascontiguousarray(delta), pattern.face_of_corner, True, curve)
    # its part the vertices cannot take up (c'' - mean_v), as a gradient
    second = 0.5 * _step(state, _residual_terms(pattern, curve, arms)[1])
    ratio = 2.0 * np.linalg.norm(second.reshape(len(delta), -1), axis=1) / np.maximum(
        np.linalg.norm(delta.reshape(len(delta), -1), axis=1), np.finfo(float).tiny)
    use = ratio <= ACCELERATION_RATIO
    if not use.any():
        return delta, trial
    faster = delta + np.where(use[:, None, None], second, 0.0)
    faster_trial = _trial(state, faster)
    use &= ~(_crossed(state, faster_trial) & ~_crossed(state, trial)).any(axis=1)
    pick = lambda a, b: np.where(use.reshape((-1,) + (1,) * (a.ndim - 1)), b, a)  # noqa: E731
    state.accelerated += int(use.sum())
    return pick(delta, faster), tuple(pick(a, b) for a, b in zip(trial, faster_trial))


def _gain(state: NewtonState, corners, arms, delta, before, after) -> np.ndarray:
    """(N,) the energy a step removed, and what its linear model (corners moved by dp_f + w_f x a_c,
    vertices to their means) said it would: near each other where the model holds."""
    predicted = np.empty(corners.shape)
    _moved_linearly(corners, arms, np.ascontiguousarray(delta), state.pattern.face_of_corner, False, predicted)
    return before - after, before - energy(state.pattern, predicted)


def _backtrack(state, delta, trial, before, after, floor, active):
    """Frames whose full step raised the energy: the step halved (HALVINGS times at most) until it
    lowers it, without a new factorisation; `overshot` (N,) marks them (their damping then grows)."""
    overshot = active & ~((after <= before) | (after <= floor)) & ~_crossed(state, trial).any(axis=1)
    scale = np.ones(len(delta))
    for _ in range(HALVINGS if overshot.any() else 0):
        scale = np.where(overshot & ~(after <= before), scale * 0.5, scale)
        shorter = _trial(state, delta, scale)
        lower = energy(state.pattern, shorter[3])
        better = (scale < 1) & (lower < after) & ~_crossed(state, shorter).any(axis=1)
        trial = tuple(np.where(better.reshape((-1,) + (1,) * (a.ndim - 1)), b, a) for a, b in zip(trial, shorter))
        after = np.where(better, lower, after)
        if (after[overshot] <= before[overshot]).all():
            break
    delta = delta * np.where(after <= before, scale, 1.0)[:, None, None]
    state.halved += int((overshot & (after <= before)).sum())
    return delta, trial, after, overshot


def _linearise(state: NewtonState, arms: np.ndarray, held: np.ndarray) -> None:
    """Assemble and factorise the damped vertex system at these arms (faces eliminated), with the
    `held` (N, K) creases' hold rows.

    Full system in (delta_f, dx): a face's coupling to an attachment a is H_fa = -A_a^T, with
    A_c = B_c for a corner and A_q = -w^2 n j^T for a hold's wing; eliminating the faces leaves
    S = D - sum_f A K_f A^T over pairs of f's attachments, D = copies (1 + lambda) on the diagonal
    plus w^2 n n^T at each hold's wing."""
    holds = _holds(state, held)
    pattern = state.pattern
    system, factors = (state.system, state.factors) if holds is not None else (state.free_system, state.free_factors)
    n, f = len(arms), pattern.n_faces
    table, real = pattern.padded_face_corners
    hold_hess = np.zeros((0, 0, 6, 6))
    if holds is not None:
        frame, face, slot, j, normal, w2 = (holds[k] for k in ("frame", "face", "slot", "j", "n", "w2"))
        hold_hess = np.zeros((n, f, 6, 6))
        np.add.at(hold_hess, (frame, face), w2[:, None, None] * j[:, :, None] * j[:, None, :])  # H_f += w^2 j j^T
        hold_rows = -w2[:, None, None] * normal[:, :, None] * j[:, None, :]
        extra = w2[:, None, None] * normal[:, :, None] * normal[:, None, :]
    still = np.zeros(f, dtype=bool)  # faces a step leaves where they are: the root (the gauge), pinned faces
    still[state.root] = True
    if state.fixed is not None:
        still[state.fixed] = True
    diagonal = np.repeat(pattern.copy_count.astype(float), 3)[None] * (1.0 + state.damping[:, None])
    arms = arms[:, table]
    parts = []
    for k, factor in enumerate(factors):  # each frame into its own factor's arrays
        data, maps, inverse, projected = _frame_buffers(factor, system, f, holds is not None)
        if holds is not None:
            mine = frame == k
            maps[face[mine], slot[mine]] = hold_rows[mine]
        maps = maps.reshape(f, -1, 6)
        _eliminate_faces(arms[k:k + 1], real, hold_hess[k:k + 1], state.damping[k:k + 1], still, system.block_slots,
                         system.diagonal_slots, diagonal[k:k + 1], system.nnz, data, maps[None], inverse[None],
                         projected[None])
        if holds is not None:
            np.add.at(data, system.block_slots[face[mine], slot[mine], slot[mine]], extra[mine])
        if not np.isfinite(data.sum()):
            raise ConvergenceError("newton: a face's damped block is singular or not finite")
        factor.factorise(system.matrix(data))
        factor.faces = None if holds is not None else (inverse, maps, projected)
        parts.append((inverse, maps, projected))
    linear = Linearisation(*([p[i] for p in parts] for i in range(3)))
    linear.hold = holds
    linear.system, linear.factors, linear.factor = system, factors, factors[0]
    state.factorisations += n
    state.linear = linear


def _frame_buffers(factor, system: VertexSystem, f: int, holds: bool):
    """One frame's linearisation arrays, its `factor`'s own, made at its first linearisation and
    refilled at every later one (a factor's parts are only ever those of its last factorisation):
    the matrix's values (zeros), the maps (F, A, 3, 6; zeros but for the corners' B_c entries,
    which the kernel writes), K and P. Fresh arrays cost their first touch: at 10,000 faces 70 of
    the elimination's 100 ms for 4 frames, up to 200 ms on a loaded machine."""
    kept = getattr(factor, "parts", None)
    if kept is None or kept[1].shape[:2] != (f, system.attached.shape[1]) or len(kept[0]) != system.nnz:
        maps = np.zeros((f, system.attached.shape[1], 3, 6))
        kept = (np.zeros(system.nnz), maps, np.empty((f, 6, 6)), np.empty((f, maps.shape[1] * 3, 6)))
        factor.parts = kept
        return kept
    kept[0][:] = 0.0
    if holds:
        kept[1][:] = 0.0  # its hold rows are written anew
    return kept


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _eliminate_faces(arms, real, hold_hess, damping, still, block_slots, diagonal_slots, diagonal, nnz, data, maps,
                     inverse, projected):
    """Per frame and face, from its corners' arms a_c (N, F, S, 3; `real` (F, S) marks the corners):
    B_c = [I, -[a_c]x] into `maps` (its hold rows, if any, written already), H_f = sum B_c^T B_c
    (+ `hold_hess`, when it has frames), damped (lambda + 1e-12 times the mean diagonal of its
    translation and of its rotation block, each as a multiple of I: the same in any world frame),
    K_f = H_f^-1 (by Cholesky; zero for the `still` faces: the root, the gauge, and pinned ones),
    P = A K_f, and the Schur complement's blocks -P A^T added into `data` (the layout's values,
    zeros on entry) at each attachment pair's slots, with the (N, 3V) `diagonal`."""
    n, f, rows = maps.shape[0], maps.shape[1], maps.shape[2]
    corners, slots = arms.shape[2], rows // 3
    low = np.empty((6, 6))
    hess = np.empty((6, 6))
    for k in range(n):
        base = k * nnz
        for s in range(diagonal_slots.shape[0]):
            data[base + diagonal_slots[s]] += diagonal[k, s]
        for face in range(f):
            hess[:] = 0.0
            for c in range(corners):
                if not real[face, c]:
                    continue
                x, y, z = arms[k, face, c, 0], arms[k, face, c, 1], arms[k, face, c, 2]
                block = maps[k, face, 3 * c:3 * c + 3]
                for i in range(3):
                    block[i, i] = 1.0
                block[0, 4], block[0, 5] = z, -y  # -[a]x
                block[1, 3], block[1, 5] = -z, x
                block[2, 3], block[2, 4] = y, -x
                for i in range(6):
                    for j in range(6):
                        hess[i, j] += block[0, i] * block[0, j] + block[1, i] * block[1, j] + block[2, i] * block[2, j]
            if hold_hess.shape[0] > 0:
                hess += hold_hess[k, face]
            inv = inverse[k, face]
            if still[face]:
                inv[:] = 0.0
            else:
                lam = damping[k] + 1e-12
                move = lam * (hess[0, 0] + hess[1, 1] + hess[2, 2]) / 3.0
                turn = lam * (hess[3, 3] + hess[4, 4] + hess[5, 5]) / 3.0
                for i in range(3):
                    hess[i, i] += move
                    hess[i + 3, i + 3] += turn
                _spd_inverse(hess, low, inv)
            for r in range(rows):
                for c in range(6):
                    acc = 0.0
                    for t in range(6):
                        acc += maps[k, face, r, t] * inv[t, c]
                    projected[k, face, r, c] = acc
            for a in range(slots):  # the pair (a, b), b >= a, and its transpose (b, a): S is symmetric
                for b in range(a, slots):
                    if block_slots[face, a, b, 0, 0] < 0:
                        continue
                    for i in range(3):
                        for j in range(3):
                            acc = 0.0
                            for t in range(6):
                                acc += projected[k, face, 3 * a + i, t] * maps[k, face, 3 * b + j, t]
                            data[base + block_slots[face, a, b, i, j]] -= acc
                            if b != a:
                                data[base + block_slots[face, b, a, j, i]] -= acc


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _spd_inverse(m, low, out):
    """out = m^-1 for a symmetric positive definite 6 x 6 m, through its Cholesky factor (`low`,
    scratch); a non-positive pivot gives NaN, which the caller's check reports."""
    size = m.shape[0]
    for j in range(size):
        d = m[j, j]
        for t in range(j):
            d -= low[j, t] * low[j, t]
        d = np.sqrt(d)
        low[j, j] = d
        for i in range(j + 1, size):
            acc = m[i, j]
            for t in range(j):
                acc -= low[i, t] * low[j, t]
            low[i, j] = acc / d
    for j in range(size):  # low <- low^-1, column by column (lower triangular)
        low[j, j] = 1.0 / low[j, j]
        for i in range(j + 1, size):
            acc = 0.0
            for t in range(j, i):
                acc -= low[i, t] * low[t, j]
            low[i, j] = acc / low[i, i]
    for i in range(size):  # out = low^-T low^-1
        for j in range(i, size):
            acc = 0.0
            for t in range(j, size):
                acc += low[t, i] * low[t, j]
            out[i, j] = acc
            out[j, i] = acc


def _holds(state: NewtonState, held: np.ndarray):
    """The hold rows of the `held` (N, K) creases, or None. A crease held flat keeps a corner q of
    each of its faces in the other face's plane: h = w n_f . (x_q - p_f) for face f (normal n_f,
    centroid p_f) and the other face's wing vertex q, linear in f's step and x_q:
    dh = w (j_f . delta_f + n_f . dx_q), j_f = [-n_f, n_f x (x_q - p_f)]: one row per face and
    frame, so the faces are still eliminated one by one, exactly."""
    system = state.system
    on = held[:, system.hold_creases]  # (N, H)
    if not on.any():
        return None
    pattern = state.pattern
    frame, h = np.nonzero(on)
    frame, h, side = np.repeat(frame, 2), np.repeat(h, 2), np.tile([0, 1], len(h))
    face = pattern.crease_faces[system.hold_creases[h], side]
    slot = system.hold_slot[h, side]
    q = system.attached_vertex[face, slot]
    normal = quat_rotate(state.rot[frame, face], np.array([0.0, 0.0, 1.0]))
    reach = _vertex_means(state)[frame, q] - state.pos[frame, face]
    j = np.concatenate([-normal, cross(normal, reach)], axis=-1)
    return {"frame": frame, "face": face, "slot": slot, "q": q, "n": normal, "j": j,
            "h0": np.einsum("mi,mi->m", normal, reach), "w2": np.full(len(h), HOLD_WEIGHT)}


def _step(state: NewtonState, grad: np.ndarray) -> np.ndarray:
    """The step of every face (N, F, 6) [translation, rotation] of the factorised system for `grad`."""
    linear, holds = state.linear, state.linear.hold
    pattern, system = state.pattern, linear.system
    n, f = len(grad), pattern.n_faces
    grad = grad.copy()
    slot_rhs = np.zeros((n, f, system.attached.shape[1], 3))
    if holds is not None:  # g_f += w^2 h0 j_f; g_q = w^2 h0 n
        frame, face, slot = holds["frame"], holds["face"], holds["slot"]
        np.add.at(grad, (frame, face), (holds["w2"] * holds["h0"])[:, None] * holds["j"])
        slot_rhs[frame, face, slot] = -(holds["w2"] * holds["h0"])[:, None] * holds["n"]
    delta = np.empty((n, f, 6))
    for k, factor in enumerate(linear.factors):  # each frame's parts and factor are its own
        rhs = np.zeros((1, pattern.n_vertices, 3))
        _vertex_rhs(linear.projected[k][None], grad[k:k + 1], system.attached, system.attached_vertex,
                    slot_rhs[k:k + 1], rhs)
        dx = factor.solve(rhs.reshape(-1)).reshape(1, -1, 3)
        _face_steps(linear.corner_maps[k][None], linear.inverse[k][None], dx, system.attached, system.attached_vertex,
                    grad[k:k + 1], delta[k:k + 1])
    return delta


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _vertex_rhs(projected, grad, attached, attached_vertex, slot_rhs, out):
    """The vertex system's right-hand side (N, V, 3): over each face's attachments a (to vertex v),
    rhs_v += slot_rhs_a - (A_a K_f g_f), A K being `projected` (N, F, 3A, 6)."""
    n, f, slots = projected.shape[0], projected.shape[1], attached.shape[1]
    for k in range(n):
        for face in range(f):
            for a in range(slots):
                if not attached[face, a]:
                    continue
                v = attached_vertex[face, a]
                for i in range(3):
                    acc = slot_rhs[k, face, a, i]
                    for t in range(6):
                        acc -= projected[k, face, 3 * a + i, t] * grad[k, face, t]
                    out[k, v, i] += acc


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _face_steps(maps, inverse, dx, attached, attached_vertex, grad, out):
    """Each face's step from the vertices': delta_f = K_f (sum_a A_a^T dx_a - g_f), (N, F, 6)."""
    n, f, slots = maps.shape[0], maps.shape[1], attached.shape[1]
    push = np.empty(6)
    for k in range(n):
        for face in range(f):
            for t in range(6):
                push[t] = -grad[k, face, t]
            for a in range(slots):
                if not attached[face, a]:
                    continue
                v = attached_vertex[face, a]
                for i in range(3):
                    x = dx[k, v, i]
                    for t in range(6):
                        push[t] += maps[k, face, 3 * a + i, t] * x
            for r in range(6):
                acc = 0.0
                for t in range(6):
                    acc += inverse[k, face, r, t] * push[t]
                out[k, face, r] = acc


def _vertex_means(state: NewtonState) -> np.ndarray:
    from origami_anim.metrics.gaps import vertex_means

    held = getattr(state, "vertices", None)  # with contact x is held, not the mean (effects/contact_barrier.py)
    return vertex_means(state.pattern, state.corners()) if held is None else held


def _face_gradient(pattern, arms, rho) -> np.ndarray:
    """g_f = sum_c B_c^T rho_c = [sum rho_c, sum a_c x rho_c], (N, F, 6)."""
    return np.concatenate([_face_sums(pattern, rho), _face_sums(pattern, cross(arms, rho))], axis=-1)


def _trial(state: NewtonState, delta: np.ndarray, scale=None):
    """Poses, continuous fold angles and corners after `delta` (times `scale` (N,) per frame):
    one compiled pass (`_moved`) over faces, corners and creases."""
    pattern = state.pattern
    n = len(delta)
    scale = np.ones(n) if scale is None else np.asarray(scale, dtype=float)
    rot, pos = np.empty_like(state.rot), np.empty_like(state.pos)
    raw = np.empty(state.angles.shape)
    corners = np.empty((n, pattern.n_corners, 3))
    left, right = pattern.crease_faces.T
    direction, _ = kinematics.crease_axes(pattern)
    _moved(state.rot, state.pos, np.ascontiguousarray(delta), scale, pattern.corner_local, pattern.face_of_corner,
           left, right, direction, rot, pos, raw, corners)
    angles = state.angles + _wrap(raw - state.angles)
    return rot, pos, angles, corners


@njit(cache=True, error_model="numpy", fastmath=FAST)
def _moved(rot, pos, delta, scale, corner_local, face_of_corner, left, right, direction, rot_out, pos_out, raw,
           corners):
    """For each frame k and face: the pose turned by the rotation vector scale_k * delta[3:] (on
    the left: q' = normalise(exp(w) q)) and moved by scale_k * delta[:3]; then every corner
    (pos + R l_c) and every crease's atan2 fold angle of the two faces' normals about the left
    face's copy of its direction (no flat-side rule: the caller's continuity does that). As
    quat_from_rotvec (its Taylor form below SMALL_ROTATION), quat_multiply, quat_rotate."""
    n, f = rot.shape[0], rot.shape[1]
    for k in range(n):
        s = scale[k]
        for face in range(f):
            vx, vy, vz = s * delta[k, face, 3], s * delta[k, face, 4], s * delta[k, face, 5]
            angle = np.sqrt(vx * vx + vy * vy + vz * vz)
            if angle < SMALL_ROTATION:
                sc = 0.5 - angle * angle / 48.0
            else:
                sc = np.sin(0.5 * angle) / angle
            ax, ay, az, aw = vx * sc, vy * sc, vz * sc, np.cos(0.5 * angle)
            bx, by, bz, bw = rot[k, face, 0], rot[k, face, 1], rot[k, face, 2], rot[k, face, 3]
            qx = aw * bx + ax * bw + ay * bz - az * by
            qy = aw * by - ax * bz + ay * bw + az * bx
            qz = aw * bz + ax * by - ay * bx + az * bw
            qw = aw * bw - ax * bx - ay * by - az * bz
            norm = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            rot_out[k, face, 0], rot_out[k, face, 1] = qx / norm, qy / norm
            rot_out[k, face, 2], rot_out[k, face, 3] = qz / norm, qw / norm
            for i in range(3):
                pos_out[k, face, i] = pos[k, face, i] + s * delta[k, face, i]
        for c in range(face_of_corner.shape[0]):
            face = face_of_corner[c]
            r = _rotated(rot_out[k, face], corner_local[c, 0], corner_local[c, 1], corner_local[c, 2])
            for i in range(3):
                corners[k, c, i] = pos_out[k, face, i] + r[i]
        for e in range(left.shape[0]):
            nl = _rotated(rot_out[k, left[e]], 0.0, 0.0, 1.0)
            nr = _rotated(rot_out[k, right[e]], 0.0, 0.0, 1.0)
            d = _rotated(rot_out[k, left[e]], direction[e, 0], direction[e, 1], direction[e, 2])
            cx = nl[1] * d[2] - nl[2] * d[1]
            cy = nl[2] * d[0] - nl[0] * d[2]
            cz = nl[0] * d[1] - nl[1] * d[0]
            raw[k, e] = np.arctan2(nr[0] * cx + nr[1] * cy + nr[2] * cz, nr[0] * nl[0] + nr[1] * nl[1] + nr[2] * nl[2])


@njit(cache=True, inline="always", error_model="numpy", fastmath=FAST)
def _rotated(q, x, y, z):
    """(x, y, z) turned by the unit quaternion q: v + 2w (u x v) + 2u x (u x v), as quat_rotate."""
    ux, uy, uz, w = q[0], q[1], q[2], q[3]
    tx, ty, tz = 2.0 * (uy * z - uz * y), 2.0 * (uz * x - ux * z), 2.0 * (ux * y - uy * x)
    return (x + w * tx + (uy * tz - uz * ty), y + w * ty + (uz * tx - ux * tz), z + w * tz + (ux * ty - uy * tx))


def _crossed(state: NewtonState, trial) -> np.ndarray:
    """(N, K) creases the trial carries past +-180 degrees by more than the frame's slack, and
    further than they are (one the slack let past while the gap was wide must only come back)."""
    beyond = np.abs(trial[2])
    return (beyond > np.pi + state.slack[:, None]) & (beyond > np.abs(state.angles))


def _slack(state: NewtonState) -> np.ndarray:
    """Radians past flat a frame's creases may go, (N,): FLAT_SLACK, and while the frame's hinges
    are still open, what its worst gap leaves undetermined of a fold (gap / sheet size), at most
    SLACK_LIMIT. A hold keeps a wing at the mean of its copies, not at its own face's copy."""
    gap = gap_stats(state.pattern, state.corners())[0]
    return np.clip(gap / state.pattern.sheet_size, FLAT_SLACK, SLACK_LIMIT)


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


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _face_sums(pattern, per_corner):
    from origami_anim.metrics.gaps import face_sums

    return face_sums(pattern, per_corner)


def worst_gaps(state: NewtonState) -> np.ndarray:
    return gap_stats(state.pattern, state.corners())[0]


def check_converged(state: NewtonState, tolerance: float, first_frame: int = 0) -> None:
    """Raise ConvergenceError naming the frames whose worst gap is still above `tolerance` times the
    sheet's size (so results are the same up to scale)."""
    gaps = worst_gaps(state)
    bad = ~(gaps <= tolerance * state.pattern.sheet_size)
    if bad.any():
        frames = (np.flatnonzero(bad) + first_frame).tolist()
        listed = ", ".join(map(str, frames[:5])) + (", ..." if len(frames) > 5 else "")
        raise ConvergenceError(
            f"correction (spring-hinge/newton): frame {listed} still has a gap of {float(gaps[bad].max()):.3g} "
            f"> tolerance {tolerance:g} x sheet size {state.pattern.sheet_size:.3g} after its iterations (damping reached {float(state.damping[bad].max()):.3g}); "
            "raise iterations (or iterations: {until: gap, max: n}), or use solver: projection")
