"""Contact in the Newton solver: an IPC barrier on its vertex positions and a collision-free line search.

The Newton solver (solvers/newton.py) minimises E = sum |r_c - x_v|^2 over the face poses and the
vertex positions x at once. Those x are exactly the sheet contact keeps free (`effects.contact`:
one point per pattern vertex, the faces' fan triangles over them), and at convergence every copy
r_c sits on its x_v to the solver's tolerance: faces and sheet coincide, so the sheet's guarantee
(no crossing, layers apart) is the faces' too, at a shared vertex as well (two triangles that share
a vertex can only come to cross through a pose where a corner of one touches the other, or an edge
of one touches an edge of the other that shares no vertex with it: a pair the barrier keeps apart).

With contact, x is held explicitly (in the bare solver it is the mean of the copies, eliminated)
and the energy is Psi = E / 2 + kappa B(x), B ipctk's barrier potential (activation distance: the
thickness; it is zero for every pair farther apart than that, so wherever the mechanism lets the
layers lie a thickness apart with every hinge closed, the minimum is E = 0 exactly, as without
contact). Each Levenberg-Marquardt step is newton's own (faces eliminated face by face, the sparse
vertex system, crease holds) with the barrier's gradient and Hessian added on x, then

- a collision-free line search on x: ipctk's `compute_collision_free_stepsize` with AdditiveCCD
  (as `effects.contact` chooses it) of the linear motion x -> x + dx, floor `contact.MIN_SHARE`
  thickness (at most half of the closest pair, see `Contact`), the face steps scaled alike;
- the step kept only where Psi falls (else more damping, as newton does).

- a continuation toward where the frame was headed: Psi also has mu / 2 |x - target|^2, target
  the frame's start before contact stopped any face, mu from PULL shrinking by PULL_DECAY each kept
  step and 0 once below PULL_END, so the frame then closes exactly. Without it a frame closed
  where contact stopped its faces, in whatever branch of the mechanism was nearest: on the Petal
  fold the keys moved by up to 23 (preliminary base) and 38 degrees (petal folded); with it 3.2
  and 14 (`benchmarks/newton_contact.py`), which is what closing with layers T apart costs there
  (the projection solver's unclosed frames moved 3.8 at the last key, with gaps of 1e-3 left).

So every iterate's sheet is reached from the last without crossing. A frame starts from the last
corrected frame's x, moved toward the carried start by `Contact.move` (per-face continuous check):
start free, never cross, frame to frame and within a frame.

Barrier Hessian: the whole (PSD-projected) Hessian, so the vertex system gains a 3 x 3 block for
every two vertices a contact couples, outside the pattern's layout; its symbolic analysis is made
again only when that set of pairs changes (`BarrierFactor`). Only each vertex's own block (which
the layout has, so its analysis is kept) was measured first (`HESSIAN = "diagonal"`,
`benchmarks/newton_contact.py --hessian diagonal`): on the Petal fold's preliminary base the gap
and the barrier then trade back and forth, E stalled near 6e-7 after 40 iterations, while the whole
Hessian closed the same frame to 1e-16 in 25 (a contact pair's relative motion is what the barrier
resists; its diagonal blocks alone see each point pushed against a wall, not against the other).

Other solvers: the projection and dynamics solvers' frames (free sheet, faces off it by their
gaps: 0.28 for the dynamics solvers on the Petal fold after 10 iterations) and the kinematic
solver's (exact, but reached without contact) are closed by `close`: the same barrier Newton
steps, from the free sheet or from the last closed frame toward the kinematic one, so every frame
they store is closed to 1e-10 with its sheet free (`ClosedContactRun`, and `HingeKinematic.store`).
The continuation (PULL) is what lets the dynamics solvers' wide-gap frames close: without it the
Petal fold's last frame stays open (gap 0.059, 27 crossings).

How a closing ends (`settle`). Near a flat stack the closed poses are a singular point of the
mechanism (a hinge gap g is closed by a motion ~ sqrt(g)) and the barrier is cubic near its
activation distance (its force and stiffness vanish there), so the barrier steps creep: on the
2,450-face grid accordion's flat key they went from a gap of 7e-5 to 3e-6 in 50 steps and left the
frame open, while newton's own steps from there close it in two. So:

- `end_game`: newton's own steps (no barrier, no broad phase, no CCD), kept when they close the
  frame with its layers APART T apart and the straight path there passes the barrier steps' line
  search (while the pull is on, within END_MOVE of the sheet); tried every END_EVERY steps;
- `NewtonContact.polish`: with the pull off and the layers apart, the barrier's reach grows to
  1.1 T, so the closed pose newton's steps find (which squeezes the closest pairs by ~0.1 T) keeps
  them about T apart;
- a step that raises Psi is halved (HALVINGS) before it is refused: a refusal costs a new Hessian
  and factorisation, a halving one broad phase;
- a frame newton's own steps can neither close nor halve the gap of within CHECK_STEPS has no
  closed rigid pose near: given up at once, before any barrier step;
- a frame left open (`ClosedContactRun`) keeps the nearer of the closing's pose and the free sheet
  (both free of crossings) and is named in a `ContactWarning`, never passed on silently.

Broad phases (ipctk's): each sheet's pairs within the thickness from a broad phase of its own, each
step's CCD over the step's own swept boxes (inflated by half the floor). Measured in flat stacks
(benchmarks/contact.py): reusing one set of candidates over a ball of 2 thicknesses around the
frame's start held ~100x the pairs actually within T, and reading them cost more than building.
"""
from __future__ import annotations

