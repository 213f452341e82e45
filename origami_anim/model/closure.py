"""Closing a driven key: some creases held at given angles, the others found so every loop closes.

The problem is the kinematic solver's (solvers/kinematic.py): Levenberg-Marquardt over the fold
angles of a spanning tree of faces, forward kinematics placing the faces, the copies of every
vertex pulled together. A driven key holds some of those angles: the same problem with fewer
unknowns, solved by `kinematic_step(..., fixed=...)`.

Which closed key: the one the fold reaches from the previous key. The held angles (and the targets
of a fold percentage) move from the previous key's values to the key's in steps of at most
`MAX_STEP`, each solved from the last one's solution, so the free creases follow the branch the
fold was on instead of jumping to another (a crease never changes side without cause). A flat
state is where branches cross: when a step from it does not close, or closes with a crease on the
wrong side of its assignment, it is tried again with the flat assigned creases started a little
toward their assigned sides (M down, V up), and of the attempts that close the nearest wins.

The tree the solve runs on is one whose creases include the held creases (a held crease outside
the tree is no unknown to hold: it starts at its value and must come out there), the key's root's
first. A crease outside the tree is not kept within +-180 by the steps, so a solve whose result
folds one through itself is refused and tried on another face's tree (`MAX_TREES`). The tree
only shapes the solve; the key's own root places the result.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_anim.errors import BadInput
from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.solvers.kinematic import INITIAL_DAMPING, MAX_FACES, KinematicState, kinematic_step

GAP_TOLERANCE = 1e-9
"""A key closes when every vertex's copies lie within this (sheet units) of each other."""
MAX_STEP = np.radians(5.0)
"""The most a held angle moves between two solves of the continuation."""
SIDE_TOLERANCE = np.radians(1e-7)
"""How far past 0 an assigned crease may sit (rounding) before it counts as on the wrong side."""
SNAP = 1e-3
"""Radians: a free crease this close to where it was, or to flat, is tried exactly there (`_snapped`)."""
LOOSE_TOLERANCE = np.radians(1e-7)
"""How close a held crease outside the solve's tree must come out to its value (degrees 1e-7)."""
MAX_TREES = 8
"""The most spanning trees a key is tried on before it is refused."""
ITERATIONS_PER_STEP = 60
POLISH_ITERATIONS = 200
_CONVERGED = 1e-13  # of the sheet's size: where a step's iterations stop


class ClosureError(BadInput):
    """No closed key with the listed angles. `crease` is the one that conflicts most (or None)."""

    def __init__(self, message: str, gap: float, crease: str | None):
        super().__init__(message)
        self.gap, self.crease = gap, crease


@dataclass(frozen=True)
class Closure:
    angles: np.ndarray  # (K,) radians, every crease measured on the closed key
    gap: float  # the largest distance between copies of a vertex


def close_key(pattern: CreasePattern, previous: np.ndarray, goal: np.ndarray, held: np.ndarray,
              guided: np.ndarray | None = None, root: int = 0) -> Closure:
    """The closed key reached from `previous` (K,) radians with the `held` (K,) creases at `goal`.

    `guided` (K,) booleans: free creases that start each solve at `goal` (a fold percentage's
    targets) rather than where the last solve left them. `root`: the key's root face, whose tree
    the solve runs on when it has every held crease (else other faces', see `_roots_holding`). Raises
    ClosureError when no closed key with those angles is found, or a held angle is against its
    crease's assignment.
    """
    previous, goal = np.asarray(previous, float), np.asarray(goal, float)
    held = np.asarray(held, bool)
    sides = kinematics.assignment_signs(pattern)
    _check_held(pattern, goal, held, sides)
    guided = np.zeros_like(held) if guided is None else np.asarray(guided, bool) & ~held
    first_error = None
    for tree_root in _roots_holding(pattern, held, root)[:MAX_TREES]:
        try:
            return _close_on_tree(pattern, tree_root, previous, goal, held, guided, sides)
        except ClosureError as e:
            first_error = first_error or e
    raise first_error


def _close_on_tree(pattern, root, previous, goal, held, guided, sides) -> Closure:
    tree_creases = _tree_creases(pattern, root)
    fixed = held[tree_creases]
    loose = held.copy()
    loose[tree_creases] = False  # held, but no tree angle: started at their values, checked at the end
    moving = held | guided
    # Steps are for the creases that follow (free, no target of their own); with none, one solve.
    n_steps = max(1, int(np.ceil(np.abs(goal - previous)[moving].max(initial=0.0) / MAX_STEP))) if (~moving).any() else 1
    angles = previous.copy()
    for k in range(1, n_steps + 1):
        target = previous + (goal - previous) * (k / n_steps)
        starts = (np.where(moving, target, angles), np.where(moving, target, previous))
        step = np.abs(target - (previous + (goal - previous) * ((k - 1) / n_steps)))[moving].max(initial=0.0)
        best = _best_attempt(pattern, root, starts, fixed, sides, held, step, angles, k == n_steps)
        if not best.closed:  # the way there is blocked: the key itself, solved from the previous key
            at_goal = (np.where(moving, goal, previous),) * 2
            best = _best_attempt(pattern, root, at_goal, fixed, sides, held, MAX_STEP, previous, True)
            if not best.closed:
                raise _no_closure(pattern, best, held, tree_creases)
            angles = best.angles
            break
        angles = best.angles
    angles = _measured(pattern, root, angles)
    _check_loose(pattern, angles, goal, loose)
    return Closure(np.where(held & ~loose, goal, angles), _attempt_gap(pattern, root, angles))


