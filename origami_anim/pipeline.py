"""The whole flow for one scene: keys -> raw frames -> corrected frames -> metrics.

Each stage is a plain function of the one before (see DESIGN.md); `run` only chains them and
keeps their results and timings together for reports, renders and the Python API.

Frames go through correction and measuring in chunks (`frame_chunks`): with `carry: false` every
frame is independent; carried, a frame on a key (or a held copy of one) starts from its raw pose
whatever came before (its carry weight is 0), so each run of frames from one key to the next is
independent too. A chunk is corrected and measured on its own, its corner arrays dropped once
measured: a run holds the raw and corrected poses and the metrics, never every frame's corners
(they are made again from the poses when asked for, `Run.corrected_corners`). Chunks run in this
process or on workers (`parallel.executor`: processes here, or a Dask cluster) with the same
arithmetic, so the results do not depend on where they ran. Measuring what looks along the frames
(flat folds' sides, angles followed through +-180) happens once all chunks are in
(`metrics.measure.combine`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from origami_anim.correction import CorrectionResult, correct_frames, prepared_solver
from origami_anim.heap import release_free_memory
from origami_anim.interpolation import interpolate, key_frame_indices, schedule
from origami_anim.model.keyframes import Key, resolve_keyframes
from origami_anim.metrics.measure import Metrics, PartMetrics, combine, join_parts, measure_part
from origami_anim.model.poses import Poses
from origami_anim.model.scene import Correction, Scene


@dataclass(frozen=True, eq=False)
class Run:
    scene: Scene
    keys: list[Key]
    raw: Poses
    correction: CorrectionResult
    raw_metrics: Metrics | None
    corrected_metrics: Metrics | None
    timing_ms: dict = field(default_factory=dict)

    @property
    def corrected(self) -> Poses | None:
        """Corrected rigid poses (None for a model whose faces deform: use corrected_corners)."""
        return self.correction.poses

    @property
    def n_frames(self) -> int:
        return self.raw.n_frames

    @property
    def key_frames(self):
        return key_frame_indices(self.scene)

    def raw_corners(self, frames=slice(None)):
        """(n, C, 3): the raw frames' corners (of the frames `frames` only, made from their poses)."""
        return self.raw[frames].corners(self.scene.pattern)

    def corrected_corners(self, frames=slice(None)):
        """(n, C, 3): the corrected faces' corners, of the frames `frames` only (made from their poses
        where the faces are rigid: a few frames' corners cost a few frames' memory)."""
        if self.correction.kept_corners is not None or self.correction.poses is None:
            return self.correction.corners[frames]
        return self.correction.poses[frames].corners(self.scene.pattern)


def deforms(correction: Correction) -> bool:
    """Whether the frames `correction` makes may have bent or stretched faces (its solver is not rigid)."""
    return correction.method is not None and not correction.method.rigid


def run(scene: Scene, settings: Correction | None = None, with_metrics: bool = True, executor=None) -> Run:
    """Interpolate, correct and measure `scene` (with `settings` in place of its own, if given).
    `executor` (`parallel.executor`): where the chunks of frames run, default this process.

    The scene is checked first as a scene file is (`io.scene_checks.validate`): a scene built in
    code with a clockwise face or a misspelt crease raises one SceneError listing every problem."""
    from origami_anim.io.scene_checks import validate
    from origami_anim.parallel import Serial

    if settings is not None:
        scene = replace(scene, correction=settings)
    validate(scene)
    timing = {}
    start = time.perf_counter()
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    timing["interpolate_ms"] = 1000 * (time.perf_counter() - start)
    timed = ChunkedRun(scene, keys, raw, with_metrics)
    results = (executor or Serial()).map(run_chunk, timed.jobs(), timed.shared)
    result, raw_metrics, corrected_metrics = timed.finish(results, timing)
    if raw.rot.nbytes >= RELEASE_FROM_BYTES:
        del results, timed
        release_free_memory()  # the chunks' and the measuring's temporaries (~40 MB at 10,000 faces x 123 frames)
    return Run(scene, keys, raw, result, raw_metrics, corrected_metrics, timing)


RELEASE_FROM_BYTES = 16e6
"""Runs whose raw rotations take this much give the heap's free pages back when done (`heap`)."""


