"""The OpenGL part (moderngl over EGL, headless; imported only when a frame is drawn): one context
per process, one framebuffer and one set of vertex buffers per renderer, rewritten in place every
frame; lighting is computed per vertex here and GL draws unlit.

Anti-aliasing is 2x2 supersampling: the paper is drawn at twice the pane's width and height, and a
second pass averages each 2x2 block (texelFetch, exact) and blends it over the pane's background
by its coverage, flipping it upright on the way so the colour read back is already top row first.
On Mesa's software renderer (llvmpipe) this costs a fraction of a 4x multisample resolve and draws
the same picture (benchmarks/render_speed.py prints the difference). Every pixel a pass touches
costs there, and so does every tile of the framebuffer a pass draws into: the paper is drawn into
a target the size of its box on screen (a projection shifted and scaled to the box), averaged only
inside that box, and the shadow laid only inside its own (the rest of the pane is a plain clear).
Only colour is read back, never depth.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np

from origami_anim.errors import RenderError  # one hierarchy: errors.py (importable from here as before)
from origami_anim.render.camera import _View, _view
from origami_anim.render.frames import CornerSource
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
    rgb = albedo * light[:, None]
    del light
    np.power(np.clip(rgb, 0.0, 1.0, out=rgb), 1 / 2.2, out=rgb)  # in place: a frame's temporaries are ~10 MB each at 10,000 faces
    out = np.empty((len(rgb), 4), dtype=np.float32)
    out[:, :3], out[:, 3] = rgb, 1.0
    return out


SUPERSAMPLE = 2
"""Anti-aliasing: each pixel is the mean of SUPERSAMPLE x SUPERSAMPLE samples on a regular grid."""
SAMPLE_STEP = 32
"""The supersampled target's size in pane pixels is the paper's box rounded up to a multiple of this."""
KEPT_TARGETS = 2
"""Supersampled targets of different sizes a renderer keeps, one per pane (at preset m at most ~15 MB each)."""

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

_FULL_PANE_VERTEX = """#version 330
void main() {  // one triangle covering the viewport
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(2.0 * p - 1.0, 0.0, 1.0);
}
"""


def _mean_shader(factor: int) -> str:
    """The mean of each factor x factor block of the paper's samples (drawn over transparent black:
    premultiplied by coverage), to be blended over what the pane holds (ONE, ONE_MINUS_SRC_ALPHA);
    rows flipped, so row 0 read back is the image's top. The fetches are written out: llvmpipe
    runs a loop of them 1.5x slower."""
    fetches = " + ".join(f"texelFetch(image, block + ivec2({i}, {j}), 0)" for j in range(factor) for i in range(factor))
    return f"""#version 330
uniform sampler2D image;
uniform ivec2 origin;
out vec4 f_colour;
void main() {{
    ivec2 at = ivec2(gl_FragCoord.xy);
    ivec2 block = {factor} * ivec2(at.x - origin.x, origin.y - at.y);
    f_colour = ({fetches}) / {factor * factor}.0;
}}
"""


_SHADOW_SHADER = """#version 330
uniform sampler2D shadow;
uniform vec2 size;
uniform vec3 background;
uniform float strength;
uniform float opaque;
out vec4 f_colour;
void main() {  // the background darkened by the shadow (sampled bilinearly, rows flipped)
    float dark = strength * texture(shadow, vec2(gl_FragCoord.x / size.x, 1.0 - gl_FragCoord.y / size.y)).r;
    f_colour = vec4((1.0 - dark) * background, opaque);
}
"""


def _projection(yfov: float, aspect: float, znear: float, zfar: float) -> np.ndarray:
    """OpenGL's perspective projection (camera looking down -z)."""
    t = math.tan(yfov / 2)
    return np.array([[1 / (aspect * t), 0, 0, 0], [0, 1 / t, 0, 0],
                     [0, 0, (zfar + znear) / (znear - zfar), 2 * zfar * znear / (znear - zfar)], [0, 0, -1, 0]])