import warnings

import ipctk
import numpy as np
from scipy import sparse

from origami_anim.effects.contact import MIN_SHARE, Contact, ContactRun, rigid_motions
from origami_anim.errors import ConvergenceError, CorrectionError, OrigamiWarning
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.rotations import matrix_to_quat

STIFFNESS = 1.0
"""kappa times thickness^2: the barrier's weight against the gap energy (B ~ thickness^4). Where the
mechanism cannot lie a thickness apart with its hinges closed, the gap it opens grows with this."""

PULL = 1e-2
PULL_DECAY = 0.3
PULL_END = 1e-9
"""A continuation toward the frame's start (before contact stopped it): mu / 2 |x - target|^2 with
mu from PULL, times PULL_DECAY each kept step, 0 below PULL_END (the frame then closes exactly)."""

HESSIAN = "full"
"""How the barrier's Hessian enters the vertex system: "full" (contact pairs coupled, a new symbolic
analysis when the pairs change) or "diagonal" (each vertex's own 3 x 3 block, the layout's pattern)."""

PROJECTION = "CLAMP"
"""How ipctk makes each pair's barrier Hessian positive semi-definite (ABS and NONE measured on the
2,450-face grid's flat key: gaps of 1.3e-5 and 4e-2 left where CLAMP left 3e-7)."""

CLOSING_STEPS = 60
"""Barrier Newton steps at most that close a frame another solver corrected (`close`)."""

CLOSED = 1e-10
"""A frame closes when its worst gap is below this times the sheet's size (newton's tolerance is 1e-9)."""

UNCLOSED = 1e-9
"""A frame whose worst gap stays above this times the sheet's size after `close` keeps its free sheet ..."""

UNCLOSED_SHARE = 1e-6
"""... and above this share of the thickness: below it the faces lie on their free sheet a million
times closer than any two layers may. A square grid's frames that fold one line while its crossing
line is flat sit at a singular point of the mechanism, where the steps creep: BoxPleatPyramid's
first in-between stops at a worst gap of 4.4e-9 (2.2e-9 of its sheet, T = 0.01), every further
step kept and refused in turn without changing it."""

STALL_STEPS = 5
STALL_SHARE = 0.99
"""`settle` stops a frame whose worst gap is acceptable (`NewtonContact.acceptable`) but fell by less
than 1 - STALL_SHARE over the last STALL_STEPS steps (it would creep on to CLOSING_STEPS)."""

APART = 0.9
"""... and no two layers closer than this share of the thickness (the barrier's own minimum is at 1)."""

LINE_SHARE = 0.9
"""Share of the collision-free step size taken when the check clips the step (stays off the floor)."""

HALVINGS = 2
"""Halvings of a step that raised Psi, tried before the step is refused (a refused step costs a new
barrier Hessian and factorisation; a halving one broad phase and potential), once the pull is off:
while it is on, each kept step shrinks it, and halved steps let it fade before the frame got where
it was headed (the Petal fold's preliminary base moved 12.9 degrees, newton, against 3.6)."""

POLISH_START = 0.98
POLISH_REACH = 1.1
"""The end game: once the pull is off and no two layers are closer than POLISH_START thicknesses,
the barrier's activation distance grows to POLISH_REACH thicknesses, so the closed pose newton's
own steps then find (`end_game`), which squeezes the closest pairs by ~0.1 T near a flat stack,
keeps them about T apart (with the reach at T they ended at 0.89 T, below APART, and the frame
was left to the barrier's creep: on the 2,450-face grid accordion's flat key 3-15 % a step)."""