@dataclass(frozen=True)
class _Attempt:
    angles: np.ndarray
    gap: float
    wrong_side: int | None  # a free assigned crease on the wrong side, or None
    state: KinematicState

    @property
    def closed(self) -> bool:
        return self.gap <= GAP_TOLERANCE and self.wrong_side is None


def _best_attempt(pattern, root, starts, fixed, sides, held, step, last, final) -> _Attempt:
    """Solve from the first of `starts` (the free creases where the last solve left them); where
    that fails, again with the flat assigned free creases nudged toward their sides, and from the
    second start (the free creases at the previous key's angles). Of those that close, the one
    nearest `last`; on the key itself (`final`), snapped (`_snapped`)."""
    start, origin = starts
    attempts = [_solve(pattern, root, start, fixed, sides, held, last, final)]
    flat_free = (np.abs(start) < 1e-9) & (sides != 0) & ~held
    if not attempts[0].closed and flat_free.any() and step > 0:
        attempts.append(_solve(pattern, root, np.where(flat_free, sides * step, start), fixed, sides, held, last,
                               final))
    if not any(a.closed for a in attempts) and not np.array_equal(starts[1], start):
        attempts.append(_solve(pattern, root, starts[1], fixed, sides, held, last, final))
    closed = [a for a in attempts if a.closed]
    if not closed:
        return min(attempts, key=lambda a: a.gap)
    best = min(closed, key=lambda a: float(np.abs(a.angles - last).sum()))
    return _snapped(pattern, root, best, sides, held, last, origin) if final else best


def _snapped(pattern, root, attempt: _Attempt, sides, held, last, origin) -> _Attempt:
    """The closed key with the free creases a hair from flat (0, +-180) exactly flat, and those that
    barely moved from the previous key (`origin`) back where they were, when that closes too.

    At a flat state the closure does not pin every angle: a crease can wander by 1e-3 degrees
    for a gap of 1e-13 (second order), and rounding picks where. Holding such creases where the
    fold had them (or exactly flat) and solving the rest again keeps what need not move still."""
    angles = attempt.angles
    flat = np.round(angles / np.pi) * np.pi
    back = np.where(np.abs(angles - flat) < SNAP, flat, np.where(np.abs(angles - origin) < SNAP, origin, np.nan))
    snap = ~held & ~np.isnan(back) & (back != angles)
    if not snap.any():
        return attempt
    tree_creases = _tree_creases(pattern, root)
    hold = held | snap
    again = _solve(pattern, root, np.where(snap, back, angles), hold[tree_creases], sides, hold, last, True)
    return again if again.closed else attempt


def _solve(pattern, root, start, fixed, sides, held, last, final) -> _Attempt:
    state = _state(pattern, root, start)
    iterations = ITERATIONS_PER_STEP + (POLISH_ITERATIONS if final else 0)
    for _ in range(iterations):
        if _gap(state) <= _CONVERGED * max(1.0, pattern.sheet_size):
            break
        kinematic_step(state, fixed=fixed)
        if (state.damping > 1e12).all():  # no step lowers the gap any more
            break
    angles = _measured(pattern, root, state.angles[0])
    # Wrong sides: an assigned crease past 0 the other way, or any crease folded through itself
    # (a fold beyond 90 degrees that came back with the other sign, through +-180).
    through = (np.abs(last) > np.pi / 2) & (np.sign(angles) != np.sign(last))
    wrong = np.flatnonzero(~held & ((angles * sides < -SIDE_TOLERANCE) | through))
    return _Attempt(angles, _gap(state), int(wrong[0]) if len(wrong) else None, state)


def _state(pattern: CreasePattern, root: int, angles: np.ndarray) -> KinematicState:
    poses = kinematics.forward(pattern, angles[None], root)
    hint = np.where(angles != 0, np.sign(angles), kinematics.assignment_signs(pattern))
    state = KinematicState(pattern, poses, root, hint)
    state.angles = angles[None].copy()  # exactly the given angles, not their measured copies
    state.damping = np.full(1, INITIAL_DAMPING)
    return state


