"""Raw frames -> corrected frames: run the scene's model and solver on every frame.

`carry: false` corrects every frame independently, all frames at once as arrays. `carry: true`
is the paper's method (sec. 4.1): each frame starts from the corrected previous frame moved toward
the next key. Here that start is the raw frame plus the previous frame's correction, shrunk by
the share of the way to the next key that this frame covers; for linear interpolation that is
exactly "interpolate from the corrected previous frame toward the next key", and it reaches the
key itself at the key's frame for every method. For a rigid model the correction carried is each
face's rigid motion (raw -> corrected); for a model whose faces deform (spring-mesh) it is each
corner's offset (corrected corners - raw corners).

Every solver's state has `.corners()` (N, C, 3); rigid ones also `.poses()`, and the result then
holds poses too (`CorrectionResult.poses` is None for spring-mesh: its corners are the output).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from origami_anim.solvers import kinematic
from origami_anim.metrics import measure as metrics
from origami_anim.solvers import projection
from origami_anim.solvers import spring_hinge
from origami_anim.solvers import spring_mesh
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.interpolate import slerp
from origami_anim.model.poses import Poses, quat_conjugate, quat_multiply
from origami_anim.model.scene import CorrectionSettings, Scene


@dataclass(frozen=True)
class Solver:
    """How one model/solver pair makes its state, steps it and reads corners (and poses) back."""

    make_state: Callable  # (pattern, poses) -> state with .corners() (and .poses() if rigid); deforming
    # models also take (pattern, None, corners=...) for a carried start
    step: Callable  # (state, settings, active, gravity, substeps) -> None
    dynamic: bool  # integrates forces over a time step (can take gravity)
    rigid: bool = True  # faces stay rigid: the state has poses
    stability: Callable | None = None  # (pattern, k, D, dt) -> StabilityCheck, for a conditionally stable step
    needs_fold_sides: bool = False  # make_state also takes the root face and each crease's side per frame


def _substepped(step, takes_share: bool):
    def run(state, s: CorrectionSettings, active, gravity, substeps: int):
        h = s.dt / substeps
        share = (s.rotation_share,) if takes_share else ()
        for _ in range(substeps):
            step(state, s.stiffness, s.damping, h, *share, gravity, active)
    return run


def _projection(state, s: CorrectionSettings, active, gravity, substeps: int):
    projection.projection_step(state, s.relaxation, active, s.momentum)


def _kinematic(state, s: CorrectionSettings, active, gravity, substeps: int):
    kinematic.kinematic_step(state, active)


SOLVERS: dict[tuple[str, str], Solver] = {
    ("spring-hinge", "explicit"): Solver(spring_hinge.DynamicsState, _substepped(spring_hinge.explicit_step, True),
                                         dynamic=True, stability=spring_hinge.check_stability),
    ("spring-hinge", "semi-implicit"): Solver(spring_hinge.DynamicsState,
                                              _substepped(spring_hinge.semi_implicit_step, True), dynamic=True),
    ("spring-hinge", "projection"): Solver(projection.ProjectionState, _projection, dynamic=False),
    ("spring-hinge", "kinematic"): Solver(lambda pattern, poses, corners=None, root=0, hint=None:
                                          kinematic.KinematicState(pattern, poses, root, hint),
                                          _kinematic, dynamic=False, needs_fold_sides=True),
    ("spring-mesh", "explicit"): Solver(spring_mesh.MeshState, _substepped(spring_mesh.explicit_step, False),
                                        dynamic=True, rigid=False, stability=spring_mesh.check_stability),
    ("spring-mesh", "semi-implicit"): Solver(spring_mesh.MeshState, _substepped(spring_mesh.semi_implicit_step, False),
                                             dynamic=True, rigid=False),
}


MAX_SUBSTEPS = 10_000
"""Beyond this many explicit sub-steps per step (a 1e-8 face needs millions) the run is refused:
it would grind for hours without a word."""

GROWTH_LIMIT = 1e6
"""A dynamics run whose gap energy grows by this factor has blown up, finite or not."""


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
    context = _context(scene, fold_sides(scene, raw)) if solver.needs_fold_sides else {}
    if not s.carry:
        state, iterations = _iterate(scene, raw, None, s, solver, gravity, substeps, context)
        corners, poses = state.corners(), state.poses() if solver.rigid else None
    elif solver.rigid:
        poses, iterations = _correct_carried(scene, raw, s, solver, gravity, substeps, context)
        corners = poses.corners(scene.pattern)
    else:
        corners, iterations = _correct_carried_corners(scene, raw, s, solver, gravity, substeps)
        poses = None
    seconds = time.perf_counter() - start
    effects = tuple(e.kind for e in scene.effects)
    return CorrectionResult(corners, poses, iterations, seconds, stability, substeps, effects)


def _gravity(scene: Scene, solver: Solver):
    for effect in scene.effects:
        if effect.kind == "gravity":
            if not solver.dynamic:
                raise CorrectionError("effects: gravity is a force: it needs a dynamics solver "
                                      "(correction.solver: explicit or semi-implicit), not projection")
            if "vector" in effect.params:  # as a scene file gives it: acceleration times unit direction
                return np.asarray(effect.params["vector"], dtype=float)
            g = float(effect.params.get("acceleration", 9.81))
            direction = np.asarray(effect.params.get("direction", (0.0, 0.0, -1.0)), dtype=float)
            return g * direction / np.linalg.norm(direction)
    return None


def _stability(scene: Scene, s: CorrectionSettings, solver: Solver) -> tuple[int, str]:
    if not solver.dynamic:
        return 1, f"{s.solver}: no step size, unconditionally stable"
    if solver.stability is None:
        return 1, f"{s.solver}: dt {s.dt:g}, each face's own springs taken implicitly: stable at any dt"
    check = solver.stability(scene.pattern, s.stiffness, s.damping, s.dt)
    if check.substeps > MAX_SUBSTEPS:
        raise spring_hinge.StabilityError(
            f"correction.dt: {s.dt:g} would need {check.substeps} explicit sub-steps per step (stability bound "
            f"{check.bound:.3g} for this pattern's stiffest face at k {s.stiffness:g}, D {s.damping:g}), more than "
            f"the {MAX_SUBSTEPS} a run can afford; use solver: semi-implicit, projection or kinematic, "
            f"or dt < {MAX_SUBSTEPS * check.bound * spring_hinge.STABILITY_MARGIN:.3g}")
    if not check.stable and s.stability == "refuse":
        raise spring_hinge.StabilityError(
            f"correction.dt: {s.dt:g} exceeds the explicit-Euler stability bound {check.bound:.3g} for this pattern "
            f"(4 / (mu (D + sqrt(D^2 + 4 k / mu))) with stiffest face rate mu {check.rate:.3g}, D {s.damping:g}, "
            f"k {s.stiffness:g}); use dt < {check.bound:.3g}, or stability: substep, or solver: semi-implicit "
            "or projection")
    return check.substeps, check.describe()


def _iterate(scene: Scene, start: Poses | None, corners, s: CorrectionSettings, solver: Solver, gravity,
             substeps: int, context: dict | None = None):
    """Run the solver on all frames of `start` (poses, or corners for a deforming model) at once;
    returns the final state and the iterations run on each frame. `context`: what a solver that
    needs fold sides takes (its root face and the crease sides of these frames)."""
    if corners is not None:
        state = solver.make_state(scene.pattern, None, corners=corners)
    else:
        state = solver.make_state(scene.pattern, start, **(context or {}))
    first = state.corners()
    before = gap_energy(scene.pattern, first) if solver.dynamic else None
    iterations = np.zeros(len(first), dtype=int)
    if s.until_gap is None:
        for _ in range(s.iterations):
            solver.step(state, s, None, gravity, substeps)
        iterations[:] = s.iterations
    else:
        active = gap_stats(scene.pattern, first)[0] > s.until_gap
        while active.any() and iterations.max() < s.max_iterations:
            solver.step(state, s, active, gravity, substeps)
            iterations[active] += 1
            active &= _gap_max(scene, state) > s.until_gap
    spring_hinge.check_finite(state, f"correction ({s.model}/{s.solver})")
    if before is not None and gravity is None:
        _check_growth(scene, state, before, s)
    return state, iterations


def _check_growth(scene: Scene, state, before: np.ndarray, s: CorrectionSettings) -> None:
    """Springs alone cannot add energy: a gap energy grown a millionfold is a blow-up, finite or not."""
    floor = (1e-9 * scene.pattern.sheet_size) ** 2 * scene.pattern.n_corners
    after = gap_energy(scene.pattern, state.corners())
    grown = after > GROWTH_LIMIT * (before + floor)
    if grown.any():
        frames = np.flatnonzero(grown)
        raise spring_hinge.DivergenceError(
            f"correction ({s.model}/{s.solver}): the gap energy grew {float(after[frames[0]] / (before[frames[0]] + floor)):.3g}"
            f"-fold on frames {frames[:5].tolist()}: the integration blew up; lower dt or stiffness, or use "
            "solver: semi-implicit, projection or kinematic")


def _gap_max(scene: Scene, state) -> np.ndarray:
    return gap_stats(scene.pattern, state.corners())[0]


def carry_weights(scene: Scene) -> np.ndarray:
    """Share of the previous frame's correction each frame keeps: 0 at keys (and held copies),
    shrinking toward the next key as (1 - t) / (1 - t_previous), so the carried correction is
    (1 - t) of the key's own and reaches 0 at the next key whatever the easing."""
    from origami_anim.interpolate import frame_schedule

    t = frame_schedule(scene).t
    previous = np.concatenate([[0.0], t[:-1]])
    return np.where(t == 0.0, 0.0, (1.0 - t) / (1.0 - previous))


