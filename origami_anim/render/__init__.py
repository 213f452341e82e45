"""Rendering: frames of a fold as shaded paper, raw and corrected side by side, to mp4, gif or png.

The modules, from scene to pixels: `style` (colours), `camera` (where the viewer stands, one pose
per frame), `paper_mesh` (the paper as triangles and the layer offsets of flat folds; no GL),
`gl` (moderngl over EGL, imported only when a frame is drawn), `overlay` (captions, readouts,
legend), `video` (formats, writers, frame-rate schedule), `workers` (frames rendered by processes,
in order) and `comparison` (the public calls).
Importing this package never loads OpenGL.
"""
# Loaded on first use (PEP 562), so that reading the quality presets (the CLI's help) does not
# load the renderer, its numpy geometry or PIL.
_LAZY = {
    "Camera": "camera", "CameraError": "camera", "CAPTIONS": "comparison", "Extras": "comparison",
    "RenderResult": "comparison", "render_comparison": "comparison", "render_frames": "comparison",
    "render_still": "comparison", "RenderError": "gl", "check_rendering": "gl", "QUALITY": "quality",
    "Quality": "quality", "quality_help": "quality", "Style": "style", "FORMATS": "video",
}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'origami_anim.render' has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f"origami_anim.render.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "CAPTIONS", "Extras", "FORMATS", "QUALITY", "Camera", "CameraError", "Quality", "RenderError", "RenderResult", "Style",
    "check_rendering", "quality_help", "render_comparison", "render_frames", "render_still",
]