class NewtonContact:
    """Contact over one run's frames for the Newton solver: the last corrected sheet, this frame's x."""

    def __init__(self, contact: Contact, stiffness: float = STIFFNESS, start_orders=()):
        self.contact = contact
        self.start_orders = start_orders  # the first key's stated face orders (a flat folded start)
        self.kappa = stiffness / contact.thickness ** 2
        self.reach = contact.thickness  # the barrier's activation distance this frame (POLISH_REACH T in the end game)
        self.barrier = ipctk.BarrierPotential(self.reach, self.kappa)
        self.previous: np.ndarray | None = None  # the last corrected frame's x (V, 3)
        self.x: np.ndarray | None = None  # this frame's x (V, 3), free of crossings
        self.target: np.ndarray | None = None  # this frame's start's x, before contact stopped it
        self.mu = 0.0
        self._found = {}  # pairs within reach per sheet array (`collisions`)
        self._derivatives = None  # (x, the barrier's gradient and Hessian there)
        self.refused = False
        self.sides = None  # each crease's side on the last corrected frame
        self.steps = 0  # kept steps (for the benchmark)
        self.end_games = 0  # `end_game` tries, and those that closed the frame
        self.finished = 0
        self.given_up = 0  # frames `settle` gave up (no closed rigid pose near)
        self.why = ""  # why `settle` stopped short of closing the last frame
        self.end_why = ""  # why the last `end_game` did not finish it
        self.ends_by_newton = False  # `settle` may finish frames by newton's own steps (`end_game`)
        self.clipped = 0  # steps the collision-free line search shortened
        self.halved = 0  # steps kept halved (they raised Psi at full length)

    # ------------------------------------------------------------ a frame
    def begin(self, state, here: bool = False) -> None:
        """A one-frame Newton state placed where contact lets it start; its x from then on is held here.
        `here`: the state's own sheet is free and was reached without crossing (the caller's word)."""
        if len(state.rot) != 1:
            raise CorrectionError("effects: contact reaches each frame from the one before: it needs carry: true")
        contact, pattern = self.contact, state.pattern
        start = state.corners()[0]
        if here:
            placed = start
        elif self.previous is None:
            if len(self.start_orders):
                start = contact.layered_start(start, self.start_orders)
            contact.check_start(start)
            placed = start
        else:  # the last sheet (each copy on its vertex) moved toward the start, face by face, without crossing
            placed = contact.move(self.previous[pattern.vertex_of_corner], start)
        self.x = contact.points(placed)
        self.target = contact.points(start)  # where the frame would go with nothing in the way
        self.mu = PULL
        self._reach(contact.thickness)
        self.refused = False  # the last step was refused (`_try_step`'s damping)
        rot, pos = rigid_motions(pattern, placed)
        state.rot, state.pos = matrix_to_quat(rot)[None], pos[None]
        state._corners = None
        from origami_anim.model import kinematics

        hint = np.sign(state.angles)
        state.angles = kinematics.fold_angles(pattern, state.poses(), np.where(hint == 0, 1.0, hint))
        state.factor = BarrierFactor(state.factor, state.system, pattern.n_vertices)
        if hasattr(state, "free_factor"):  # a newton that factorises steps without holds apart (branch newton-fast)
            state.free_factor = BarrierFactor(state.free_factor, state.free_system, pattern.n_vertices)
        self._build(self.x, self.x)

    def finish(self, state) -> None:
        self.previous = self.x
        self.sides = np.sign(state.angles[0])

    def mark(self) -> dict:
        """The run's state between frames (`rewind` comes back to it); the benchmark's counters keep counting."""
        return {k: v for k, v in vars(self).items() if k not in ("steps", "clipped", "halved", "end_games", "finished", "given_up")}

    def rewind(self, mark: dict) -> None:
        vars(self).update(mark)

    def sheet_corners(self) -> np.ndarray:
        """Corners (C, 3) each on its vertex of the last corrected sheet (their vertex means are that sheet)."""
        return self.previous[self.contact.pattern.vertex_of_corner]

    # ------------------------------------------------------------ the potential
    def _build(self, start: np.ndarray, end: np.ndarray) -> None:
        """Forget the pairs found so far (a new frame: its sheet is new)."""
        self._found, self._derivatives = {}, None

    def collisions(self, x: np.ndarray, reach: float | None = None) -> ipctk.NormalCollisions:
        """Pairs closer than `reach` (the thickness) at x, by a broad phase of x's own (boxes inflated
        by reach / 2: ipctk pairs two primitives when their inflated boxes overlap); kept for the last
        few arrays (a step's trial becomes the next step's start).

        One broad phase per sheet, not one reused over a ball around the frame's start: the pairs
        within a ball of MARGIN thicknesses were ~100x those within T in flat stacks (55,000 against
        ~470 at 968 faces), and reading them cost more than building again (~2 ms)."""
        reach = self.contact.thickness if reach is None else reach
        cached = self._found.get((id(x), reach))
        if cached is not None and cached[0] is x:
            return cached[1]
        found = ipctk.NormalCollisions()
        found.build(self.contact.mesh, np.asfortranarray(x), reach)
        if len(self._found) >= 4:
            self._found.pop(next(iter(self._found)))
        self._found[(id(x), reach)] = (x, found)
        return found

    def closest(self, x: np.ndarray) -> float:
        """The smallest distance between primitives sharing no vertex at x, up to the thickness."""
        found = self.collisions(x)
        if len(found) == 0:
            return self.contact.thickness
        return float(np.sqrt(found.compute_minimum_distance(self.contact.mesh, np.asfortranarray(x))))

    def settled(self, state) -> bool:
        """Closed (worst gap below CLOSED) with no two layers closer than APART thicknesses."""
        from origami_anim.solvers import newton

        pattern = state.pattern
        return bool(newton.worst_gaps(state)[0] <= CLOSED * pattern.sheet_size
                    and self.closest(self.x) >= APART * self.contact.thickness)

    def acceptable(self, gap: float) -> bool:
        """A frame's worst gap its closed faces may keep (UNCLOSED of the sheet, UNCLOSED_SHARE of T)."""
        return gap <= max(UNCLOSED * self.contact.pattern.sheet_size, UNCLOSED_SHARE * self.contact.thickness)

    def _reach(self, reach: float) -> None:
        if reach != self.reach:
            self.reach, self.barrier, self._derivatives = reach, ipctk.BarrierPotential(reach, self.kappa), None

    def polish(self) -> None:
        """Into the end game (POLISH_START, POLISH_REACH) when the pull is off and the layers are apart,
        for a closing that `end_game` may finish (the others' layers would only be pushed farther)."""
        t = self.contact.thickness
        if self.ends_by_newton and self.mu == 0.0 and self.reach == t and self.closest(self.x) >= POLISH_START * t:
            self._reach(POLISH_REACH * t)

    def pull(self, x: np.ndarray, mu: float) -> float:
        """mu / 2 |x - target|^2: toward the frame's own place, where nothing is in the way."""
        return 0.5 * mu * float(np.einsum("vi,vi->", x - self.target, x - self.target)) if mu else 0.0

    def potential(self, x: np.ndarray) -> float:
        return float(self.barrier(self.collisions(x, self.reach), self.contact.mesh, np.asfortranarray(x)))

    def derivatives(self, x: np.ndarray):
        """kappa B's gradient (V, 3) and its PSD-projected Hessian (3V, 3V), sparse; kept for the last x
        (a refused step is tried again from the same x with more damping: ipctk's Hessian is the
        step's dearest part, ~20-30 us a pair, and in a flat stack every other step was refused)."""
        if self._derivatives is not None and self._derivatives[0] is x:
            return self._derivatives[1]
        found, mesh, points = self.collisions(x, self.reach), self.contact.mesh, np.asfortranarray(x)
        n = self.contact.pattern.n_vertices
        if len(found) == 0:
            result = np.zeros((n, 3)), sparse.csc_matrix((3 * n, 3 * n))
        else:
            result = (self.barrier.gradient(found, mesh, points).reshape(-1, 3),
                      self.barrier.hessian(found, mesh, points, getattr(ipctk.PSDProjectionMethod, PROJECTION)))
        self._derivatives = (x, result)
        return result

    def step_size(self, x: np.ndarray, end: np.ndarray) -> float:
        """The share of the linear motion x -> end that stays free of crossings and above the floor:
        AdditiveCCD over the motion's own candidates (ipctk's swept boxes inflated by half the floor,
        as `ipctk.compute_collision_free_stepsize` builds them: 5,000-8,000 at 968 faces in a flat
        stack, where a ball reused across steps held 55,000 and its CCD took 10x longer)."""
        mesh, start, stop = self.contact.mesh, np.asfortranarray(x), np.asfortranarray(end)
        floor = min(MIN_SHARE * self.contact.thickness, 0.5 * self.closest(x))  # below twice its floor AdditiveCCD can miss an impact (see effects.contact)
        candidates = ipctk.Candidates()
        candidates.build(mesh, start, stop, 0.5 * floor)
        share = float(candidates.compute_collision_free_stepsize(mesh, start, stop, floor, self.contact.ccd))
        return 1.0 if share >= 1.0 else LINE_SHARE * share