# ------------------------------------------------------------------ chunks
CHUNK_BYTES = 64e6
"""About this much memory for one chunk's arrays in flight (its corners, the solver's state, the
measuring's temporaries: about WORKING_COPIES corner arrays of its frames)."""
WORKING_COPIES = 12
TARGET_CHUNKS = 8
"""Short sequences are still cut into about this many chunks, so that workers share them."""


def frame_chunks(n_frames: int, carry_weights: np.ndarray, carry: bool, n_corners: int,
                 splittable: bool = True) -> list[slice]:
    """Consecutive runs of frames that can be corrected apart (see the module docstring), each of
    at most `chunk_frames` frames where the frames allow (a carried run from one key to the next
    is never cut). The cut depends on the scene only, never on the number of workers."""
    if not splittable or n_frames <= 1:
        return [slice(0, n_frames)]
    size = chunk_frames(n_frames, n_corners)
    if not carry:
        return [slice(s, min(s + size, n_frames)) for s in range(0, n_frames, size)]
    starts = np.union1d([0], np.flatnonzero(np.asarray(carry_weights[:n_frames]) == 0.0)).tolist()
    chunks, first = [], 0
    for start, end in zip(starts, starts[1:] + [n_frames]):
        if start > first and end - first > size:
            chunks.append(slice(first, start))
            first = start
    chunks.append(slice(first, n_frames))
    return chunks


def chunk_frames(n_frames: int, n_corners: int) -> int:
    return max(1, min(math.ceil(n_frames / TARGET_CHUNKS), frames_in_memory(n_corners)))


