"""The OpenGL part (moderngl over EGL, headless; imported only when a frame is drawn): one context
per process, one framebuffer and one set of vertex buffers per renderer, rewritten in place every
frame; lighting is computed per vertex here and GL draws unlit.

Anti-aliasing is 2x2 supersampling: the pane is drawn at twice its width and height and a second,
tiny pass averages each 2x2 block (texelFetch, exact) into the pane, flipping it upright on the way
so the colour read back is already top row first. On Mesa's software renderer (llvmpipe) this costs
a fraction of a 4x multisample resolve and draws the same picture (benchmarks/render_speed.py
prints the difference). Only colour is read back, never depth.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np

from origami_anim.errors import RenderError  # one hierarchy: errors.py (importable from here as before)
from origami_anim.render.camera import _View, _view
from origami_anim.render.paper_mesh import _PaperMesh, _prepare
from origami_anim.render.style import Style, _srgb

GL_PACKAGES = "libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri"


# ------------------------------------------------------------------------------ OpenGL
def _gl_message(exc: BaseException, what: str = "no OpenGL context through EGL") -> str:
    reason = " ".join(str(exc).split())[:160] or type(exc).__name__
    return (f"cannot render: {what} ({reason}); headless rendering needs the Debian "
            f"packages {GL_PACKAGES} (apt-get install {GL_PACKAGES})")


_CONTEXTS: dict[int, object] = {}
"""The GL context of each process (by pid): a context does not survive a fork, so a worker
process forked from one that rendered makes its own."""


def _context():
    """This process's headless GL context (made on first use), or RenderError in one line."""
    pid = os.getpid()
    if pid not in _CONTEXTS:
        try:
            import moderngl

            # The versioned names: the runtime packages have them, the bare .so names are in the -dev packages.
            _CONTEXTS[pid] = moderngl.create_context(standalone=True, backend="egl", require=330,
                                                     libgl="libGL.so.1", libegl="libEGL.so.1")
        except Exception as exc:
            raise RenderError(_gl_message(exc)) from None
    return _CONTEXTS[pid]


AMBIENT, HEADLIGHT, KEYLIGHT = 0.34, 0.48, 0.32
KEY_FROM = np.array([-0.3, 1.0, 0.5]) / np.linalg.norm([-0.3, 1.0, 0.5])
"""The key light comes from above and left of the viewer (camera coordinates: right, up, back)."""


def _shade(albedo: np.ndarray, normals: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """sRGB vertex colours (V, 4) lit by ambient, a headlight and a key light (Lambert).

    Faces are flat and the lights directional, so lighting per vertex is exact per face; doing it
    here lets GL draw unlit, which is much faster on a software renderer.
    """
    to_camera, to_key = pose[:3, 2], pose[:3, :3] @ KEY_FROM
    light = AMBIENT + HEADLIGHT * np.clip(normals @ to_camera, 0, None) + KEYLIGHT * np.clip(normals @ to_key, 0, None)
    rgb = np.clip(albedo * light[:, None], 0.0, 1.0) ** (1 / 2.2)
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1).astype(np.float32)


SUPERSAMPLE = 2
"""Anti-aliasing: each pixel is the mean of SUPERSAMPLE x SUPERSAMPLE samples on a regular grid."""

_PAPER_SHADERS = dict(
    vertex_shader="""#version 330
uniform mat4 mvp;
in vec3 position;
in vec4 colour;
out vec4 v_colour;
void main() { gl_Position = mvp * vec4(position, 1.0); v_colour = colour; }
""",
    fragment_shader="""#version 330
in vec4 v_colour;
out vec4 f_colour;
void main() { f_colour = clamp(v_colour, 0.0, 1.0); }
""")

_DOWNSAMPLE_VERTEX = """#version 330
void main() {  // one triangle covering the viewport
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(2.0 * p - 1.0, 0.0, 1.0);
}
"""


def _downsample_shader(factor: int) -> str:
    """The mean of each factor x factor block, rows flipped: row 0 read back is the image's top."""
    return f"""#version 330
uniform sampler2D image;
uniform int height;
out vec4 f_colour;
void main() {{
    ivec2 at = ivec2(gl_FragCoord.xy);
    ivec2 block = {factor} * ivec2(at.x, height - 1 - at.y);
    vec4 sum = vec4(0.0);
    for (int i = 0; i < {factor}; ++i)
        for (int j = 0; j < {factor}; ++j)
            sum += texelFetch(image, block + ivec2(i, j), 0);
    f_colour = sum / {factor * factor}.0;
}}
"""


def _projection(yfov: float, aspect: float, znear: float, zfar: float) -> np.ndarray:
    """OpenGL's perspective projection (camera looking down -z)."""
    t = math.tan(yfov / 2)
    return np.array([[1 / (aspect * t), 0, 0, 0], [0, 1 / t, 0, 0],
                     [0, 0, (zfar + znear) / (znear - zfar), 2 * zfar * znear / (znear - zfar)], [0, 0, -1, 0]])