def _gap(state: KinematicState) -> float:
    return _corner_gap(state.pattern, state.corners())


def _corner_gap(pattern: CreasePattern, corners: np.ndarray) -> float:
    i, j = pattern.copy_pairs.T
    return float(np.linalg.norm(corners[:, i] - corners[:, j], axis=-1).max(initial=0.0))


def _attempt_gap(pattern: CreasePattern, root: int, angles: np.ndarray) -> float:
    return _corner_gap(pattern, kinematics.forward(pattern, angles[None], root).corners(pattern))


def _measured(pattern: CreasePattern, root: int, angles: np.ndarray) -> np.ndarray:
    """Every crease's angle on the key the tree angles place; tree creases keep theirs exactly."""
    poses: Poses = kinematics.forward(pattern, angles[None], root)
    hint = np.where(angles != 0, np.sign(angles), kinematics.assignment_signs(pattern))
    measured = kinematics.fold_angles(pattern, poses, hint)[0]
    tree = _tree_creases(pattern, root)
    measured[tree] = angles[tree]
    return measured


def _tree_creases(pattern: CreasePattern, root: int) -> np.ndarray:
    tree = pattern.spanning_tree(root)
    return tree.crease[tree.order[1:]]


def _roots_holding(pattern: CreasePattern, held: np.ndarray, preferred: int = 0) -> list[int]:
    """Faces whose spanning trees hold the most held creases among their creases, `preferred` first.

    The tree matters beyond holding: its angles are the unknowns the steps keep small and the
    ones kept within +-180 (a crease outside it can fold through itself unseen until measured,
    and is refused then), so a solve that fails on one tree is tried on the next."""
    counts = np.array([held[_tree_creases(pattern, r)].sum() for r in range(pattern.n_faces)])
    best = np.flatnonzero(counts == counts.max())
    return sorted(best.tolist(), key=lambda r: r != preferred)


def _check_loose(pattern: CreasePattern, angles, goal, loose) -> None:
    """Held creases outside the tree are decided by the creases around them: they must come out
    at their values."""
    off = np.flatnonzero(loose & (np.abs(angles - goal) > LOOSE_TOLERANCE))
    if len(off):
        c = off[np.argmax(np.abs(angles - goal)[off])]
        name = pattern.crease_names[c]
        raise ClosureError(f"crease {name} is decided by the listed creases around it: the key closes with it at "
                           f"{np.degrees(angles[c]):.9g}, not {np.degrees(goal[c]):.9g}; leave it unlisted", 0.0, name)


def _check_held(pattern: CreasePattern, goal, held, sides) -> None:
    if pattern.n_faces > MAX_FACES:
        raise ClosureError(f"driven keys are solved for patterns up to {MAX_FACES} faces, this one has "
                           f"{pattern.n_faces}: give every crease's angle", np.nan, None)
    against = np.flatnonzero(held & (goal * sides < -SIDE_TOLERANCE))
    if len(against):
        c = against[0]
        side, allowed = ("valley", "0..180") if sides[c] > 0 else ("mountain", "-180..0")
        raise ClosureError(f"crease {pattern.crease_names[c]} is assigned {side} ({allowed} in a driven key), "
                           f"the key holds it at {np.degrees(goal[c]):.6g}", np.nan, pattern.crease_names[c])


def _no_closure(pattern, best: _Attempt, held, tree_creases) -> ClosureError:
    if best.gap <= GAP_TOLERANCE and best.wrong_side is not None:
        c = best.wrong_side
        name, sign, degrees = pattern.crease_names[c], kinematics.assignment_signs(pattern)[c], np.degrees(best.angles[c])
        why = (f"crease {name}, assigned {'valley' if sign > 0 else 'mountain'}, would fold to {degrees:.6g}"
               if sign * best.angles[c] < 0 else f"crease {name} would fold through itself (to {degrees:.6g})")
        return ClosureError(f"no closed key with the listed angles keeps every crease on its side: {why}", best.gap, name)
    crease = _most_conflicting(pattern, best.state, held, tree_creases)
    blame = f"; the listed crease that conflicts most: {crease}" if crease else ""
    return ClosureError(f"no closed key with the listed angles: the smallest gap reached is {best.gap:.3g} "
                        f"(a key closes at {GAP_TOLERANCE:g}){blame}", best.gap, crease)


def _most_conflicting(pattern, state: KinematicState, held, tree_creases) -> str | None:
    """The held crease whose angle the gap pulls on hardest: the largest |dE/d(angle)|."""
    from origami_anim.solvers.kinematic import _jacobian, _residuals

    corners = state.corners()
    gradient = np.einsum("npt,np->t", _jacobian(state, corners), _residuals(state, corners))
    columns = np.flatnonzero(held[tree_creases])
    if not len(columns):
        return None
    return pattern.crease_names[tree_creases[columns[np.argmax(np.abs(gradient[columns]))]]]