class _Renderer:
    """A supersampled offscreen framebuffer for the paper and a pane-sized one for the picture, in
    this process's context, and vertex buffers that are rewritten in place every frame (the
    triangles are uploaded again only if they change).

    A frame: the pane gets the background (with the shadow, if given); the paper is drawn
    supersampled over transparent black into a target the size of its bounding box on screen (the
    rest is background, which needs no anti-aliasing, and on a software renderer every pixel and
    every tile of the target costs), and one pass over that box averages each block and blends it
    over the background by its coverage: the mean a supersampled background would give (to a level:
    the background is rounded to 8 bits before the blend)."""

    def __init__(self, width: int, height: int, view: _View, style: Style, supersample: int = SUPERSAMPLE):
        import moderngl

        self._gl = moderngl
        self.ctx = ctx = _context()
        self.size = (width, height)
        self.projection = _projection(view.yfov, width / height, view.znear, view.zfar)
        background = tuple(float(c) for c in _srgb(style.background))
        try:
            self.paper = ctx.program(**_PAPER_SHADERS)
            self.mean = ctx.program(vertex_shader=_FULL_PANE_VERTEX, fragment_shader=_mean_shader(supersample))
            self.shade = ctx.program(vertex_shader=_FULL_PANE_VERTEX, fragment_shader=_SHADOW_SHADER)
            for name, value in (("background", background), ("size", (float(width), float(height))),
                                ("strength", SHADOW_STRENGTH), ("shadow", 1)):
                self.shade[name].value = value
            self.passes = {program: ctx.vertex_array(program, []) for program in (self.mean, self.shade)}
            self.factor, self.background = supersample, background
            self.pane = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4)])
        except Exception as exc:
            raise RenderError(_gl_message(exc, "cannot set up the offscreen framebuffer")) from None
        self._buffers = ()  # (positions, colours, indices, vertex array) once the first frame is drawn
        self._indices = None
        self._samples: dict[tuple[int, int], tuple] = {}  # box size (pane pixels) -> (texture, depth, framebuffer)

    def _samples_for(self, w: int, h: int):
        """The supersampled target for a box of w x h pane pixels: the box's size rounded up to
        SAMPLE_STEP pixels (at most the pane's), not the pane's nor the largest box's so far, since
        llvmpipe's cost of a clear and of a pass grows with the framebuffer's size, not only with what
        is drawn (a target kept at the largest box cleared ~1.6x the pixels the boxes needed). The
        last KEPT_TARGETS sizes are kept: the two panes' boxes alternate, and change size slowly."""
        size = tuple(min(-(-need // SAMPLE_STEP) * SAMPLE_STEP, full) for need, full in zip((w, h), self.size))
        target = self._samples.pop(size, None)
        if target is None:
            if len(self._samples) >= KEPT_TARGETS:
                self._release(self._samples.pop(next(iter(self._samples))))  # the least recently used
            big = (self.factor * size[0], self.factor * size[1])
            texture, depth = self.ctx.texture(big, 4), self.ctx.depth_renderbuffer(big)
            target = (texture, depth, self.ctx.framebuffer(color_attachments=[texture], depth_attachment=depth))
        self._samples[size] = target  # the most recently used last
        return target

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
               with_coverage: bool = False, shadow=None):
        """The colour image (and, if asked, where anything was drawn: the paper's coverage).
        `shadow`: (texture, box) from `_Shadow.texture`: its red channel (0 to 1) is where the
        shadow falls, all of it inside box (pane pixels)."""
        gl, ctx = self._gl, self.ctx
        opaque = 0.0 if with_coverage else 1.0
        try:
            positions = np.ascontiguousarray(positions, dtype=np.float32)
            mvp = self.projection @ np.linalg.inv(pose)
            box = _screen_box(mvp, positions, self.size)
            self.pane.scissor = None
            self.pane.use()
            self.pane.clear(*self.background, opaque)
            if shadow is not None and shadow[1] is not None:
                shadow[0].use(1)
                self.pane.scissor = shadow[1]  # the background is drawn again only where the shadow may fall
                self.pane.use()
                self.shade["opaque"].value = opaque
                self._full_pane(self.shade)
                self.pane.scissor = None
            if box is not None:
                self._paper(positions, colours, indices, mvp, box)
            width, height = self.size
            image = np.empty((height, width, 4 if with_coverage else 3), dtype=np.uint8)
            self.pane.read_into(image, components=image.shape[2])
        except gl.Error as exc:  # the GL stack failed, not this code
            raise RenderError(_gl_message(exc, "OpenGL failed while drawing")) from None
        return (image[..., :3], image[..., 3] > 0) if with_coverage else image

    def _full_pane(self, program) -> None:
        self.passes[program].render(self._gl.TRIANGLES, vertices=3)

    def _paper(self, positions, colours, indices, mvp, box) -> None:
        """The paper supersampled inside `box` (x, y, w, h in pane pixels, top row 0), laid onto the pane there."""
        gl, ctx, factor = self._gl, self.ctx, self.factor
        x, y, w, h = box
        samples, _, drawn = self._samples_for(w, h)
        array = self._upload(positions, np.ascontiguousarray(colours, dtype=np.float32), indices)
        self.paper["mvp"].write((_box_transform(box, self.size) @ mvp).T.astype(np.float32).tobytes())
        drawn.scissor = None
        drawn.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        drawn.viewport = (0, 0, factor * w, factor * h)  # the box, supersampled, fills the target's corner
        drawn.use()
        ctx.enable(gl.DEPTH_TEST | gl.CULL_FACE)
        array.render(gl.TRIANGLES)
        ctx.disable(gl.DEPTH_TEST | gl.CULL_FACE)
        self.pane.scissor = box  # the pane is stored top row first (the averaging flips it)
        self.pane.use()
        samples.use(0)
        self.mean["origin"].value = (x, y + h - 1)  # the box's bottom row in the samples is its first
        # Premultiplied over what is there (background, shadow): the alpha left is the paper's
        # coverage where the pane was cleared transparent, else 1.
        ctx.enable(gl.BLEND)
        ctx.blend_func = gl.ONE, gl.ONE_MINUS_SRC_ALPHA
        self._full_pane(self.mean)
        ctx.disable(gl.BLEND)
        self.pane.scissor = None

    def _release_samples(self) -> None:
        for target in self._samples.values():
            self._release(target)
        self._samples = {}

    @staticmethod
    def _release(resources) -> None:
        for resource in reversed(resources):
            resource.release()

    def _release_buffers(self) -> None:
        for resource in reversed(self._buffers):
            resource.release()
        self._buffers, self._indices = (), None

    def close(self) -> None:
        self._release_buffers()
        self._release_samples()
        for program, array in self.passes.items():
            array.release()
            program.release()
        for resource in (self.pane, self.paper):
            resource.release()


def _box_transform(box, size: tuple[int, int]) -> np.ndarray:
    """The matrix (applied after the projection) that maps the pane's box (x, y, w, h: pane pixels,
    top row 0) onto the whole viewport: drawn into a viewport of the box's size, each sample lands
    where it would in the pane."""
    (x, y, w, h), (width, height) = box, size
    centre_x = 2 * (x + w / 2) / width - 1
    centre_y = 2 * (height - y - h / 2) / height - 1  # GL rows count up
    return np.array([[width / w, 0, 0, -centre_x * width / w], [0, height / h, 0, -centre_y * height / h],
                     [0, 0, 1, 0], [0, 0, 0, 1]])


def _screen_box(mvp: np.ndarray, positions: np.ndarray, size: tuple[int, int], spare: int = 1):
    """(x, y, w, h) in pane pixels (top row 0) holding every vertex's image with `spare` pixels to
    spare, clipped to the pane; the whole pane if a vertex is at or behind the camera's plane;
    None if nothing is in view."""
    width, height = size
    if len(positions) == 0:
        return None
    m = mvp.astype(np.float32)
    clip = positions @ m[[0, 1, 3], :3].T + m[[0, 1, 3], 3]
    w = clip[:, 2]
    if w.min() <= 1e-6 * max(1.0, float(np.abs(w).max())):
        return 0, 0, width, height
    ndc = clip[:, :2] / w[:, None]
    lo, hi = ndc.min(axis=0), ndc.max(axis=0)
    x0 = max(0, math.floor((float(lo[0]) + 1) * 0.5 * width) - spare)
    x1 = min(width, math.ceil((float(hi[0]) + 1) * 0.5 * width) + spare)
    top = max(0, math.floor((1 - float(hi[1])) * 0.5 * height) - spare)
    bottom = min(height, math.ceil((1 - float(lo[1])) * 0.5 * height) + spare)
    if x1 <= x0 or bottom <= top:
        return None
    return x0, top, x1 - x0, bottom - top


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
        # Each sequence: a `frames.CornerSource` (a run's poses, or corners), drawn a frame at a time.
        sources = [CornerSource.of(pattern, s) for s in sequences]
        self.view = _view(camera, sources, width, height, frame_on, clear)
        self.mesh = _PaperMesh.build(pattern, line_px * self.view.units_per_pixel, style)
        # The drawn corners (flat layers lifted apart by a fraction of a pixel) serve the shadow and
        # the view checks too; they are made for the frame drawn, never for every frame at once.
        self.prepared = _prepare(pattern, sources, layers)
        self.size, self.style = (width, height), style
        self.aspect = width / height
        self.shadow = _Shadow(pattern, sources[frame_on or 0], width, height, self.view, style) if shadow else None
        self._renderer = None  # made on the first frame, in the process that draws it (a worker's own context)
        self._last: dict[int, tuple] = {}  # sequence -> (corners, normals, pose, pane) of its last drawn frame

    @property
    def renderer(self) -> _Renderer:
        if self._renderer is None:
            self._renderer = _Renderer(*self.size, self.view, self.style)
        return self._renderer

    def render(self, sequence: int, frame: int) -> np.ndarray:
        """The pane of `sequence` at `frame` (read-only: a frame that draws exactly what the frame drawn
        before it drew, a key held with the camera still, gets that pane again, not drawn anew)."""
        corners, normals = self.prepared[sequence].frame(frame)
        pose = self.view.poses[frame]
        last = self._last.get(sequence)
        if last is not None and all(np.array_equal(a, b) for a, b in zip(last[:3], (corners, normals, pose))):
            return last[3]
        positions, vertex_normals = self.mesh.vertices(corners, normals)
        colours = _shade(self.mesh.albedo, vertex_normals, pose)
        shadow = self.shadow.texture(corners, pose) if self.shadow is not None else None
        image = self.renderer.render(positions, colours, self.mesh.indices, pose, shadow=shadow)
        image.flags.writeable = False
        self._last[sequence] = (corners, normals, pose, image)
        return image

    def leaves_view(self, sequence: int) -> np.ndarray:
        """(N, 4) bool: the sequence's frame has points beyond the view's left, right, bottom, top."""
        return np.concatenate([_leaves_view(self.view, corners, self.aspect, frames)
                               for frames, corners, _ in self.prepared[sequence].blocks()])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Free the GL resources (a painter may draw again after: they are made anew)."""
        self._last.clear()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.shadow is not None:
            self.shadow.close()


def _leaves_view(view: _View, corners: np.ndarray, aspect: float, frames: slice = slice(None)) -> np.ndarray:
    """`_Painter.leaves_view` of corners (n, C, 3) of the frames `frames`."""
    rot, eye = view.poses[frames, :3, :3], view.poses[frames, :3, 3]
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


_SHADOW_MASK_SHADERS = dict(
    vertex_shader="""#version 330
uniform mat4 mvp;
in vec3 position;
void main() { gl_Position = mvp * vec4(position, 1.0); }
""",
    fragment_shader="""#version 330
out vec4 f_colour;
void main() { f_colour = vec4(1.0); }
""")


class _Shadow:
    """The fold's faces projected straight down onto a ground plane under the lowest point of the
    framed sequence: drawn as a coverage mask at 1/SHADOW_SCALE of the pane's size, read back (a
    few kB), blurred (PIL's Gaussian), and handed back as a texture that the renderer's pane pass
    samples bilinearly and lays onto the background under the paper."""

    def __init__(self, pattern, framed, width: int, height: int, view: _View, style: Style):
        lo, hi = framed.bounds()  # framed: the `frames.CornerSource` the view is fitted to
        size = float((hi - lo).max()) or 1.0
        self.ground = float(lo[2]) - 0.02 * size
        starts, sizes = pattern.corner_offsets[:-1], pattern.face_sizes
        self.indices = np.array([(a, a + i, a + i + 1) for a, n in zip(starts, sizes) for i in range(1, n - 1)],
                                dtype=np.uint32).reshape(-1, 3)  # one winding: the mask is drawn without culling
        self.n_corners = pattern.n_corners
        self.small = (max(8, width // SHADOW_SCALE), max(8, height // SHADOW_SCALE))
        self.projection = _projection(view.yfov, width / height, view.znear, view.zfar)
        self.radius = max(1.0, SHADOW_BLUR * self.small[1])
        self.size = (width, height)
        self.spread = math.ceil(4 * self.radius * width / self.small[0]) + 2  # pane pixels the blur reaches out
        self._gl = None  # GL objects, made on first use in the process that draws

    def _resources(self):
        if self._gl is None:
            import moderngl

            ctx = _context()
            try:
                program = ctx.program(**_SHADOW_MASK_SHADERS)
                target = ctx.framebuffer(color_attachments=[ctx.renderbuffer(self.small, 1)])
                blurred = ctx.texture(self.small, 1)
                blurred.repeat_x = blurred.repeat_y = False  # bilinear up to the pane's size, edges clamped
                positions = ctx.buffer(reserve=12 * max(1, self.n_corners))
                triangles = ctx.buffer(self.indices.tobytes()) if len(self.indices) else None
                array = ctx.vertex_array(program, [(positions, "3f", "position")], index_buffer=triangles,
                                         index_element_size=4)
            except Exception as exc:
                raise RenderError(_gl_message(exc, "cannot set up the shadow's framebuffer")) from None
            self._gl = (moderngl, program, target, blurred, positions, triangles, array)
        return self._gl

    def texture(self, corners: np.ndarray, pose: np.ndarray):
        """The shadow of `corners` seen from `pose`: a small texture, 1 (red) where the fold's
        shadow falls, fading out over the blur; and the box of the pane it falls in (None: none)."""
        from PIL import Image, ImageFilter

        gl, program, target, blurred, positions, triangles, array = self._resources()
        flat = np.ascontiguousarray(corners, dtype=np.float32).copy()
        flat[:, 2] = self.ground
        positions.write(flat.tobytes())
        mvp = self.projection @ np.linalg.inv(pose)
        program["mvp"].write(mvp.T.astype(np.float32).tobytes())
        target.use()
        target.clear(0.0, 0.0, 0.0, 0.0)
        if len(self.indices):
            array.render(gl.TRIANGLES)
        mask = np.empty((self.small[1], self.small[0]), dtype=np.uint8)
        target.read_into(mask, components=1)
        blurred.write(Image.fromarray(mask).filter(ImageFilter.GaussianBlur(self.radius)).tobytes())
        return blurred, _screen_box(mvp, flat, self.size, spare=self.spread)

    def close(self) -> None:
        if self._gl is not None:
            for resource in reversed(self._gl[1:]):
                if resource is not None:
                    resource.release()
            self._gl = None