class _Renderer:
    """A supersampled offscreen framebuffer in this process's context, and vertex buffers that
    are rewritten in place every frame (the triangles are uploaded again only if they change)."""

    def __init__(self, width: int, height: int, view: _View, style: Style, supersample: int = SUPERSAMPLE):
        import moderngl

        self._gl = moderngl
        self.ctx = ctx = _context()
        self.size = (width, height)
        self.projection = _projection(view.yfov, width / height, view.znear, view.zfar)
        self.background = tuple(float(c) for c in _srgb(style.background))
        try:
            self.paper = ctx.program(**_PAPER_SHADERS)
            self.downsample = ctx.program(vertex_shader=_DOWNSAMPLE_VERTEX, fragment_shader=_downsample_shader(supersample))
            self.downsample["height"].value = height
            big = (supersample * width, supersample * height)
            self.samples = ctx.texture(big, 4)
            self.drawn = ctx.framebuffer(color_attachments=[self.samples], depth_attachment=ctx.depth_renderbuffer(big))
            self.pane = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4)])
            self.averaging = ctx.vertex_array(self.downsample, [])
        except Exception as exc:
            raise RenderError(_gl_message(exc, "cannot set up the offscreen framebuffer")) from None
        self._buffers = ()  # (positions, colours, indices, vertex array) once the first frame is drawn
        self._indices = None

    def _upload(self, positions: np.ndarray, colours: np.ndarray, indices: np.ndarray):
        if self._buffers and self._indices is indices and self._buffers[0].size == positions.nbytes:
            self._buffers[0].write(positions)
            self._buffers[1].write(colours)
            return self._buffers[3]
        self._release_buffers()
        ctx = self.ctx
        vertices, shades = ctx.buffer(positions), ctx.buffer(colours)
        triangles = ctx.buffer(np.ascontiguousarray(indices, dtype=np.uint32))
        array = ctx.vertex_array(self.paper, [(vertices, "3f", "position"), (shades, "4f", "colour")],
                                 index_buffer=triangles, index_element_size=4)
        self._buffers, self._indices = (vertices, shades, triangles, array), indices
        return array

    def render(self, positions: np.ndarray, colours: np.ndarray, indices: np.ndarray, pose: np.ndarray,
               with_coverage: bool = False):
        """The colour image (and, if asked, where anything was drawn: the alpha of an RGBA read
        over a transparent background)."""
        gl, ctx = self._gl, self.ctx
        try:
            array = self._upload(np.ascontiguousarray(positions, dtype=np.float32),
                                 np.ascontiguousarray(colours, dtype=np.float32), indices)
            self.paper["mvp"].write((self.projection @ np.linalg.inv(pose)).T.astype(np.float32).tobytes())
            self.drawn.use()
            ctx.enable(gl.DEPTH_TEST | gl.CULL_FACE)
            self.drawn.clear(*self.background, 0.0 if with_coverage else 1.0, depth=1.0)
            array.render(gl.TRIANGLES)
            ctx.disable(gl.DEPTH_TEST | gl.CULL_FACE)
            self.pane.use()
            self.samples.use(0)
            self.averaging.render(gl.TRIANGLES, vertices=3)
            width, height = self.size
            image = np.empty((height, width, 4 if with_coverage else 3), dtype=np.uint8)
            self.pane.read_into(image, components=image.shape[2])
        except gl.Error as exc:  # the GL stack failed, not this code
            raise RenderError(_gl_message(exc, "OpenGL failed while drawing")) from None
        return (image[..., :3], image[..., 3] > 0) if with_coverage else image

    def _release_buffers(self) -> None:
        for resource in reversed(self._buffers):
            resource.release()
        self._buffers, self._indices = (), None

    def close(self) -> None:
        self._release_buffers()
        for resource in (self.averaging, self.pane, self.drawn, self.samples, self.downsample, self.paper):
            resource.release()


def check_rendering() -> None:
    """Raise RenderError (one line) if no headless OpenGL context can be made here."""
    _context()


SHADOW_STRENGTH = 0.3
"""How much a soft ground shadow darkens the background under the fold (0: none)."""
SHADOW_BLUR = 0.012
"""The shadow's blur radius, as a share of the pane's height."""


