"""Rendering: frames of a fold as shaded paper, raw and corrected side by side, to mp4, gif or png.

The modules, from scene to pixels: `style` (colours), `camera` (where the viewer stands, one pose
per frame), `paper_mesh` (the paper as triangles and the layer offsets of flat folds; no GL),
`gl` (pyrender over EGL, imported only when a frame is drawn), `overlay` (captions, readouts,
legend), `video` (formats, writers, frame-rate schedule) and `comparison` (the public calls).
Importing this package never loads OpenGL.
"""
from origami_anim.render.camera import Camera, CameraError
from origami_anim.render.comparison import CAPTIONS, Extras, RenderResult, render_comparison, render_frames, render_still
from origami_anim.render.gl import RenderError, check_rendering
from origami_anim.render.quality import QUALITY, Quality, quality_help
from origami_anim.render.style import Style
from origami_anim.render.video import FORMATS

__all__ = [
    "CAPTIONS", "Extras", "FORMATS", "QUALITY", "Camera", "CameraError", "Quality", "RenderError", "RenderResult", "Style",
    "check_rendering", "quality_help", "render_comparison", "render_frames", "render_still",
]
