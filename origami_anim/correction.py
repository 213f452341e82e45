"""Raw frames -> corrected frames: run the scene's solver on every frame.

`correct(pattern, raw, schedule, correction)` takes what it needs: the pattern, the raw poses,
the schedule interpolation laid the frames out by (key frames, carry weights) and the
correction settings (a solver object, `solvers`, and the iteration loop around it). It refuses
at once what the solver's `problems()` name (as `validate` does first), prepares the solver for
the run, then runs one iteration loop, on all frames at once or carried frame by frame.

`carry: false` corrects every frame independently, all frames at once as arrays. `carry: true`
is the paper's method (sec. 4.1): each frame starts from the corrected previous frame moved toward
the next key. Here that start is the raw frame plus the previous frame's correction, shrunk by
the share of the way to the next key that this frame covers; for linear interpolation that is
exactly "interpolate from the corrected previous frame toward the next key", and it reaches the
key itself at the key's frame for every method. For a rigid model the correction carried is each
face's rigid motion (raw -> corrected); for a model whose faces deform (spring-mesh) it is each
corner's offset (corrected corners - raw corners): the solver's frames mixin says which.

Smooth in time (issue 8): carried frame by frame, a segment (the frames after a key up to the
next) whose corrected corners step anywhere faster than `STEP_LIMIT` x its largest raw step is
corrected again (`_carried_by_frame`). Without contact the carried correction can drift onto
another branch of the mechanism and snap back at the key (a held-out bird base, kinematic solver:
69x); carried backward from the key, the segment follows the raw path (1.18x), and the smoother
way is kept. With contact a key is met as closely as thickness allows, not as written, and the
frames before it did not know where: the segment is run again from the same contact state with its
carried correction blended toward the key's as corrected (Petal fold with contact: 2.49x -> 1.02x,
the key where it was). Segments that do not pop are corrected once, as before.

Keys with contact (`benchmarks/newton_contact.py --reclose`): the Petal fold's last key (a stack of
up to six layers, every hinge closed to 1e-10, layers T apart) turns 14 degrees at T = 0.005. Not a
local minimum of the closing: its pose closed again at T = 0.0005, 0.001, 0.0025, 0.005 in turn,
pulled toward the key, turns 4.1, 5.9, 9.6, 13.8 degrees, like sqrt(T): the flat-folded stack is
rigid to first order (a flex keeps the layers coplanar), so opening them T apart takes angles of
order sqrt(T / size). The preliminary base's 3.2 degrees go linearly with T (0.5 at 0.0005); the
half-lifted flap's stay 2.2 down to T = 0.0001, held by two edge pairs the fold stacked in an
order the written key cannot take with rigid faces.

`CorrectionResult.poses` is None for spring-mesh: its corners are the output.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from origami_anim.errors import CorrectionError, DivergenceError
from origami_anim.interpolation import Schedule, carry_weights as _carry_weights, frame_schedule, schedule as _schedule
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.metrics.smoothness import STEP_LIMIT
from origami_anim.model.poses import Poses
from origami_anim.model.scene import Correction, Scene
from origami_anim.solvers import MAX_SUBSTEPS, SOLVERS, Solver  # noqa: F401  (MAX_SUBSTEPS, SOLVERS: re-exported)

RECORRECT_ABOVE = STEP_LIMIT
"""A carried segment whose corrected corners step faster than this x its largest raw step is
corrected again (`_carried_by_frame`); infinity corrects every segment once (benchmarks compare)."""

GROWTH_LIMIT = 1e6
"""A dynamics run whose gap energy grows by this factor has blown up, finite or not."""

__all__ = ["GROWTH_LIMIT", "MAX_SUBSTEPS", "SOLVERS", "CorrectionError", "CorrectionResult", "carry_weights",
           "correct", "correct_frames", "correct_scene", "iterate", "prepared_solver", "scene_problems"]


@dataclass
class CorrectionResult:
    kept_corners: np.ndarray | None  # (N, C, 3) world corner positions, or None where only rigid poses were kept
    poses: Poses | None  # rigid face poses, for models whose faces stay rigid
    iterations: np.ndarray  # (N,) iterations run on each frame
    seconds: float  # wall time of the correction alone
    stability: str = ""  # what the stability check found and did
    substeps: int = 1
    effects: tuple[str, ...] = ()
    pattern: object = field(default=None, repr=False)  # whose corners the poses place (with kept_corners None)
    effect_seconds: dict = field(default_factory=dict)  # wall seconds inside each timed effect (contact)

    @property
    def corners(self) -> np.ndarray:
        """(N, C, 3) world corner positions: what every model produces (made from the poses when not kept)."""
        return self.kept_corners if self.kept_corners is not None else self.poses.corners(self.pattern)

    @property
    def ms_per_frame(self) -> float:
        return 1000.0 * self.seconds / max(len(self.iterations), 1)


def correct(pattern, raw: Poses, schedule: Schedule, correction: Correction) -> CorrectionResult:
    """Correct the raw frames of `pattern` with `correction` (its solver assembled with its effects)."""
    if correction.method is None:
        return CorrectionResult(raw.corners(pattern), raw, np.zeros(raw.n_frames, dtype=int), 0.0, "no correction")
    start = time.perf_counter()
    solver = prepared_solver(pattern, raw, schedule, correction)
    corners, poses, iterations = correct_frames(solver, pattern, raw, schedule.carry_weights[:raw.n_frames], correction)
    corners = poses.corners(pattern) if corners is None else corners
    seconds = time.perf_counter() - start
    return CorrectionResult(corners, poses, iterations, seconds, solver.describe_stability(),
                            solver.substeps_per_step, tuple(t.kind for t in solver.effects), pattern=pattern,
                            effect_seconds=solver.effect_seconds())


def prepared_solver(pattern, raw: Poses, schedule: Schedule, correction: Correction) -> Solver:
    """The scene's solver bound to this run over all of `raw` (refusing what its `problems()` name)."""
    solver = correction.method
    problems = solver.problems(pattern)
    if problems:
        raise problems[0].exception()
    return solver.prepare(pattern, raw, schedule)


