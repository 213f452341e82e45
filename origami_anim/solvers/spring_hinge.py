"""The paper's spring-hinge model integrated as explicit dynamics (Furuta, Mitani, Fukui, sec. 3).

Faces are rigid bodies; the copies of every shared vertex are joined by zero-length springs.
How we read the paper's equations, where the text is ambiguous or wrong as written
(shared/reference/paper-notes.md):
- Spring force on copy j (eq. 2): f_j = k (r'_j - r_j) + D (v'_j - v_j), with r'_j and v'_j the
  mean position and mean velocity of all copies of that vertex. Damping acts on the velocity
  relative to the other copies; `+ D v_j` with the copy's own velocity would pump energy in.
- Force and torque per face (eq. 3, 4): F = sum f (+ m g only when the scene lists gravity),
  tau = sum (r_j - c) x f about the centre of mass c.
- Explicit Euler (eq. 5-8) with the world inertia tensor R I_body R^T, not a scalar: a planar
  face's in-plane moments are half its polar one.
- The rotation share s (eq. 9) as under-relaxation of a rigid motion: the face turns by
  Q(s * omega * dt) about its centre of mass and its centre moves by (1 - s) of its Euler step.
  `s Q` itself would scale the face by s and turn T about the world origin; faces stay rigid here,
  as unit quaternions renormalised each step.
- Stability: the linearised step is, mode by mode, m x'' + mu (D x' + k x) = 0 with mu an
  eigenvalue of M^-1 J^T (I - A) J (J: face velocities -> corner velocities, I - A: a corner's
  departure from its vertex's mean, 0 <= I - A <= I). Symplectic Euler is stable for
  mu k dt^2 + 2 mu D dt < 4, so dt < 4 / (mu (D + sqrt(D^2 + 4 k / mu))) with mu bounded by its
  largest per-face value, `stiffest_rate` (J^T J is block-diagonal by face). The paper notes'
  one-face estimate min(m_min / (6 D), D / k) is not a bound: faces with many corners and stiff
  springs blow up within it (a 4 x 4 grid at k = 100, the Petal fold at k = 100, an octagon at k = 1).
  `check_stability` states the bound; the caller sub-steps or refuses as the scene asks.
  Measured (tests/test_solvers.py, benchmarks/solvers.py): the bound is safe and 1.04x below the
  true limit on the Petal fold at k = D = 1 (0.00712 against 0.00744), 1.7x-2.9x below it on two
  faces (x = 0.5: 0.0801 against 0.1506).
- `semi_implicit_step` (solver: semi-implicit) takes each face's own spring and damping terms
  implicitly (a 6 x 6 solve per face): no step-size limit. What it wins: the paper's dt = 0.01
  without sub-steps on the Petal fold (explicit needs 2), and large steps: 10 iterations at
  dt = 1 leave a worst gap of 0.0065 of the 0.236 raw one, where the explicit step needs 156
  sub-steps per iteration for the same (60x the time). Per step it costs about 2x an explicit one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from origami_anim.metrics.gaps import face_sums, own_weight, to_vertex_mean
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.rotations import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix


from origami_anim.errors import DivergenceError, StabilityError  # noqa: E402,F401  (one hierarchy: errors.py)


@dataclass(frozen=True)
class StabilityCheck:
    bound: float  # largest stable dt
    dt: float
    substeps: int  # 1 when dt is within the bound
    smallest_mass: float
    rate: float = math.nan  # mu: the largest per-face eigenvalue of M^-1 J^T J (see `stiffest_rate`)

    @property
    def stable(self) -> bool:
        return self.substeps == 1

    def describe(self) -> str:
        if self.stable:
            return f"dt {self.dt:g} within the explicit-Euler bound {self.bound:.3g}"
        return (f"dt {self.dt:g} exceeds the explicit-Euler bound {self.bound:.3g} "
                f"(4 / (mu (D + sqrt(D^2 + 4 k / mu))), stiffest face rate mu {self.rate:.3g}): "
                f"split into {self.substeps} sub-steps of {self.dt / self.substeps:.3g}")


STABILITY_MARGIN = 0.9
"""Sub-steps are sized to this share of the bound: at the bound itself the error does not decay."""


def stiffest_rate(pattern: CreasePattern) -> float:
    """mu: the largest eigenvalue over faces of M_f^-1 B_f, B_f = sum over the face's corners of
    J_c^T J_c, J_c = [I, -[a_c]x] (a_c the corner's arm, body frame: mu does not turn with the face).

    It bounds the spring and damping operators' rates over all faces together (module notes);
    computed once per pattern, as one batch of 6 x 6 symmetric eigenproblems."""
    return pattern.cached(("spring_hinge", "stiffest_rate"), _build_stiffest_rate)


def _build_stiffest_rate(pattern: CreasePattern) -> float:
    arm = pattern.corner_local[None]  # (1, C, 3)
    c = pattern.n_corners
    polar = np.einsum("nci,nci->nc", arm, arm)[..., None, None] * np.eye(3) - np.einsum("nci,ncj->ncij", arm, arm)
    count = pattern.face_sizes
    moment = face_sums(pattern, arm)[0]
    polar = face_sums(pattern, polar.reshape(1, c, 9))[0].reshape(-1, 3, 3)
    w, v = np.linalg.eigh(pattern.inertia_body)
    inertia_inv_sqrt = (v / np.sqrt(w)[:, None, :]) @ np.swapaxes(v, -1, -2)
    mass_inv_sqrt = 1.0 / np.sqrt(pattern.masses)[:, None, None]
    block = np.zeros((pattern.n_faces, 6, 6))  # M^-1/2 B M^-1/2
    block[:, :3, :3] = (count / pattern.masses)[:, None, None] * np.eye(3)
    # lower-left block: M_rot^-1/2 [moment]x M_trans^-1/2; row j of it is y_j x moment / sqrt(m)
    block[:, 3:, :3] = mass_inv_sqrt * np.cross(inertia_inv_sqrt, moment[:, None, :])
    block[:, :3, 3:] = np.swapaxes(block[:, 3:, :3], -1, -2)
    block[:, 3:, 3:] = inertia_inv_sqrt @ polar @ inertia_inv_sqrt
    return float(np.linalg.eigvalsh(block)[:, -1].max())


def explicit_bound(rate: float, stiffness: float, damping: float) -> float:
    """Largest stable explicit step for the largest mode rate mu: mu k dt^2 + 2 mu D dt < 4 (module
    notes), in a form without cancellation; 2 / (mu D) without springs, 2 / sqrt(mu k) without damping.
    The spring-mesh model's bound has the same form with its own rate."""
    d = max(damping, 0.0)
    return 4.0 / (rate * (d + math.sqrt(d * d + 4.0 * stiffness / rate)))


def explicit_check(rate: float, stiffness: float, damping: float, dt: float, smallest_mass: float) -> StabilityCheck:
    """The bound for `rate` and the sub-steps dt needs to keep within it (sized to STABILITY_MARGIN of it)."""
    bound = explicit_bound(rate, stiffness, damping)
    substeps = 1 if dt < bound else math.ceil(dt / (STABILITY_MARGIN * bound))
    return StabilityCheck(bound, dt, substeps, smallest_mass, rate)


def stability_bound(pattern: CreasePattern, stiffness: float, damping: float) -> float:
    return explicit_bound(stiffest_rate(pattern), stiffness, damping)


def check_stability(pattern: CreasePattern, stiffness: float, damping: float, dt: float) -> StabilityCheck:
    return explicit_check(stiffest_rate(pattern), stiffness, damping, dt, float(pattern.masses.min()))


class DynamicsState:
    """Rigid-body state of every face for N frames at once."""

    def __init__(self, pattern: CreasePattern, poses: Poses):
        self.pattern = pattern
        self.rot = poses.rot.copy()
        self.pos = poses.pos.copy()
        self.vel = np.zeros_like(self.pos)
        self.omega = np.zeros_like(self.pos)
        self.inertia_inv = pattern.inertia_body_inverse

    def poses(self) -> Poses:
        return Poses(self.rot, self.pos)

    def corners(self) -> np.ndarray:
        return self.poses().corners(self.pattern)


def explicit_step(state: DynamicsState, stiffness: float, damping: float, dt: float, rotation_share: float,
                  gravity=None, active=None) -> None:
    """One explicit-Euler step of the paper's equations (5)-(9), in place, on all frames at once."""
    pattern = state.pattern
    force, torque, mat = spring_wrench(state, stiffness, damping)
    masses = pattern.masses[None, :, None]
    if gravity is not None:
        force = force + masses * np.asarray(gravity)
    inertia_inv = mat @ state.inertia_inv @ np.swapaxes(mat, -1, -2)
    vel = state.vel + force / masses * dt
    omega = state.omega + np.einsum("nfij,nfj->nfi", inertia_inv, torque) * dt
    _advance(state, vel, omega, dt, rotation_share, active)


def semi_implicit_step(state: DynamicsState, stiffness: float, damping: float, dt: float, rotation_share: float,
                       gravity=None, active=None) -> None:
    """One step with each face's own spring and damping terms implicit, in place, on all frames.

    `explicit_step` is already symplectic Euler (positions move with the new velocities); what
    limits its dt is that a light face's own damping and spring terms are taken explicitly. Here
    they are linearised and solved for, one 6 x 6 system per face (a block-diagonal
    Baraff-Witkin step): with u = (v, omega), S the rotation-share blend and B = sum over the
    face's corners of w_c J_c^T J_c (J_c maps u to the corner's velocity, w_c = 1 - 1/copies is
    the corner's own weight in its vertex's mean),
        (M + dt D B + dt^2 k B S) du = dt (F - dt k B S u),   u += du.
    The coupling to other faces' copies stays explicit. Each block's own weight is at least the
    sum of its couplings' (2 B - J^T (I - A) J >= 0), so this Jacobi split does not need a small
    dt; measured, the linearised step's spectral radius stays below 1 up to dt = 100 (two faces)
    and dt = 10 (Petal fold), and tests/test_stress.py runs it at k up to 1e6. At rest it has the
    same fixed point as `explicit_step`.
    """
    pattern = state.pattern
    force, torque, mat, arm = _wrench(state, stiffness, damping)
    masses = pattern.masses[None, :, None]
    if gravity is not None:
        force = force + masses * np.asarray(gravity)
    share = np.repeat([1.0 - rotation_share, rotation_share], 3)
    block = own_spring_block(pattern, arm)
    mass = _mass_matrix(pattern, mat)
    u = np.concatenate([state.vel, state.omega], axis=-1)
    lhs = mass + block * (dt * damping + dt * dt * stiffness * share)
    rhs = dt * (np.concatenate([force, torque], axis=-1) - dt * stiffness * np.einsum("nfij,nfj->nfi", block, share * u))
    u = u + np.linalg.solve(lhs, rhs[..., None])[..., 0]
    _advance(state, u[..., :3], u[..., 3:], dt, rotation_share, active)


def _advance(state: DynamicsState, vel, omega, dt: float, rotation_share: float, active) -> None:
    """Move every face with its new velocities (eq. 9's rotation share) and store the new state."""
    pos = state.pos + (1.0 - rotation_share) * vel * dt
    rot = quat_normalize(quat_multiply(quat_from_rotvec(rotation_share * omega * dt), state.rot))
    store_active(state, active, rot=rot, pos=pos, vel=vel, omega=omega)


def own_spring_block(pattern: CreasePattern, arm: np.ndarray) -> np.ndarray:
    """B = sum over each face's corners of w J^T J, J = [I, -[arm]x], (N, F, 6, 6)."""
    w = own_weight(pattern)
    n = arm.shape[0]
    wa = w[None, :, None] * arm
    outer = np.einsum("nci,ncj->ncij", wa, arm)
    polar = np.einsum("nci,nci->nc", wa, arm)[..., None, None] * np.eye(3) - outer
    total = face_sums(pattern, np.broadcast_to(w[None, :, None], (n, len(w), 1)))[..., 0]  # (N, F)
    moment = face_sums(pattern, wa)  # (N, F, 3)
    polar = face_sums(pattern, polar.reshape(n, -1, 9)).reshape(n, -1, 3, 3)
    block = np.zeros(moment.shape[:2] + (6, 6))
    block[..., :3, :3] = total[..., None, None] * np.eye(3)
    block[..., :3, 3:] = -_skew(moment)
    block[..., 3:, :3] = _skew(moment)
    block[..., 3:, 3:] = polar
    return block


def _mass_matrix(pattern: CreasePattern, mat: np.ndarray) -> np.ndarray:
    """Per face diag(m I, R I_body R^T), (N, F, 6, 6)."""
    out = np.zeros(mat.shape[:2] + (6, 6))
    out[..., :3, :3] = pattern.masses[None, :, None, None] * np.eye(3)
    out[..., 3:, 3:] = mat @ pattern.inertia_body @ np.swapaxes(mat, -1, -2)
    return out


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the matrix of v x (.), (..., 3, 3)."""
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


def spring_wrench(state: DynamicsState, stiffness: float, damping: float):
    """Spring force and torque on every face, (N, F, 3) each, and the rotation matrices used."""
    force, torque, mat, _ = _wrench(state, stiffness, damping)
    return force, torque, mat


def _wrench(state: DynamicsState, stiffness: float, damping: float):
    pattern = state.pattern
    f = pattern.face_of_corner
    mat = quat_to_matrix(state.rot)
    arm = np.einsum("ncij,cj->nci", mat[:, f], pattern.corner_local)
    r = state.pos[:, f] + arm
    v = state.vel[:, f] + np.cross(state.omega[:, f], arm)
    spring = stiffness * to_vertex_mean(pattern, r) + damping * to_vertex_mean(pattern, v)
    force = face_sums(pattern, spring)
    torque = face_sums(pattern, np.cross(arm, spring))
    return force, torque, mat, arm


def store_active(state, active, **arrays) -> None:
    """Set the state's arrays, on every frame or only the `active` ones (a boolean mask)."""
    for name, value in arrays.items():
        if active is None:
            setattr(state, name, value)
        else:
            getattr(state, name)[active] = value[active]


def check_finite(state, where: str) -> None:
    for name in ("rot", "pos", "vel", "omega"):
        a = getattr(state, name, None)
        if a is not None and not np.isfinite(a).all():
            frames = np.flatnonzero(~np.isfinite(a).reshape(a.shape[0], -1).all(axis=1))
            raise DivergenceError(f"{where}: the solver produced NaN/Inf in {name} (frames {frames[:5].tolist()}...): "
                                  "lower dt or stiffness, or use solver: projection")
