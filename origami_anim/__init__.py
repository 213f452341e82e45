"""origami-anim: keyframed origami folds, interpolated, corrected by a spring-hinge model, measured
and rendered.

The flow is one direction: scene -> raw frames -> corrected frames -> metrics -> video.

    import origami_anim as oa
    scene = oa.load_scene("keyframes/petal_fold.yaml")      # or build oa.Scene(...) in code
    result = oa.run(scene)                                  # interpolate, correct, measure
    result.raw_corners(), result.corrected_corners()        # (N, C, 3) numpy arrays
    result.corrected_metrics.gap_max                        # (N,) per-frame worst gap
"""
__version__ = "0.1.0"

from origami_anim.correction import correct_scene as correct
from origami_anim.interpolate import interpolate
from origami_anim.model.keyframes import resolve_keyframes, resolved_scene
from origami_anim.model.kinematics import fold_angles, forward
from origami_anim.metrics.measure import measure
from origami_anim.model.pattern import CreasePattern
from origami_anim.pipeline import Run, run
from origami_anim.model.poses import Poses
from origami_anim.model.scene import AnimationSettings, Correction, CorrectionSettings, Effect, FacePose, KeyframeSpec, Scene
from origami_anim.solvers import SOLVERS


def load_scene(path):
    """Read and validate a scene file (YAML); raises `errors.SceneError` listing every problem."""
    from origami_anim.io.scene_file import load_scene as _load

    return _load(path)


def validate(scene):
    """Check a Scene as the scene-file loader checks a file; raises `errors.SceneError` listing every problem."""
    from origami_anim.io.scene_checks import validate as _validate

    return _validate(scene)


def render_comparison(*args, **kwargs):
    """Render raw | corrected side by side to a video (needs EGL; imported only when used)."""
    from origami_anim.render import render_comparison as _render

    return _render(*args, **kwargs)


__all__ = [
    "AnimationSettings", "Correction", "CorrectionSettings", "SOLVERS", "CreasePattern", "Effect", "FacePose", "KeyframeSpec", "Poses",
    "Run", "Scene", "correct", "fold_angles", "forward", "interpolate", "load_scene", "measure",
    "render_comparison", "resolve_keyframes", "resolved_scene", "run", "validate",
]
