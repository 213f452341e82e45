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

# Public names, loaded on first use (PEP 562): `import origami_anim` and `origami-anim --version`
# load neither numba nor scipy; each name's module is imported when the name is first read.
_LAZY = {
    "correct": ("origami_anim.correction", "correct_scene"),
    "interpolate": ("origami_anim.interpolation", "interpolate"),
    "resolve_keyframes": ("origami_anim.model.keyframes", "resolve_keyframes"),
    "resolved_scene": ("origami_anim.model.keyframes", "resolved_scene"),
    "fold_angles": ("origami_anim.model.kinematics", "fold_angles"),
    "forward": ("origami_anim.model.kinematics", "forward"),
    "measure": ("origami_anim.metrics.measure", "measure"),
    "CreasePattern": ("origami_anim.model.pattern", "CreasePattern"),
    "Run": ("origami_anim.pipeline", "Run"),
    "run": ("origami_anim.pipeline", "run"),
    "Poses": ("origami_anim.model.poses", "Poses"),
    "AnimationSettings": ("origami_anim.model.scene", "AnimationSettings"),
    "Correction": ("origami_anim.model.scene", "Correction"),
    "CorrectionSettings": ("origami_anim.model.scene", "CorrectionSettings"),
    "Effect": ("origami_anim.model.scene", "Effect"),
    "FacePose": ("origami_anim.model.scene", "FacePose"),
    "KeyframeSpec": ("origami_anim.model.scene", "KeyframeSpec"),
    "Scene": ("origami_anim.model.scene", "Scene"),
    "SOLVERS": ("origami_anim.solvers", "SOLVERS"),
    "render_comparison": ("origami_anim.render.comparison", "render_comparison"),  # GL loads only to draw
}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'origami_anim' has no attribute {name!r}")
    from importlib import import_module

    module, attribute = _LAZY[name]
    value = getattr(import_module(module), attribute)
    globals()[name] = value  # read once: later reads are plain attribute lookups
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


def load_scene(path):
    """Read and validate a scene file (YAML); raises `errors.SceneError` listing every problem."""
    from origami_anim.io.scene_file import load_scene as _load

    return _load(path)


def validate(scene):
    """Check a Scene as the scene-file loader checks a file; raises `errors.SceneError` listing every problem."""
    from origami_anim.io.scene_checks import validate as _validate

    return _validate(scene)


__all__ = [
    "AnimationSettings", "Correction", "CorrectionSettings", "SOLVERS", "CreasePattern", "Effect", "FacePose", "KeyframeSpec", "Poses",
    "Run", "Scene", "correct", "fold_angles", "forward", "interpolate", "load_scene", "measure",
    "render_comparison", "resolve_keyframes", "resolved_scene", "run", "validate",
]