def correct_frames(solver: Solver, pattern, raw: Poses, weights: np.ndarray, correction: Correction):
    """(corners, poses, iterations) of the frames `raw` with a prepared solver (restricted to
    these frames, `Solver.restricted`) and their carry weights: all at once or carried. Carried
    rigid frames come back without corners (None): they are the poses' own."""
    frames = solver.frames(pattern, raw)
    if correction.carry:
        return _carried(solver, pattern, frames, weights, correction)
    state, iterations = iterate(solver, pattern, frames, correction)
    corners, poses = solver.finish(pattern, state)
    return corners, poses, iterations


def correct_scene(scene: Scene, raw: Poses, settings: Correction | None = None) -> CorrectionResult:
    """`correct` for a whole scene (the API `oa.correct(scene, raw)`), with `settings` in place of its own."""
    from origami_anim.model.keyframes import resolve_keyframes

    if settings is not None:
        scene = replace(scene, correction=settings)  # re-assembles the scene's effects into it
    return correct(scene.pattern, raw, _schedule(scene, resolve_keyframes(scene)), scene.correction)


def scene_problems(scene: Scene) -> list:
    """What a run of this scene would refuse (`SettingProblem`s with their place in a scene file)."""
    return scene.problems()


def iterate(solver: Solver, pattern, start, loop: Correction, frames: slice = slice(None)):
    """Run a prepared solver on all frames of `start` at once: the final state and the iterations
    run on each frame. `loop` gives the count, or the gap to stop at (`until_gap`, `max_iterations`)."""
    state = solver.init(pattern, start, frames)
    first = solver.corners(state)
    before = gap_energy(pattern, first) if solver.dynamic else None
    iterations = np.zeros(len(first), dtype=int)
    if loop.until_gap is None:
        for _ in range(loop.iterations):
            solver.step(state, None)
        iterations[:] = loop.iterations
    else:
        active = gap_stats(pattern, first)[0] > loop.until_gap
        while active.any() and iterations.max() < loop.max_iterations:
            solver.step(state, active)
            iterations[active] += 1
            active &= gap_stats(pattern, solver.corners(state))[0] > loop.until_gap
    _check_finite(state, f"correction ({solver.label()})")
    if before is not None and not solver.effects:
        _check_growth(pattern, solver, state, before)
    return state, iterations


def _carried(solver: Solver, pattern, raw, weights: np.ndarray, loop: Correction):
    """Carry each frame's correction into the next frame's start (sequential by the method's nature).
    A solver with a compiled carried loop (`carried`, optional) runs a fixed iteration count in it."""
    compiled = getattr(solver, "carried", None)
    done = compiled(pattern, raw, weights, loop.iterations) if compiled and loop.until_gap is None else None
    return done if done is not None else _carried_by_frame(solver, pattern, raw, weights, loop)


