"""The paper's comparison model: every face a network of springs between point masses.

Furuta, Mitani, Fukui compare their spring-hinge model with a spring-mesh model. Our reading
(shared/reference/paper-notes.md):
- Point masses are the corners: each face has its own copy of each of its vertices, as in the
  spring-hinge model, so gaps are measured the same way. "Vertex mass 1/n" with n the number of
  point masses: every corner weighs 1 / C and the sheet weighs 1, as in the spring-hinge model.
- A face is held in shape by a spring between every pair of its corners (its edges and all
  diagonals), rest length = their crease-pattern distance: enough to fix a polygon's in-plane
  shape. Out of plane a flat network is only held to second order, so faces with four or more
  corners can bend and twist (triangles cannot): that is the model's weakness the paper reports.
  `deformation.face_flatness_error` and `edge_length_error` measure it.
- Copies of a shared vertex are joined by the same zero-length springs as in the spring-hinge
  model, f_c = k (mean - r_c) + D (mean velocity - v_c). A face spring pulls along itself:
  f = (k (L - L0) + D (relative velocity . u)) u, the same k and D.
- Integration: `explicit_step` is symplectic Euler as in `spring_hinge.explicit_step` (velocities
  first, positions with the new velocities); the rotation share s has no meaning for point masses
  and is not used. `semi_implicit_step` takes each corner's own spring and damping terms
  implicitly (a 3 x 3 solve per corner) and has no step-size limit of its own.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from origami_anim.metrics.deformation import face_corner_pairs, rest_lengths
from origami_anim.metrics.gaps import apply_sparse, own_weight, to_vertex_mean
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.solvers.spring_hinge import StabilityCheck, explicit_bound, explicit_check, store_active


class MeshState:
    """Corner positions and velocities (N, C, 3) for N frames at once."""

    def __init__(self, pattern: CreasePattern, poses: Poses | None = None, corners: np.ndarray | None = None):
        if corners is None:
            corners = poses.corners(pattern)
        self.pattern = pattern
        self.pos = np.array(corners, dtype=float)
        self.vel = np.zeros_like(self.pos)

    def corners(self) -> np.ndarray:
        return self.pos


def corner_mass(pattern: CreasePattern) -> float:
    return 1.0 / pattern.n_corners


def _pair_incidence(pattern: CreasePattern) -> sparse.csr_matrix:
    """Sparse (C, S): +1 at a face spring's first corner, -1 at its second (cached)."""
    return pattern.cached(("spring_mesh", "incidence"), _build_pair_incidence)


def _build_pair_incidence(pattern: CreasePattern) -> sparse.csr_matrix:
    i, j = face_corner_pairs(pattern).T
    s = np.arange(len(i))
    data = np.concatenate([np.ones(len(i)), -np.ones(len(i))])
    return sparse.csr_matrix((data, (np.concatenate([i, j]), np.concatenate([s, s]))), shape=(pattern.n_corners, len(i)))


def _directions(pattern: CreasePattern, pos: np.ndarray):
    i, j = face_corner_pairs(pattern).T
    d = pos[:, j] - pos[:, i]
    length = np.linalg.norm(d, axis=-1)
    return d / length[..., None], length


def mesh_forces(state: MeshState, stiffness: float, damping: float) -> np.ndarray:
    """Face-spring plus copy-spring force on every corner, (N, C, 3)."""
    pattern = state.pattern
    i, j = face_corner_pairs(pattern).T
    u, length = _directions(pattern, state.pos)
    approach = np.einsum("nsi,nsi->ns", state.vel[:, j] - state.vel[:, i], u)
    tension = stiffness * (length - rest_lengths(pattern)) + damping * approach
    face = apply_sparse(_pair_incidence(pattern), tension[..., None] * u)
    copy = stiffness * to_vertex_mean(pattern, state.pos) + damping * to_vertex_mean(pattern, state.vel)
    return face + copy


def explicit_step(state: MeshState, stiffness: float, damping: float, dt: float, gravity=None, active=None) -> None:
    """One symplectic-Euler step, in place, on all frames (or the `active` ones)."""
    accel = mesh_forces(state, stiffness, damping) / corner_mass(state.pattern)
    if gravity is not None:
        accel = accel + np.asarray(gravity)
    vel = state.vel + accel * dt
    store_active(state, active, vel=vel, pos=state.pos + vel * dt)


