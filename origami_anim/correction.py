"""Raw frames -> corrected frames: run the scene's model and solver on every frame.

`carry: false` corrects every frame independently, all frames at once as arrays. `carry: true`
is the paper's method (sec. 4.1): each frame starts from the corrected previous frame moved toward
the next key. Here that start is the raw frame plus the previous frame's correction, shrunk by
the share of the way to the next key that this frame covers; for linear interpolation that is
exactly "interpolate from the corrected previous frame toward the next key", and it reaches the
key itself at the key's frame for every method.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import projection, spring_hinge
from .gaps import gap_stats
from .interpolate import slerp
from .poses import Poses, quat_conjugate, quat_multiply
from .scene import CorrectionSettings, Scene


@dataclass(frozen=True)
class Solver:
    """How one model/solver pair makes its state, steps it and reads poses back."""

    make_state: Callable
    step: Callable  # (state, settings, active, gravity) -> None
    dynamic: bool  # an explicit time step whose stability must be checked


def _explicit(state, s: CorrectionSettings, active, gravity, substeps: int):
    h = s.dt / substeps
    for _ in range(substeps):
        spring_hinge.explicit_step(state, s.stiffness, s.damping, h, s.rotation_share, gravity, active)


def _projection(state, s: CorrectionSettings, active, gravity, substeps: int):
    projection.projection_step(state, s.relaxation, active)


SOLVERS: dict[tuple[str, str], Solver] = {
    ("spring-hinge", "explicit"): Solver(spring_hinge.DynamicsState, _explicit, dynamic=True),
    ("spring-hinge", "projection"): Solver(projection.ProjectionState, _projection, dynamic=False),
}


class CorrectionError(ValueError):
    """Settings that cannot run (unknown solver, an effect the solver cannot simulate, ...)."""


@dataclass
class CorrectionResult:
    corners: np.ndarray  # (N, C, 3) world corner positions: what every model produces
    poses: Poses | None  # rigid face poses, for models whose faces stay rigid
    iterations: np.ndarray  # (N,) iterations run on each frame
    seconds: float  # wall time of the correction alone
    stability: str = ""  # what the stability check found and did
    substeps: int = 1
    effects: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)

    @property
    def ms_per_frame(self) -> float:
        return 1000.0 * self.seconds / max(len(self.corners), 1)


def correct(scene: Scene, raw: Poses, settings: CorrectionSettings | None = None) -> CorrectionResult:
    s = settings or scene.correction
    if s.model == "none":
        return CorrectionResult(raw.corners(scene.pattern), raw, np.zeros(raw.n_frames, dtype=int), 0.0, "no correction")
    solver = SOLVERS.get((s.model, s.solver))
    if solver is None:
        known = ", ".join(f"{m}/{v}" for m, v in SOLVERS)
        raise CorrectionError(f"correction: no solver {s.solver!r} for model {s.model!r} (available: {known})")
    gravity = _gravity(scene, solver)
    substeps, stability = _stability(scene, s, solver)
    start = time.perf_counter()
    if s.carry:
        poses, iterations = _correct_carried(scene, raw, s, solver, gravity, substeps)
    else:
        poses, iterations = _iterate(scene, raw, s, solver, gravity, substeps)
    seconds = time.perf_counter() - start
    effects = tuple(e.kind for e in scene.effects)
    return CorrectionResult(poses.corners(scene.pattern), poses, iterations, seconds, stability, substeps, effects)


def _gravity(scene: Scene, solver: Solver):
    for effect in scene.effects:
        if effect.kind == "gravity":
            if not solver.dynamic:
                raise CorrectionError("effects: gravity is a force: it needs a dynamics solver "
                                      "(correction.solver: explicit), not projection")
            g = effect.params.get("acceleration", 9.81)
            return np.array([0.0, 0.0, -float(g)]) if np.isscalar(g) else np.asarray(g, dtype=float)
    return None


def _stability(scene: Scene, s: CorrectionSettings, solver: Solver) -> tuple[int, str]:
    if not solver.dynamic:
        return 1, f"{s.solver}: no step size, unconditionally stable"
    check = spring_hinge.check_stability(scene.pattern, s.stiffness, s.damping, s.dt)
    if not check.stable and s.stability == "refuse":
        raise spring_hinge.StabilityError(
            f"correction.dt: {s.dt:g} exceeds the explicit-Euler stability bound {check.bound:.3g} for this pattern "
            f"(min(m_min / (6 D), D / k) with smallest face mass {check.smallest_mass:.3g}, D {s.damping:g}, "
            f"k {s.stiffness:g}); use dt < {check.bound:.3g}, or stability: substep, or solver: projection")
    return check.substeps, check.describe()


def _iterate(scene: Scene, start: Poses, s: CorrectionSettings, solver: Solver, gravity, substeps: int):
    """Run the solver on all frames of `start` at once; returns poses and iterations per frame."""
    state = solver.make_state(scene.pattern, start)
    n = start.n_frames
    iterations = np.zeros(n, dtype=int)
    if s.until_gap is None:
        for _ in range(s.iterations):
            solver.step(state, s, None, gravity, substeps)
        iterations[:] = s.iterations
    else:
        active = _gap_max(scene, state) > s.until_gap
        while active.any() and iterations.max() < s.max_iterations:
            solver.step(state, s, active, gravity, substeps)
            iterations[active] += 1
            active &= _gap_max(scene, state) > s.until_gap
    spring_hinge.check_finite(state, f"correction ({s.model}/{s.solver})")
    return state.poses(), iterations


def _gap_max(scene: Scene, state) -> np.ndarray:
    return gap_stats(scene.pattern, state.poses().corners(scene.pattern))[0]


def carry_weights(scene: Scene) -> np.ndarray:
    """Share of the previous frame's correction each frame keeps: 0 at keys, shrinking toward them."""
    weights = []
    for n in scene.segment_inbetweens():
        j = np.arange(1, n + 1)
        weights.append(np.concatenate([[0.0], (n + 1 - j) / (n + 2 - j)]))
    weights.append([0.0])
    return np.concatenate(weights)


def _correct_carried(scene: Scene, raw: Poses, s: CorrectionSettings, solver: Solver, gravity, substeps: int):
    weights = carry_weights(scene)
    rot, pos = raw.rot.copy(), raw.pos.copy()
    iterations = np.zeros(raw.n_frames, dtype=int)
    d_rot = np.zeros_like(rot[0])
    d_rot[:, 3] = 1.0
    d_pos = np.zeros_like(pos[0])
    identity = d_rot.copy()
    for j in range(raw.n_frames):  # sequential by the method's nature: frame j starts from frame j - 1
        w = np.array([weights[j]])
        start_rot = quat_multiply(slerp(identity, d_rot, w)[0], raw.rot[j])
        start = Poses(start_rot[None], (raw.pos[j] + w[0] * d_pos)[None])
        done, its = _iterate(scene, start, s, solver, gravity, substeps)
        rot[j], pos[j] = done.rot[0], done.pos[0]
        iterations[j] = its[0]
        d_rot = quat_multiply(rot[j], quat_conjugate(raw.rot[j]))
        d_rot = np.where(d_rot[:, 3:] < 0, -d_rot, d_rot)  # the short way: a correction is a small turn
        d_pos = pos[j] - raw.pos[j]
    return Poses(rot, pos), iterations