class BarrierFactor:
    """The vertex system's factorisation with the barrier's term on x: the matrix plus kappa H_B, the
    right-hand side minus x's gradient (newton's own assembly stays as it is). Keeps the last solve's
    dx, which the line search needs.

    HESSIAN "full": the matrix's pattern is the layout's plus a 3 x 3 block for every two vertices a
    contact couples; its symbolic analysis is made again only when that set of pairs changes (within
    a frame it rarely does). "diagonal": only each vertex's own block, in the layout's pattern."""

    def __init__(self, inner, system, n_vertices: int):
        self.inner = inner
        self.hessian = None  # kappa H_B, (3V, 3V) sparse
        self.gradient = None  # (V, 3): dPsi/dx
        self.solution = None
        self._key = None
        self._symbolic = None
        self._solve = None
        v = np.arange(n_vertices)
        rows, cols = np.broadcast_arrays(3 * v[:, None, None] + np.arange(3)[None, :, None],
                                         3 * v[:, None, None] + np.arange(3)[None, None, :])
        self._block_rows, self._block_cols = rows.ravel(), cols.ravel()
        n = system.size * system.frames
        column_of = np.repeat(np.arange(len(system.indptr) - 1), np.diff(system.indptr)).astype(np.int64)
        keys = column_of * n + system.indices
        self._slots = np.searchsorted(keys, self._block_cols.astype(np.int64) * n + self._block_rows)

    def set(self, hessian, gradient: np.ndarray) -> None:
        self.hessian, self.gradient = hessian, gradient

    def factorise(self, matrix) -> None:
        if HESSIAN == "diagonal":
            h = self.hessian.tocoo()
            same = h.row // 3 == h.col // 3
            values = np.zeros(len(self._slots))
            index = (h.row[same] // 3) * 9 + (h.row[same] % 3) * 3 + h.col[same] % 3
            np.add.at(values, index, h.data[same])
            matrix.data[self._slots] += values
            self.inner.factorise(matrix)
            self._solve = self.inner.solve
            return
        self._solve = self._coupled(matrix, self.hessian)

    def _coupled(self, matrix, hessian):
        """Factorise matrix + H_B (their sum in CSC, which merges the two patterns column by column in
        linear time), the symbolic analysis made again only when the sum's pattern changes (when the
        contact pairs do): at 10,000 faces in a flat stack the sum through coordinate lists with a
        zero block per coupled pair took 0.25 s a step. CHOLMOD's own choice of mode and ordering: on
        this system at 2,450 and 10,082 faces in a flat stack, supernodal with AMD, METIS or nested
        dissection refilled it no faster (81-91 ms at 10,082 faces, its analysis 20-58 ms)."""
        total = (matrix.tocsc() + hessian.tocsc()).tocsc()
        total.sort_indices()
        try:
            from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze
        except ImportError:
            from scipy.sparse.linalg import splu

            return splu(total, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True}).solve
        if self._key is None or not (np.array_equal(self._key[0], total.indptr)
                                     and np.array_equal(self._key[1], total.indices)):
            self._symbolic, self._key = analyze(total), (total.indptr.copy(), total.indices.copy())
        try:
            self._symbolic.cholesky_inplace(total)
        except CholmodNotPositiveDefiniteError as error:
            raise ConvergenceError(f"newton: the damped system with contact is not positive definite ({error})") from error
        return self._symbolic

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        self.solution = self._solve(rhs - self.gradient.ravel())
        return self.solution