def fold_sides(scene: Scene, raw: Poses) -> np.ndarray:
    """Each crease's side (+-1) on every raw frame, followed from the first key along the frames."""
    from origami_anim.model.keyframes import resolve_keyframes

    first = resolve_keyframes(scene)[0].angles
    return np.sign(metrics.continuous_fold_angles(scene.pattern, raw.corners(scene.pattern), first))


def _context(scene: Scene, sides: np.ndarray) -> dict:
    """What a solver that needs fold sides takes: its root face and the crease sides of the frames."""
    roots = [k.root for k in scene.keyframes]
    root = max(set(roots), key=roots.count)  # the face the keys hold still most often
    return {"root": root, "hint": sides}


def _correct_carried(scene: Scene, raw: Poses, s: CorrectionSettings, solver: Solver, gravity, substeps: int,
                     context: dict):
    """Carry each face's rigid correction (raw -> corrected) into the next frame's start."""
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
        frame_context = {**context, "hint": context["hint"][j:j + 1]} if context else {}
        state, its = _iterate(scene, start, None, s, solver, gravity, substeps, frame_context)
        done = state.poses()
        rot[j], pos[j] = done.rot[0], done.pos[0]
        iterations[j] = its[0]
        d_rot = quat_multiply(rot[j], quat_conjugate(raw.rot[j]))
        d_rot = np.where(d_rot[:, 3:] < 0, -d_rot, d_rot)  # the short way: a correction is a small turn
        d_pos = pos[j] - raw.pos[j]
    return Poses(rot, pos), iterations


def _correct_carried_corners(scene: Scene, raw: Poses, s: CorrectionSettings, solver: Solver, gravity,
                             substeps: int):
    """Carry each corner's offset (corrected - raw) into the next frame's start: for deforming models."""
    weights = carry_weights(scene)
    raw_corners = raw.corners(scene.pattern)
    out = raw_corners.copy()
    iterations = np.zeros(raw.n_frames, dtype=int)
    offset = np.zeros_like(raw_corners[0])
    for j in range(raw.n_frames):  # sequential: frame j starts from frame j - 1
        start = raw_corners[j] + weights[j] * offset
        state, its = _iterate(scene, None, start[None], s, solver, gravity, substeps)
        out[j] = state.corners()[0]
        iterations[j] = its[0]
        offset = out[j] - raw_corners[j]
    return out, iterations
