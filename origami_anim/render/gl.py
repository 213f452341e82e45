"""The OpenGL part (pyrender over EGL, imported only when a frame is drawn): one offscreen
context reused for every frame; lighting is computed per vertex here and GL draws unlit."""
from __future__ import annotations

import contextlib
import math
import os
from dataclasses import replace

import numpy as np

from origami_anim.errors import RenderError  # one hierarchy: errors.py (importable from here as before)
from origami_anim.render.camera import _View, _view
from origami_anim.render.paper_mesh import _PaperMesh, _prepare
from origami_anim.render.style import Style, _srgb

GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"


# ------------------------------------------------------------------------------ OpenGL
def _gl_message(exc: BaseException, what: str = "no OpenGL context through EGL") -> str:
    reason = " ".join(str(exc).split())[:160] or type(exc).__name__
    return (f"cannot render: {what} ({reason}); headless rendering needs the Debian "
            f"packages {GL_PACKAGES} (apt-get install {GL_PACKAGES})")


def _import_pyrender():
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")  # must precede the first OpenGL import
    try:
        import pyrender
    except Exception as exc:
        raise RenderError(_gl_message(exc)) from None
    return pyrender


AMBIENT, HEADLIGHT, KEYLIGHT = 0.34, 0.48, 0.32
KEY_FROM = np.array([-0.3, 1.0, 0.5]) / np.linalg.norm([-0.3, 1.0, 0.5])
"""The key light comes from above and left of the viewer (camera coordinates: right, up, back)."""


def _shade(albedo: np.ndarray, normals: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """sRGB vertex colours (V, 4) lit by ambient, a headlight and a key light (Lambert).

    Faces are flat and the lights directional, so lighting per vertex is exact per face; doing it
    here lets GL draw unlit (pyrender's FLAT), which is much faster on a software renderer.
    """
    to_camera, to_key = pose[:3, 2], pose[:3, :3] @ KEY_FROM
    light = AMBIENT + HEADLIGHT * np.clip(normals @ to_camera, 0, None) + KEYLIGHT * np.clip(normals @ to_key, 0, None)
    rgb = np.clip(albedo * light[:, None], 0.0, 1.0) ** (1 / 2.2)
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1).astype(np.float32)


class _Renderer:
    """One offscreen GL context and scene, reused for every frame of every half."""

    def __init__(self, width: int, height: int, view: _View, style: Style):
        self._pyrender = pr = _import_pyrender()
        try:
            self._gl = pr.OffscreenRenderer(width, height)
        except Exception as exc:
            raise RenderError(_gl_message(exc)) from None
        self.scene = pr.Scene(bg_color=[*_srgb(style.background), 1.0])
        camera = pr.PerspectiveCamera(yfov=view.yfov, znear=view.znear, zfar=view.zfar, aspectRatio=width / height)
        self.camera = self.scene.add(camera)
        # Single-sided (culled): each side of the sheet is its own triangles, only one of them drawn.
        self.material = pr.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0], doubleSided=False)
        self.mesh_node = None

    def render(self, positions: np.ndarray, colours: np.ndarray, indices: np.ndarray, pose: np.ndarray,
               with_coverage: bool = False):
        """The colour image (and, if asked, where anything was drawn: the alpha of an RGBA read
        over a transparent background, cheaper than reading depth)."""
        pr = self._pyrender
        if self.mesh_node is not None:
            self.scene.remove_node(self.mesh_node)
        primitive = pr.Primitive(positions=positions, color_0=colours, indices=indices, material=self.material,
                                 mode=pr.constants.GLTF.TRIANGLES)
        self.mesh_node = self.scene.add(pr.Mesh([primitive]))
        self.scene.set_pose(self.camera, pose)
        flags = pr.RenderFlags.FLAT
        if with_coverage:
            self.scene.bg_color[3] = 0.0
            flags |= pr.RenderFlags.RGBA
        try:
            colour, _ = self._gl.render(self.scene, flags=flags)
        except Exception as exc:
            if type(exc).__module__.startswith("OpenGL"):  # the GL stack failed, not this code
                raise RenderError(_gl_message(exc, "OpenGL failed while drawing")) from None
            raise
        finally:
            self.scene.bg_color[3] = 1.0
        return (colour[..., :3].copy(), colour[..., 3] > 0) if with_coverage else colour

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._gl.delete()


def check_rendering() -> None:
    """Raise RenderError (one line) if no headless OpenGL context can be made here."""
    pr = _import_pyrender()
    try:
        pr.OffscreenRenderer(16, 16).delete()
    except Exception as exc:
        raise RenderError(_gl_message(exc)) from None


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
        self.renderer = _Renderer(width, height, self.view, style)
        self.aspect = width / height
        self.sequences = sequences
        self.shadow = _Shadow(pattern, sequences[frame_on or 0], width, height, self.view, style) if shadow else None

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
        self.renderer.close()
        if self.shadow is not None:
            self.shadow.renderer.close()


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
        self.radius = max(1.0, SHADOW_BLUR * small[1])
        self.renderer = _Renderer(*small, view, replace(style, background="#ffffff"))

    def lay(self, corners: np.ndarray, pose: np.ndarray, image: np.ndarray, covered: np.ndarray) -> np.ndarray:
        """`image` with the shadow laid on its background (where `covered` is False), in place."""
        from PIL import Image, ImageFilter

        flat = corners.astype(np.float32).copy()
        flat[:, 2] = self.ground
        mask = self.renderer.render(flat, self.colours, self.indices, pose)[..., 0]
        soft = np.asarray(Image.fromarray(255 - mask).filter(ImageFilter.GaussianBlur(self.radius))
                          .resize(self.size, Image.BILINEAR))
        rows, cols = np.flatnonzero(soft.any(axis=1)), np.flatnonzero(soft.any(axis=0))
        if not len(rows):
            return image
        box = np.s_[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]  # only where there is a shadow
        keep = 65536 - ((int(SHADOW_STRENGTH * 65536) // 255) * soft[box].astype(np.uint32)) * ~covered[box]
        image[box] = (image[box] * keep[..., None] >> 16).astype(np.uint8)
        return image