def _factors(state):
    """The state's factorisations, each wrapped by `NewtonContact.begin`."""
    return [f for f in (state.factor, getattr(state, "free_factor", None)) if isinstance(f, BarrierFactor)]


def barrier_step(state, run: NewtonContact, active=None) -> None:
    """One Levenberg-Marquardt step of a one-frame state with contact, in place (newton.newton_step's
    retries at growing damping included)."""
    from origami_anim.solvers import newton

    if active is not None and not np.asarray(active).any():
        return
    for _ in range(newton.TRIES):
        if not _try_step(state, run):
            return


def _try_step(state, run: NewtonContact) -> bool:
    """One step; True when it was refused and may be tried again with more damping."""
    from origami_anim.solvers import newton

    pattern = state.pattern
    run.polish()
    corners = state.corners()
    x = run.x[None]
    arms = corners - state.pos[:, pattern.face_of_corner]
    rho = corners - x[:, pattern.vertex_of_corner]  # r_c - x_v
    gap_energy = 0.5 * float(np.einsum("nci,nci->", rho, rho))
    mu = run.mu
    barrier = run.potential(run.x) + run.pull(run.x, mu)
    floor = 0.5 * pattern.n_corners * (newton.ROUNDING * pattern.sheet_size) ** 2
    if gap_energy <= floor and barrier == 0.0:
        return False  # closed and apart: nothing to do
    grad = newton._face_gradient(pattern, arms, rho)
    barrier_gradient, hessian = run.derivatives(run.x)
    x_gradient = -(pattern.corner_to_vertex @ rho[0]) + barrier_gradient + mu * (run.x - run.target)
    if mu:
        hessian = hessian + mu * sparse.identity(hessian.shape[0], format="csc")
    for factor in _factors(state):
        factor.set(hessian, x_gradient)
    state.vertices = x  # the holds keep a wing at its x (newton._vertex_means)
    state.slack = newton._slack(state)
    held = np.zeros(state.angles.shape, dtype=bool)
    holdable = np.zeros(state.angles.shape[1], dtype=bool)
    holdable[state.system.hold_creases] = True
    try:
        for _ in range(newton.HOLD_ROUNDS):
            newton._linearise(state, arms, held)
            delta = newton._step(state, grad)
            trial = newton._trial(state, delta)
            more = newton._crossed(state, trial) & holdable & ~held
            if not more.any():
                break
            held |= more
            state.held_count += int(more.sum())
    except ConvergenceError:  # rounding against the barrier's stiff blocks lost definiteness (BoxPleatPyramid's
        # fifth frame): the step is refused and tried again at more damping, as one that does not lower Psi
        state.damping = np.minimum(state.damping * 10.0, newton.MAX_DAMPING)
        return bool(state.damping[0] < newton.MAX_DAMPING)
    dx = getattr(state.linear, "factor", state.factor).solution.reshape(-1, 3)  # the factor the step used
    share = run.step_size(run.x, run.x + dx)
    if share < 1.0:
        run.clipped += 1
    for _ in range(newton.BACKTRACKS + 1):  # shortened until no crease folds through
        trial = newton._trial(state, delta, np.array([share]))
        if not newton._crossed(state, trial).any():
            break
        state.shortened += 1
        share *= 0.5
    def psi_after(trial, share):
        x_after = run.x + share * dx
        rho_after = trial[3] - x_after[None, pattern.vertex_of_corner]
        return x_after, 0.5 * float(np.einsum("nci,nci->", rho_after, rho_after)) + run.potential(x_after) + run.pull(x_after, mu)

    x_after, after = psi_after(trial, share)
    keep = bool(np.isfinite(after) and after <= gap_energy + barrier and not newton._crossed(state, trial).any())
    halved = False
    halvings = HALVINGS if mu == 0.0 and not keep and not newton._crossed(state, trial).any() else 0
    for _ in range(halvings):
        share *= 0.5  # the same direction, shorter: no new Hessian nor factorisation
        shorter = newton._trial(state, delta, np.array([share]))
        if newton._crossed(state, shorter).any():
            break
        x_short, lower = psi_after(shorter, share)
        if np.isfinite(lower) and lower <= gap_energy + barrier:
            trial, x_after, after, keep, halved = shorter, x_short, lower, True, True
            break
    if keep:
        state.rot, state.pos, state.angles, state._corners = trial
        run.x = x_after
        run.steps += 1
        run.halved += int(halved)
        run.mu = run.mu * PULL_DECAY if run.mu * PULL_DECAY >= PULL_END else 0.0
        if halved:  # it overshot: more damping next (as newton's halved steps)
            state.damping = np.minimum(state.damping * 10.0, newton.MAX_DAMPING)
        elif not run.refused:  # a step kept right after a refusal keeps its damping (else the next is refused again)
            state.damping = np.maximum(state.damping / 10.0, newton.MIN_DAMPING)
        run.refused = False
        return False
    run.refused = True
    state.damping = np.minimum(state.damping * 10.0, newton.MAX_DAMPING)
    return bool(state.damping[0] < newton.MAX_DAMPING)


