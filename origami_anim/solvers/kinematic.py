"""The kinematic solver for the spring-hinge model: close the gaps by turning the creases.

The spring-hinge model's energy is E = sum over copies |r_c - mean of its vertex|^2 with every
face rigid. This solver minimises the same E, but in the fold's own coordinates: the fold angles
of a spanning tree of creases (the root face stays where the frame has it). Faces are placed by
forward kinematics, so they are exactly rigid and every tree crease is exactly closed by
construction; only the loops around interior vertices can open, and Gauss-Newton on the angles
closes them to rounding where the mechanism allows it (quadratic convergence: a few iterations).

Each angle is kept within [-180, 180] degrees, so no crease folds its two faces through each
other: a flat fold stays flat or opens, it never passes itself. That is what the pose-space
solvers cannot promise at the flat layers of a base.

Cost: a dense Jacobian of (copy pairs x 3) by (faces - 1) per frame, so this solver is for
patterns up to `MAX_FACES` faces; larger ones use the projection solver.
"""
from __future__ import annotations

import numpy as np

from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.rotations import cross

MAX_FACES = 400
INITIAL_DAMPING = 1e-6
"""Levenberg-Marquardt damping to start from, relative to the largest diagonal entry of J^T J."""
FREE_ANGLE_DAMPING = 1e-12
"""Damping, in units of sheet_size^2, that every angle keeps however small the relative one gets.
A crease no loop constrains (a free flap) has a zero column in J: without it, its step is
rounding noise over rounding noise, O(1) radians, and the flap swings (found by test_stress.py)."""


from origami_anim.errors import KinematicError  # noqa: E402  (one hierarchy: errors.py)


class KinematicState:
    """Fold angles of the tree creases and the root pose, for N frames."""

    def __init__(self, pattern: CreasePattern, poses: Poses, root: int = 0, hint=None):
        """`hint` (K,) or (N, K): the side (+-1) of each crease, so a flat fold (+-180) starts on
        the side it was folded to; by default the assignments' sides."""
        if pattern.n_faces > MAX_FACES:
            raise KinematicError(f"correction.solver: kinematic handles up to {MAX_FACES} faces, this pattern has "
                                 f"{pattern.n_faces}; use solver: projection")
        self.pattern = pattern
        self.root = root
        self.tree = pattern.spanning_tree(root)
        self.root_rot = poses.rot[:, root].copy()
        self.root_pos = poses.pos[:, root].copy()
        hint = kinematics.assignment_signs(pattern) if hint is None else np.sign(hint)
        angles = kinematics.fold_angles(pattern, poses, hint)
        self.angles = np.unwrap(angles, axis=0) if len(angles) > 1 else angles
        self.limit = np.pi
        self.damping = np.full(len(self.angles), INITIAL_DAMPING)
        self._pair_downstream, self._weights = _tables(pattern, root)
        self._corners = None  # of the current angles, kept between steps

    def poses(self) -> Poses:
        return kinematics.forward(self.pattern, self.angles, self.root, self.root_rot, self.root_pos)

    def corners(self) -> np.ndarray:
        if self._corners is None:
            self._corners = self.poses().corners(self.pattern)
        return self._corners


def _tables(pattern: CreasePattern, root: int):
    """Per pattern and root, once: the downstream rows of each copy pair's two faces, (P, T) each,
    and each copy pair's weight 1/sqrt(n)."""
    def build(pattern: CreasePattern):
        i, j = pattern.copy_pairs.T
        weights = 1.0 / np.sqrt(pattern.copy_count[pattern.vertex_of_corner[i]])
        down = _downstream(pattern, pattern.spanning_tree(root))
        return (down[pattern.face_of_corner[i]], down[pattern.face_of_corner[j]]), weights

    return pattern.cached(("kinematic", root), build)


def _downstream(pattern: CreasePattern, tree) -> np.ndarray:
    """D[f, t] = 1 where face f turns with tree crease t (f is in the subtree below it)."""
    faces = np.arange(pattern.n_faces)
    tree_faces = tree.order[1:]  # each non-root face owns the crease to its parent
    down = np.zeros((pattern.n_faces, len(tree_faces)))
    column = np.full(pattern.n_faces, -1)
    column[tree_faces] = np.arange(len(tree_faces))
    ancestor = faces.copy()
    for _ in range(int(tree.depth.max())):  # walk every face up to the root, one level per step
        has = column[ancestor] >= 0
        down[faces[has], column[ancestor[has]]] = 1.0
        ancestor = np.where(tree.parent[ancestor] >= 0, tree.parent[ancestor], ancestor)
    return down


