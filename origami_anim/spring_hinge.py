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
- Stability: linear analysis of one face gives dt < min(m_min / (6 D), D / k). `check_stability`
  states the bound; the caller sub-steps or refuses as the scene asks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gaps import face_sums, vertex_means
from .pattern import CreasePattern
from .poses import Poses, quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix


class StabilityError(ValueError):
    """An explicit step that the stability bound says would blow up, with `stability: refuse`."""


class DivergenceError(FloatingPointError):
    """The integration produced NaN/Inf or blew up: reported, never passed on."""


@dataclass(frozen=True)
class StabilityCheck:
    bound: float  # largest stable dt
    dt: float
    substeps: int  # 1 when dt is within the bound
    smallest_mass: float

    @property
    def stable(self) -> bool:
        return self.substeps == 1

    def describe(self) -> str:
        if self.stable:
            return f"dt {self.dt:g} within the explicit-Euler bound {self.bound:.3g}"
        return (f"dt {self.dt:g} exceeds the explicit-Euler bound {self.bound:.3g} "
                f"(min(m_min / (6 D), D / k), smallest face mass {self.smallest_mass:.3g}): "
                f"split into {self.substeps} sub-steps of {self.dt / self.substeps:.3g}")


STABILITY_MARGIN = 0.9
"""Sub-steps are sized to this share of the bound: at the bound itself the error does not decay."""


def stability_bound(pattern: CreasePattern, stiffness: float, damping: float) -> float:
    m_min = float(pattern.masses.min())
    if damping <= 0:
        return 2.0 * math.sqrt(m_min / (6.0 * stiffness))  # undamped oscillator limit
    return min(m_min / (6.0 * damping), damping / stiffness)


def check_stability(pattern: CreasePattern, stiffness: float, damping: float, dt: float) -> StabilityCheck:
    bound = stability_bound(pattern, stiffness, damping)
    substeps = 1 if dt < bound else math.ceil(dt / (STABILITY_MARGIN * bound))
    return StabilityCheck(bound, dt, substeps, float(pattern.masses.min()))


class DynamicsState:
    """Rigid-body state of every face for N frames at once."""

    def __init__(self, pattern: CreasePattern, poses: Poses):
        self.pattern = pattern
        self.rot = poses.rot.copy()
        self.pos = poses.pos.copy()
        self.vel = np.zeros_like(self.pos)
        self.omega = np.zeros_like(self.pos)
        self.inertia_inv = np.linalg.inv(pattern.inertia_body)

    def poses(self) -> Poses:
        return Poses(self.rot, self.pos)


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
    pos = state.pos + (1.0 - rotation_share) * vel * dt
    rot = quat_normalize(quat_multiply(quat_from_rotvec(rotation_share * omega * dt), state.rot))
    _store(state, active, rot=rot, pos=pos, vel=vel, omega=omega)


def spring_wrench(state: DynamicsState, stiffness: float, damping: float):
    """Spring force and torque on every face, (N, F, 3) each, and the rotation matrices used."""
    pattern = state.pattern
    f = pattern.face_of_corner
    mat = quat_to_matrix(state.rot)
    arm = np.einsum("ncij,cj->nci", mat[:, f], pattern.corner_local)
    r = state.pos[:, f] + arm
    v = state.vel[:, f] + np.cross(state.omega[:, f], arm)
    voc = pattern.vertex_of_corner
    spring = stiffness * (vertex_means(pattern, r)[:, voc] - r) + damping * (vertex_means(pattern, v)[:, voc] - v)
    force = face_sums(pattern, spring)
    torque = face_sums(pattern, np.cross(arm, spring))
    return force, torque, mat


def _store(state, active, **arrays) -> None:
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