def close(run: NewtonContact, corners: np.ndarray, root: int = 0, here: bool = False):
    """A frame another solver corrected (corners (C, 3), rigid faces) closed exactly with contact:
    reached from the last closed frame toward `corners` without crossing (or, `here`, from `corners`
    themselves, whose sheet the caller has kept free), then up to CLOSING_STEPS barrier Newton steps
    until its worst gap is below CLOSED. Returns the one-frame Newton state (its poses, corners)."""
    from origami_anim.model.poses import Poses
    from origami_anim.solvers import newton

    pattern = run.contact.pattern
    rot, pos = rigid_motions(pattern, corners)
    state = newton.NewtonState(pattern, Poses(matrix_to_quat(rot)[None], pos[None]), root, run.sides)
    pinned = getattr(run.contact, "pinned", None)  # with the pin effect (effects.contact_pin): steps never move them
    if pinned is not None and len(pinned):
        state.fixed = pinned
    run.begin(state, here)
    settle(state, run)
    run.finish(state)
    return state


def settle(state, run: NewtonContact, steps: int = CLOSING_STEPS) -> None:
    """Up to `steps` more barrier Newton steps, until the frame is closed and its layers apart, or its
    acceptable gap has stalled (STALL_STEPS), or it is given up: no closed rigid pose near (`end_game`).

    Newton's own steps finish it where they can (`end_game`): before the first barrier step (only
    without the pull), then every END_EVERY steps. A slow pace alone does not stop it: stopping when
    the last 12 steps' pace could not close a frame in the steps left saved the 60 steps of a
    2,450-face flat stack's frame that stays unclosed, but stopped Petal frames (kinematic) that
    crept at 5-10 % a step for a dozen steps and then closed."""
    from origami_anim.solvers import newton

    gaps = []
    run.why = f"not closed within {steps} barrier steps"
    if run.settled(state):
        return
    # What the check's steps close is kept only without the pull: from a free sheet (pulled) the pose
    # they close can stack layers in the other order (a two-face valley folded flat:
    # tests/test_export_fold.py), so there it is only the test whether a closed pose is near.
    reached = end_game(state, run, CHECK_STEPS, keep=run.ends_by_newton and run.mu == 0.0)
    if reached is None:  # no closed rigid pose near: the barrier cannot find one either
        run.given_up += 1
        run.why = f"given up: {CHECK_STEPS} of newton's own steps found no closed rigid pose near"
        return
    if reached:
        return
    since = 0
    for _ in range(steps):
        if run.settled(state):
            return
        gaps.append(float(newton.worst_gaps(state)[0]))
        if len(gaps) > STALL_STEPS and run.acceptable(gaps[-1]) and gaps[-1] > STALL_SHARE * gaps[-1 - STALL_STEPS]:
            return
        since += 1
        if run.ends_by_newton and since >= END_EVERY:  # with the pull on too (END_MOVE): see END_EVERY
            since = 0
            if end_game(state, run, END_STEPS):
                return
        barrier_step(state, run)