class _Painter:
    """Renders frames of one or more sequences of one pattern through one renderer and view.

    The view is fitted to sequence `frame_on` (see camera._view) and shared by all. `shadow`
    adds a soft shadow on a ground plane under the framed fold: its faces projected straight
    down, drawn in a second pass as a mask, blurred and laid onto the background only.
    """

    def __init__(self, pattern, sequences, camera, width, height, line_px, style, frame_on=None,
                 clear=(0.0, 0.0), shadow: bool = False, layers=None):
        self.view = _view(camera, sequences, width, height, frame_on, clear)
        self.mesh = _PaperMesh.build(pattern, line_px * self.view.units_per_pixel, style)
        self.prepared = _prepare(pattern, sequences, layers)
        self.size, self.style = (width, height), style
        self.aspect = width / height
        self.sequences = sequences
        self.shadow = _Shadow(pattern, sequences[frame_on or 0], width, height, self.view, style) if shadow else None
        self._renderer = None  # made on the first frame, in the process that draws it (a worker's own context)

    @property
    def renderer(self) -> _Renderer:
        if self._renderer is None:
            self._renderer = _Renderer(*self.size, self.view, self.style)
        return self._renderer

    def render(self, sequence: int, frame: int) -> np.ndarray:
        corners, normals = self.prepared[sequence]
        pose = self.view.poses[frame]
        positions, vertex_normals = self.mesh.vertices(corners[frame], normals[frame])
        colours = _shade(self.mesh.albedo, vertex_normals, pose)
        if self.shadow is None:
            return self.renderer.render(positions, colours, self.mesh.indices, pose)
        image, covered = self.renderer.render(positions, colours, self.mesh.indices, pose, with_coverage=True)
        return self.shadow.lay(self.sequences[sequence][frame], pose, image, covered)

    def leaves_view(self, sequence: int) -> np.ndarray:
        """(N, 4) bool: the sequence's frame has points beyond the view's left, right, bottom, top."""
        return _leaves_view(self.view, self.sequences[sequence], self.aspect)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Free the GL resources (a painter may draw again after: they are made anew)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.shadow is not None:
            self.shadow.close()


def _leaves_view(view: _View, corners: np.ndarray, aspect: float) -> np.ndarray:
    rot, eye = view.poses[:, :3, :3], view.poses[:, :3, 3]
    local = np.einsum("nci,nij->ncj", corners - eye[:, None], rot)  # right, up, back
    depth = -local[..., 2]
    behind = depth <= view.znear
    safe = np.where(behind, 1.0, depth)
    u, v = local[..., 0] / safe, local[..., 1] / safe
    tan_y = math.tan(view.yfov / 2)
    tan_x = tan_y * aspect
    sides = np.stack([u < -tan_x, u > tan_x, v < -tan_y, v > tan_y], axis=-1) | behind[..., None]
    return sides.any(axis=1)


SHADOW_SCALE = 4
"""The shadow mask is drawn and blurred at 1/SHADOW_SCALE of the pane's size, then scaled up: it is
soft anyway, and this keeps its cost to a fraction of the paper's own pass."""


class _Shadow:
    """The fold's faces projected straight down onto a ground plane under the lowest point of the
    framed sequence, drawn black on white at low resolution by a second renderer, blurred."""

    def __init__(self, pattern, framed: np.ndarray, width: int, height: int, view: _View, style: Style):
        size = float(np.ptp(framed.reshape(-1, 3), axis=0).max()) or 1.0
        self.ground = float(framed[..., 2].min()) - 0.02 * size
        starts, sizes = pattern.corner_offsets[:-1], pattern.face_sizes
        fans = np.array([(a, a + i, a + i + 1) for a, n in zip(starts, sizes) for i in range(1, n - 1)], dtype=np.uint32)
        self.indices = np.concatenate([fans, fans[:, ::-1]])  # both windings: culling keeps the one facing up
        self.colours = np.zeros((pattern.n_corners, 4), dtype=np.float32)
        self.colours[:, 3] = 1.0
        self.size = (width, height)
        small = (max(8, width // SHADOW_SCALE), max(8, height // SHADOW_SCALE))
        self.small, self.view, self.style = small, view, replace(style, background="#ffffff")
        self.radius = max(1.0, SHADOW_BLUR * small[1])
        self._renderer = None

    @property
    def renderer(self) -> _Renderer:
        if self._renderer is None:
            self._renderer = _Renderer(*self.small, self.view, self.style, supersample=1)  # blurred: no need
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def lay(self, corners: np.ndarray, pose: np.ndarray, image: np.ndarray, covered: np.ndarray) -> np.ndarray:
        """`image` with the shadow laid on its background (where `covered` is False), in place."""
        from PIL import Image, ImageFilter

        flat = corners.astype(np.float32).copy()
        flat[:, 2] = self.ground
        mask = self.renderer.render(flat, self.colours, self.indices, pose)[..., 0]
        soft = Image.fromarray(255 - mask).filter(ImageFilter.GaussianBlur(self.radius)).resize(self.size, Image.BILINEAR)
        bounds = soft.getbbox()  # only where there is a shadow
        if bounds is None:
            return image
        x0, y0, x1, y1 = bounds
        box = np.s_[y0:y1, x0:x1]
        keep = 256 - _SHADOW_DARKENING[np.asarray(soft.crop(bounds))] * ~covered[box]  # x256, uint16
        image[box] = (image[box] * keep[..., None]) >> 8
        return image


_SHADOW_DARKENING = np.round(SHADOW_STRENGTH * 256 / 255 * np.arange(256)).astype(np.uint16)
"""How much (x256) a shadow of mask value 0..255 takes off the background's brightness."""