def kinematic_step(state: KinematicState, active=None, fixed=None) -> None:
    """One Levenberg-Marquardt step on the tree angles, all frames at once, in place.

    `fixed` (T,) or (N, T) booleans over the tree creases (`state.tree.crease[state.tree.order[1:]]`):
    angles held where they are, the same problem with fewer unknowns (driven keys, model/closure.py).

    Angles at +-180 that the step would push beyond are held there (an active set), and a
    step is kept only where it lowers E; where it does not, that frame's damping grows, so the
    step shrinks toward gradient descent (flat folds are singular points of the mechanism, where
    plain Gauss-Newton overshoots).
    """
    tree = state.tree
    if len(tree.order) < 2:  # a single face, no crease: no angle to move (issue 9)
        return
    corners = state.corners()
    residual = _residuals(state, corners)  # (N, 3P)
    jac = _jacobian(state, corners)  # (N, 3P, T)
    jtj = np.swapaxes(jac, 1, 2) @ jac
    jtr = np.einsum("npt,np->nt", jac, residual)
    creases = tree.crease[tree.order[1:]]
    current = state.angles[:, creases]
    floor = FREE_ANGLE_DAMPING * state.pattern.sheet_size ** 2
    fixed = np.zeros_like(current, dtype=bool) if fixed is None else np.broadcast_to(fixed, current.shape)
    step = _damped_step(jtj, jtr, state.damping, fixed, floor)
    held = fixed | ((np.abs(current) >= state.limit - 1e-12) & (np.sign(step) == np.sign(current)))
    if held.any() and not (held == fixed).all():
        step = _damped_step(jtj, jtr, state.damping, held, floor)
    trial = state.angles.copy()
    trial[:, creases] = np.clip(current + step, -state.limit, state.limit)
    before = np.einsum("np,np->n", residual, residual)
    trial_corners = kinematics.forward(state.pattern, trial, state.root, state.root_rot, state.root_pos).corners(state.pattern)
    after = _residuals(state, trial_corners)
    keep = np.einsum("np,np->n", after, after) <= before
    if active is not None:
        keep &= active
    state.angles = np.where(keep[:, None], trial, state.angles)
    state._corners = np.where(keep[:, None, None], trial_corners, corners)
    state.damping = np.where(keep, state.damping / 3.0, state.damping * 10.0)


def _damped_step(jtj, jtr, damping, held, floor=0.0) -> np.ndarray:
    """Solve (J^T J + lambda I) step = -J^T r with the held angles' rows and columns taken out."""
    eye = np.eye(jtj.shape[1])
    free = ~held
    scale = np.maximum(np.diagonal(jtj, axis1=1, axis2=2).max(axis=1), 1e-300)
    a = jtj * (free[:, :, None] & free[:, None, :]) + eye * (damping * scale + floor)[:, None, None] + held[:, :, None] * eye
    b = np.where(free, jtr, 0.0)
    return -np.linalg.solve(a, b[..., None])[..., 0]


def _residuals(state: KinematicState, corners: np.ndarray) -> np.ndarray:
    i, j = state.pattern.copy_pairs.T
    d = (corners[:, i] - corners[:, j]) * state._weights[None, :, None]
    return d.reshape(len(corners), -1)


def _jacobian(state: KinematicState, corners: np.ndarray) -> np.ndarray:
    """d(residual)/d(tree angle): a corner below crease t turns about t's world axis."""
    pattern, tree = state.pattern, state.tree
    children = tree.order[1:]
    creases = tree.crease[children]
    # The child's own copies of the crease ends give its world axis, oriented as forward() turns it.
    side = np.where(pattern.crease_faces[creases, 0] == children, 0, 1)
    ends = pattern.crease_corners[creases, side]  # (T, 2): corners i, j in the child
    start, end = corners[:, ends[:, 0]], corners[:, ends[:, 1]]
    axis = end - start
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    axis *= np.where(side == 0, 1.0, -1.0)[None, :, None]
    i, j = pattern.copy_pairs.T
    di, dj = state._pair_downstream  # (P, T)
    # d r_c / d theta_t = D[f_c, t] * axis_t x (r_c - start_t)
    ri = cross(axis[:, None], corners[:, i][:, :, None] - start[:, None])  # (N, P, T, 3)
    rj = cross(axis[:, None], corners[:, j][:, :, None] - start[:, None])
    jac = (ri * di[None, :, :, None] - rj * dj[None, :, :, None]) * state._weights[None, :, None, None]
    return np.moveaxis(jac, 3, 2).reshape(len(corners), -1, len(children))