END_STEPS = 6
CHECK_STEPS = 25
"""Newton's own steps (no barrier) `end_game` takes at most to close a frame: END_STEPS, and
CHECK_STEPS before the first barrier step, where a frame they cannot close at all is given up (no
closed rigid pose near, so none with its layers apart either) when they have not even brought its
worst gap below STALLED_SHARE of where it was."""

STALLED_SHARE = 0.5

END_MOVE = 0.25
"""The most a point may move (thicknesses) in a closed pose `end_game` keeps while the pull is on
(before it has brought the frame where it was headed: another branch of the mechanism, such as the
Petal fold's dynamics frames closed 28 degrees off their keys without it)."""

END_EVERY = 3
"""Barrier steps between two tries of `end_game`, from the first barrier step on: while the pull is on,
what it closes is kept only within END_MOVE of the sheet. Tried only once the pull was off (after
its 14 kept steps), the Petal fold's frames took ~20 barrier tries each (144 ms a frame, projection);
from the start 94 ms, 0 crossings of either kind, keys moved 3.4, 3.4, 14.9 degrees against 3.2,
3.3, 14.5 (benchmarks/newton_contact.py). Only the check before the first step keeps nothing
(see `settle`)."""


def end_game(state, run: NewtonContact, steps: int, keep: bool = True) -> bool | None:
    """Close the frame by the Newton solver's own steps (no barrier, broad phase or CCD: its pace),
    from a copy of the state, up to `steps`; kept (True) when it closes with its layers APART
    thicknesses apart, reached from the last sheet by a straight path the barrier steps' own line
    search lets through whole (`NewtonContact.step_size`: free of crossings, above its floor).
    None when they neither close it nor bring its gap below STALLED_SHARE of where it was (no
    closed rigid pose near: `settle` gives the frame up); False otherwise (the barrier goes on):
    always when not `keep` (a closing that is not `ends_by_newton`: the newton and kinematic
    solvers', which only check), and, while the pull is on, for a closed pose whose points moved
    more than END_MOVE thicknesses (kept however far, the Petal fold's dynamics keys moved 28 degrees
    instead of 3-15 and kinematic frames stepped 2.1-2.9x raw).

    On the 2,450-face grid accordion's flat key the barrier steps crept at 3-15 % a step from a gap
    of 7e-5 (the barrier is cubic near its activation distance: its force vanishes there) and left
    it at 3e-7 after 60 steps; two of newton's steps closed it to 1e-10 from there, moving points
    by 0.03 T."""
    from origami_anim.solvers import newton

    pattern, t = state.pattern, run.contact.thickness
    bare = newton.NewtonState(pattern, state.poses(), state.root, np.sign(state.angles))
    bare.angles = state.angles.copy()  # this state's continuous fold angles: a flat fold stays on its side
    bare.fixed = state.fixed
    run.end_games += 1
    start = gap = float(newton.worst_gaps(bare)[0])
    for _ in range(steps):
        newton.newton_step(bare)
        gap = newton.worst_gaps(bare)[0]
        if gap <= CLOSED * pattern.sheet_size:
            break
        if not keep and gap <= STALLED_SHARE * start:
            return False  # only the check whether a closed pose is near: its answer is known (at 10,082
            # faces its 25 steps on a flat key were 17 % of contact's time)
    else:
        run.end_why = f"newton's own steps left a gap of {gap:.2g}"
        return None if newton.worst_gaps(bare)[0] > STALLED_SHARE * start else False
    corners = bare.corners()
    x = run.contact.points(corners[0])
    moved = float(np.linalg.norm(x - run.x, axis=1).max())
    if not keep or (run.mu > 0.0 and moved > END_MOVE * t):
        run.end_why = f"newton's own steps closed it {moved / t:.2g} T away"
        return False
    closest = run.closest(x)
    if closest < APART * t or run.step_size(run.x, x) < 1.0:
        run.end_why = (f"newton's own steps closed it with layers {closest / t:.2f} T apart" if closest < APART * t
                       else "newton's own steps closed it where the way there is not free")
        return False
    state.rot, state.pos, state.angles, state._corners = bare.rot, bare.pos, bare.angles, corners
    run.x = x
    run._found, run._derivatives = {}, None
    run.finished += 1
    return True