def _carried_by_frame(solver: Solver, pattern, raw, weights: np.ndarray, loop: Correction):
    """Frame by frame, a segment (the frames after a key up to the next) at a time. A segment that
    steps anywhere faster than `STEP_LIMIT` x its largest raw step (issue 8: a carried correction
    that drifts from the raw path, then snaps to the key) is corrected again:

    - a run that carries more than the correction from frame to frame (contact's last sheet, so
      its frames must be reached in order) may meet a key away from the written one: the segment
      is run again from the same state, its carried correction blended toward the key's as
      corrected (`Solver.carried_start`'s `toward`), so the key is approached over the segment;
    - otherwise, for a solver that is not a simulation in time (dynamics solvers integrate
      forward: what trails behind the keys is theirs), the segment is also carried backward, from
      its key toward the previous one (each frame from the one after it, the correction shrinking
      to nothing at the previous key): both ways meet both keys as written.

    The second way is kept only where it steps less than the first; else the first way's frames
    stand (and, with contact, the run's state at their end)."""
    out = solver.new_output(raw)
    iterations = np.zeros(len(weights), dtype=int)
    correction = solver.no_correction(raw)
    for frames in _segments(weights):
        mark = solver.carry_mark()
        before = correction
        correction = _carry_segment(solver, pattern, raw, weights, loop, frames, out, iterations, before)
        ratio = _step_ratio(solver, pattern, raw, out, frames)
        if ratio <= RECORRECT_ABOVE:
            continue
        if mark is None and solver.dynamic:
            continue  # a simulation runs forward in time: its trail behind the keys is its own
        first, first_iterations, first_correction = solver.copy_frames(out, frames), iterations[frames].copy(), correction
        if mark is not None:
            first_mark = solver.carry_mark()
            solver.carry_rewind(mark)
            toward = solver.correction_of(raw, frames.stop - 1, out)
            correction = _carry_segment(solver, pattern, raw, weights, loop, frames, out, iterations, before, toward)
        else:
            _carry_backward(solver, pattern, raw, weights, loop, frames, out, iterations)
        if _step_ratio(solver, pattern, raw, out, frames) >= ratio:  # no better: the first way stands
            solver.put_frames(out, first, frames)
            iterations[frames], correction = first_iterations, first_correction
            if mark is not None:
                solver.carry_rewind(first_mark)
    corners, poses = solver.carried_result(pattern, out)
    return corners, poses, iterations


def _carry_segment(solver, pattern, raw, weights, loop, frames: slice, out, iterations, correction, toward=None):
    """Frames `frames` corrected in turn, each from the one before (stored in `out`); the last one's correction."""
    for j in range(frames.start, frames.stop):
        _correct_frame(solver, pattern, raw, loop, j, solver.carried_start(raw, j, correction, weights[j], toward),
                       out, iterations)
        correction = solver.correction_of(raw, j, out)
    return correction


def _carry_backward(solver, pattern, raw, weights, loop, frames: slice, out, iterations) -> None:
    """The segment's frames corrected from its key back toward the previous key, each from the one
    after it: frame j keeps t_j / t_(j+1) of its correction (t the share of the way from the
    previous key, 1 - the product of the carry weights since it), nothing at the previous key."""
    progress = 1.0 - np.cumprod(weights[frames])  # t of each frame of the segment; 1 at its key
    correction = solver.no_correction(raw)
    for i in range(frames.stop - frames.start - 1, -1, -1):
        j = frames.start + i
        keep = 0.0 if i == len(progress) - 1 else progress[i] / progress[i + 1]
        _correct_frame(solver, pattern, raw, loop, j, solver.carried_start(raw, j, correction, keep), out, iterations)
        correction = solver.correction_of(raw, j, out)


def _correct_frame(solver, pattern, raw, loop, j: int, start, out, iterations) -> None:
    state, its = iterate(solver, pattern, start, loop, slice(j, j + 1))
    solver.store(out, j, state)
    iterations[j] = its[0]


def _segments(weights: np.ndarray) -> list[slice]:
    """The frames up to and including each key (weight 0), and any frames after the last key."""
    ends = np.flatnonzero(np.asarray(weights) == 0) + 1
    bounds = np.unique(np.concatenate([[0], ends, [len(weights)]]))
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def _step_ratio(solver: Solver, pattern, raw, out, frames: slice) -> float:
    """The segment's worst corrected corner step (from the frame before it on) over its largest raw
    step (`metrics.smoothness`); 0 for a key alone or held (nothing to blend over)."""
    from origami_anim.metrics.smoothness import corner_steps

    if frames.start == 0 or frames.stop - frames.start < 2:
        return 0.0
    span = slice(frames.start - 1, frames.stop)
    raw_step = corner_steps(raw[span].corners(pattern) if isinstance(raw, Poses) else raw[span]).max()
    step = corner_steps(solver.carried_corners(pattern, out, span)).max()
    return float(step / raw_step) if raw_step > 0 else (np.inf if step > 0 else 0.0)


def _check_finite(state, where: str) -> None:
    from origami_anim.solvers.spring_hinge import check_finite

    check_finite(state, where)


def _check_growth(pattern, solver: Solver, state, before: np.ndarray) -> None:
    """Springs alone cannot add energy: a gap energy grown a millionfold is a blow-up, finite or not."""
    floor = (1e-9 * pattern.sheet_size) ** 2 * pattern.n_corners
    after = gap_energy(pattern, solver.corners(state))
    grown = after > GROWTH_LIMIT * (before + floor)
    if grown.any():
        frames = np.flatnonzero(grown)
        raise DivergenceError(
            f"correction ({solver.label()}): the gap energy grew {float(after[frames[0]] / (before[frames[0]] + floor)):.3g}"
            f"-fold on frames {frames[:5].tolist()}: the integration blew up; lower dt or stiffness, or use "
            "solver: semi-implicit, projection or kinematic")


def carry_weights(scene: Scene) -> np.ndarray:
    """Share of the previous frame's correction each frame keeps: 0 at keys and their held copies,
    shrinking toward the next key (`interpolate.carry_weights`)."""
    return _carry_weights(frame_schedule(scene))
