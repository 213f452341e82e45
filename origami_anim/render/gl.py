"""The OpenGL part (pyrender over EGL, imported only when a frame is drawn): one offscreen
context reused for every frame; lighting is computed per vertex here and GL draws unlit."""
from __future__ import annotations

import contextlib
import os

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

    def render(self, positions: np.ndarray, colours: np.ndarray, indices: np.ndarray, pose: np.ndarray) -> np.ndarray:
        pr = self._pyrender
        if self.mesh_node is not None:
            self.scene.remove_node(self.mesh_node)
        primitive = pr.Primitive(positions=positions, color_0=colours, indices=indices, material=self.material,
                                 mode=pr.constants.GLTF.TRIANGLES)
        self.mesh_node = self.scene.add(pr.Mesh([primitive]))
        self.scene.set_pose(self.camera, pose)
        try:
            colour, _ = self._gl.render(self.scene, flags=pr.RenderFlags.FLAT)
        except Exception as exc:
            if type(exc).__module__.startswith("OpenGL"):  # the GL stack failed, not this code
                raise RenderError(_gl_message(exc, "OpenGL failed while drawing")) from None
            raise
        return colour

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


class _Painter:
    """Renders frames of one or more sequences of one pattern through one renderer and view."""

    def __init__(self, pattern, sequences, camera, width, height, line_px, style):
        self.view = _view(camera, sequences, width, height)
        self.mesh = _PaperMesh.build(pattern, line_px * self.view.units_per_pixel, style)
        self.prepared = _prepare(pattern, sequences)
        self.renderer = _Renderer(width, height, self.view, style)

    def render(self, sequence: int, frame: int) -> np.ndarray:
        corners, normals = self.prepared[sequence]
        pose = self.view.poses[frame]
        positions, vertex_normals = self.mesh.vertices(corners[frame], normals[frame])
        colours = _shade(self.mesh.albedo, vertex_normals, pose)
        return self.renderer.render(positions, colours, self.mesh.indices, pose)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.renderer.close()


# ------------------------------------------------------------------------------ text
