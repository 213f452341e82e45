"""The whole flow for one scene: keys -> raw frames -> corrected frames -> metrics.

Each stage is a plain function of the one before (see DESIGN.md); `run` only chains them and
keeps their results and timings together for reports, renders and the Python API.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from origami_anim.correction import CorrectionResult, correct
from origami_anim.interpolation import interpolate, key_frame_indices, schedule
from origami_anim.model.keyframes import Key, resolve_keyframes
from origami_anim.metrics.measure import Metrics, measure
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
    def key_frames(self):
        return key_frame_indices(self.scene)

    def raw_corners(self):
        return self.raw.corners(self.scene.pattern)

    def corrected_corners(self):
        return self.correction.corners


def deforms(correction: Correction) -> bool:
    """Whether the frames `correction` makes may have bent or stretched faces (its solver is not rigid)."""
    return correction.method is not None and not correction.method.rigid


def run(scene: Scene, settings: Correction | None = None, with_metrics: bool = True) -> Run:
    """Interpolate, correct and measure `scene` (with `settings` in place of its own, if given).

    The scene is checked first as a scene file is (`io.scene_checks.validate`): a scene built in
    code with a clockwise face or a misspelt crease raises one SceneError listing every problem."""
    from origami_anim.io.scene_checks import validate

    if settings is not None:
        scene = replace(scene, correction=settings)
    validate(scene)
    timing = {}
    start = time.perf_counter()
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    timing["interpolate_ms"] = 1000 * (time.perf_counter() - start)
    result = correct(scene.pattern, raw, schedule(scene, keys), scene.correction)
    timing["correct_ms"] = 1000 * result.seconds
    timing["correct_ms_per_frame"] = result.ms_per_frame
    raw_metrics = corrected_metrics = None
    if with_metrics:
        start = time.perf_counter()
        first = keys[0].angles
        raw_metrics = measure(scene.pattern, raw.corners(scene.pattern), first, deforming=False)  # rigid poses
        corrected_metrics = measure(scene.pattern, result.corners, first, deforming=deforms(scene.correction))
        timing["measure_ms"] = 1000 * (time.perf_counter() - start)
    return Run(scene, keys, raw, result, raw_metrics, corrected_metrics, timing)