class ClosedContactRun(ContactRun):
    """`effects.contact.ContactRun` whose frames end closed: what the projection and dynamics solvers
    reach with contact (faces off the sheet by their hinge gaps, so faces that share a vertex can cross
    near it) is closed by `close`, from that free sheet; the next frame starts from the closed one.

    A frame the closing leaves open (its gap above `NewtonContact.acceptable`) keeps the closing's
    last pose where its gap is smaller than the free sheet's and no face is pinned (both sheets are
    free of crossings; the
    closing's faces lie nearer to it: on the 2,450-face grid accordion's flat key, before `end_game`
    closed it, 0 crossings at a shared vertex at a gap of 3e-7 against 298 for the free sheet's 1e-3),
    and is counted and named (`unclosed_frames`, and a `ContactWarning`), never passed on silently."""

    def __init__(self, contact: Contact, every: int, root: int = 0, start_orders=()):
        super().__init__(contact, every, start_orders)
        self.closing = NewtonContact(contact)
        self.closing.ends_by_newton = True  # from the free sheet: see `end_game`
        self.root = root
        self.frames = 0  # frames finished so far
        self.unclosed_frames: tuple[tuple[int, float], ...] = ()  # (frame, worst gap) of those left open

    @property
    def unclosed(self) -> int:
        return len(self.unclosed_frames)

    def mark(self) -> dict:
        return {"run": super().mark(), "closing": self.closing.mark()}

    def rewind(self, mark: dict) -> None:
        super().rewind(mark["run"])
        self.closing.rewind(mark["closing"])

    def finish(self, corners: np.ndarray, frame: int | None = None) -> np.ndarray:
        free = super().finish(corners, frame)
        with self._clock():  # closing is contact's time too (the bench's `contact %`)
            state = close(self.closing, free, self.root, here=True)
        from origami_anim.solvers import newton

        self.frames += 1
        gap = float(newton.worst_gaps(state)[0])
        if self.closing.acceptable(gap):
            self.previous = self.reference = self.closing.sheet_corners()
            return state.corners()[0]
        free_gap = float(gap_stats(self.contact.pattern, free[None])[0][0])
        kept = "the closing's last pose"
        pinned = len(getattr(self.contact, "pinned", ()))  # the closing's sheet is off the pinned faces by its gap,
        # and a pinned face must start the next frame exactly where it is (effects.contact_pin)
        if pinned or free_gap <= gap:  # the free sheet stands, and the next frame starts from it
            self.closing.previous, gap, kept = self.contact.points(free), free_gap, "its free sheet"
        number = self.first_frame + (self.frames - 1 if frame is None else frame)  # the sequence's frame
        self.unclosed_frames += ((number, gap),)
        warnings.warn(ContactWarning(
            f"contact: frame {number} could not be closed ({self.closing.why}; worst gap "
            f"{gap:.3g}); it keeps {kept}, free of crossings, with its faces off it by that gap"), stacklevel=2)
        if kept == "its free sheet":
            return free
        self.previous = self.reference = self.closing.sheet_corners()
        return state.corners()[0]


class ContactWarning(OrigamiWarning):
    """A frame contact could not close (`ClosedContactRun`): its hinges stay open by the gap named."""