def frames_in_memory(n_corners: int) -> int:
    """Frames whose working arrays fit CHUNK_BYTES: a chunk is measured this many frames at a time."""
    return max(1, int(CHUNK_BYTES // (WORKING_COPIES * 24 * max(n_corners, 1))))


@dataclass(frozen=True, eq=False)
class ChunkShared:
    """What every chunk of one run needs (sent to each worker once)."""

    pattern: object
    correction: Correction
    solver: object  # prepared for the whole run; None for model: none
    start_angles: np.ndarray
    deforming: bool
    with_metrics: bool
    keep_crossings: bool = False  # contact on: the crossing pairs are kept for its report (`contact_measures`)


@dataclass(frozen=True, eq=False)
class ChunkJob:
    frames: slice
    raw: Poses
    weights: np.ndarray


@dataclass(frozen=True, eq=False)
class ChunkResult:
    frames: slice
    poses: Poses | None  # rigid faces: the corrected poses
    corners: np.ndarray | None  # faces that deform: the corrected corners
    iterations: np.ndarray
    seconds: float  # the correction's time
    measure_seconds: float
    raw_metrics: PartMetrics | None
    corrected_metrics: PartMetrics | None
    effect_seconds: dict = field(default_factory=dict)  # wall seconds inside each timed effect (contact)


def run_chunk(job: ChunkJob, shared: ChunkShared) -> ChunkResult:
    """Correct and measure one chunk of frames (in this process or on a worker)."""
    pattern, solver = shared.pattern, shared.solver
    start = time.perf_counter()
    if solver is None:
        poses, corners, iterations = job.raw, None, np.zeros(job.raw.n_frames, dtype=int)
    else:
        chunk_solver = solver.restricted(job.frames)
        corners, poses, iterations = correct_frames(chunk_solver, pattern, job.raw, job.weights, shared.correction)
        corners = corners if poses is None else None  # rigid faces: corners are made from the poses
    effect_seconds = {} if solver is None else chunk_solver.effect_seconds()
    seconds = time.perf_counter() - start
    raw_part = corrected_part = None
    if shared.with_metrics:  # a few frames at a time: a carried chunk may be long
        step = frames_in_memory(pattern.n_corners)
        parts = [slice(s, s + step) for s in range(0, job.raw.n_frames, step)]
        keep = shared.keep_crossings
        raw_part = join_parts([measure_part(pattern, job.raw[p].corners(pattern), False, keep) for p in parts])
        if solver is None:
            corrected_part = raw_part
        else:
            corrected_part = join_parts([measure_part(pattern, corners[p] if corners is not None else
                                                      poses[p].corners(pattern), shared.deforming, keep)
                                         for p in parts])
    return ChunkResult(job.frames, poses if corners is None else None, corners, iterations, seconds,
                       time.perf_counter() - start - seconds, raw_part, corrected_part, effect_seconds)


def _joined_poses(results: list[ChunkResult]) -> Poses:
    """The chunks' corrected poses in one sequence, each chunk's own copy let go once it is in
    (`results` keeps the rest): the whole and one chunk at a time, never the whole twice."""
    faces, n = results[0].poses.n_faces, sum(r.poses.n_frames for r in results)
    out = Poses(np.empty((n, faces, 4)), np.empty((n, faces, 3)))
    for i in range(len(results)):
        frames, rot, pos = results[i].frames, results[i].poses.rot, results[i].poses.pos
        results[i] = replace(results[i], poses=None)
        out.rot[frames] = rot
        del rot  # each array goes once copied: a chunk's rotations or its positions in flight, not both
        out.pos[frames] = pos
        del pos
    return out


def _taken(results: list[ChunkResult], name: str) -> list:
    """The chunks' `name` (their measured parts), taken out of `results` so that they go once joined."""
    parts = [getattr(r, name) for r in results]
    results[:] = [replace(r, **{name: None}) for r in results]
    return parts


def _summed_effect_seconds(results: list[ChunkResult]) -> dict[str, float]:
    total: dict[str, float] = {}
    for r in results:
        for kind, seconds in r.effect_seconds.items():
            total[kind] = total.get(kind, 0.0) + seconds
    return total


class ChunkedRun:
    """One run cut into chunks: the jobs, and their results put back together in frame order."""

    def __init__(self, scene: Scene, keys, raw: Poses, with_metrics: bool):
        self.scene, self.raw = scene, raw
        self.plan = schedule(scene, keys)
        self.start = time.perf_counter()
        method = scene.correction.method
        solver = None if method is None else prepared_solver(scene.pattern, raw, self.plan, scene.correction)
        self.prepare_seconds = time.perf_counter() - self.start
        self.weights = self.plan.carry_weights[:raw.n_frames]
        contact = solver is not None and any(e.kind == "contact" for e in scene.effects)
        self.shared = ChunkShared(scene.pattern, scene.correction, solver, keys[0].angles, deforms(scene.correction),
                                  with_metrics, contact)
        self.chunks = frame_chunks(raw.n_frames, self.weights, scene.correction.carry and solver is not None,
                                   scene.pattern.n_corners, solver is None or solver.splittable)

    def jobs(self) -> list[ChunkJob]:
        return [ChunkJob(c, self.raw[c], self.weights[c]) for c in self.chunks]

    def finish(self, results: list[ChunkResult], timing: dict):
        scene, solver = self.scene, self.shared.solver
        seconds = self.prepare_seconds + sum(r.seconds for r in results)
        iterations = np.concatenate([r.iterations for r in results])
        if solver is None:
            result = CorrectionResult(None, self.raw, iterations, 0.0, "no correction", pattern=scene.pattern)
        else:
            rigid = results[0].poses is not None
            poses = _joined_poses(results) if rigid else None
            corners = None if rigid else np.concatenate([r.corners for r in results])
            result = CorrectionResult(corners, poses, iterations, seconds, solver.describe_stability(),
                                      solver.substeps_per_step, tuple(t.kind for t in solver.effects), scene.pattern,
                                      _summed_effect_seconds(results))
        timing["correct_ms"] = 1000 * result.seconds
        timing["correct_ms_per_frame"] = result.ms_per_frame
        raw_metrics = corrected_metrics = None
        if self.shared.with_metrics:
            first = self.shared.start_angles
            # Joined in a call of their own, so the chunks' parts (crease angles: 19.5 MB a sequence at
            # 10,000 faces x 123 frames) go before the angles are followed, not held by this call's arguments.
            raw_metrics = combine(scene.pattern, [join_parts(_taken(results, "raw_metrics"))], first)
            if solver is not None and self.raw.rot.nbytes >= RELEASE_FROM_BYTES:
                release_free_memory()  # the raw parts' pages (~10 MB here), before the corrected angles are followed
            corrected_metrics = (raw_metrics if solver is None else
                                 combine(scene.pattern, [join_parts(_taken(results, "corrected_metrics"))], first))
            timing["measure_ms"] = 1000 * sum(r.measure_seconds for r in results)
        timing["run_ms"] = 1000 * (time.perf_counter() - self.start)
        return result, raw_metrics, corrected_metrics