def semi_implicit_step(state: MeshState, stiffness: float, damping: float, dt: float, gravity=None,
                       active=None) -> None:
    """One step with each corner's own springs implicit:
    (m + dt D A_D + dt^2 k A_K) dv = dt (F - dt k A_K v), `own_blocks` giving A_D and A_K.

    As in `spring_hinge.semi_implicit_step`, the coupling to other corners stays explicit, which is
    stable for any dt as long as every own block holds at least its couplings' weight. A stretched
    spring also pulls sideways, k (1 - L0 / L) (I - u u^T): that part is in A_K too, or stiff
    springs on slivers and tiny faces grow (found by tests/test_stress.py). A compressed spring's
    sideways term is negative (it buckles) and stays explicit.
    """
    pattern = state.pattern
    force = mesh_forces(state, stiffness, damping)
    if gravity is not None:
        force = force + corner_mass(pattern) * np.asarray(gravity)
    own_damping, own_stiffness = own_blocks(pattern, state.pos)
    lhs = corner_mass(pattern) * np.eye(3) + dt * damping * own_damping + dt * dt * stiffness * own_stiffness
    rhs = dt * (force - dt * stiffness * np.einsum("ncij,ncj->nci", own_stiffness, state.vel))
    vel = state.vel + np.linalg.solve(lhs, rhs[..., None])[..., 0]
    store_active(state, active, vel=vel, pos=state.pos + vel * dt)


def own_blocks(pattern: CreasePattern, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each corner's own 3 x 3 blocks of the damping and the spring operator, (N, C, 3, 3) each."""
    u, length = _directions(pattern, pos)
    outer = np.einsum("nsi,nsj->nsij", u, u)
    sideways = np.maximum(1.0 - rest_lengths(pattern) / length, 0.0)[..., None, None] * (np.eye(3) - outer)
    incidence = abs(_pair_incidence(pattern))
    shape = pos.shape[:2] + (3, 3)
    along = apply_sparse(incidence, outer.reshape(*u.shape[:2], 9)).reshape(shape)
    across = apply_sparse(incidence, sideways.reshape(*u.shape[:2], 9)).reshape(shape)
    copies = own_weight(pattern)[None, :, None, None] * np.eye(3)
    return along + copies, along + across + copies


# ---------------------------------------------------------------- stability of the explicit step
def stiffest_rate(pattern: CreasePattern) -> float:
    """An upper bound on the largest eigenvalue of M^-1 G, G the linearised spring operator at rest.

    G = G_faces + G_copies with G_faces block-diagonal by face and G_copies <= 2 W,
    W = diag(1 - 1/copies) (a vertex group's I - 11^T/n is at most twice its diagonal), so
    lambda_max <= max over faces of lambda_max(G_f + 2 W_f) / m, each a small symmetric
    eigenproblem in the face's own frame (it does not turn with the face). Cached per pattern.
    """
    return pattern.cached(("spring_mesh", "stiffest_rate"), _build_stiffest_rate)


def _build_stiffest_rate(pattern: CreasePattern) -> float:
    pairs = face_corner_pairs(pattern)
    u = pattern.corner_xy[pairs[:, 1]] - pattern.corner_xy[pairs[:, 0]]
    u = np.pad(u / np.linalg.norm(u, axis=1, keepdims=True), ((0, 0), (0, 1)))
    w = own_weight(pattern)
    pair_face = pattern.face_of_corner[pairs[:, 0]]
    rate = 0.0
    for n in np.unique(pattern.face_sizes):  # once per pattern, per distinct face size
        faces = np.flatnonzero(pattern.face_sizes == n)
        rows = np.isin(pair_face, faces)
        first = pattern.corner_offsets[pair_face[rows]]
        a, b = pairs[rows, 0] - first, pairs[rows, 1] - first
        vec = np.zeros((rows.sum(), n, 3))
        vec[np.arange(len(a)), a] = u[rows]
        vec[np.arange(len(b)), b] = -u[rows]
        vec = vec.reshape(len(faces), -1, 3 * n)  # pairs of one face are contiguous
        g = np.einsum("fpi,fpj->fij", vec, vec)
        own = w[pattern.corner_offsets[faces][:, None] + np.arange(n)]
        g = g + 2.0 * np.repeat(own, 3, axis=1)[:, :, None] * np.eye(3 * n)
        rate = max(rate, float(np.linalg.eigvalsh(g)[:, -1].max()))
    return rate / corner_mass(pattern)


def stability_bound(pattern: CreasePattern, stiffness: float, damping: float) -> float:
    """Largest stable explicit dt: mode by mode m x'' = -lambda m (D x' + k x), symplectic Euler
    is stable for lambda k dt^2 + 2 lambda D dt < 4 (as for the spring-hinge model)."""
    return explicit_bound(stiffest_rate(pattern), stiffness, damping)


def check_stability(pattern: CreasePattern, stiffness: float, damping: float, dt: float) -> StabilityCheck:
    return explicit_check(stiffest_rate(pattern), stiffness, damping, dt, corner_mass(pattern))
