"""Rendering: frames of a fold as shaded paper; raw and corrected side by side to mp4, gif or png.

pyrender (OpenGL through EGL, headless) is imported only inside the functions that render, so
importing origami_anim never needs GL; where no EGL context can be made, `RenderError` says so
in one line and names the system packages.

How the paper is drawn:
- Two-sided: each face is one mesh side per side of the sheet, with back-face culling: the top
  side (the face's local +z) in the front colour, the underside (reversed winding, negated normal)
  in the back colour. Culling shows exactly one of them, so they never fight.
- Creases and the sheet's outline are bands cut from the faces themselves along their edges (each
  face of a crease draws half the line). They are coplanar with their face and part of its
  tessellation, so upper layers hide them and they never fight with their own face.
- A flat fold puts zero-thickness layers in one plane, where they would fight in the depth
  buffer. Each face is moved by a tiny offset so that across every crease folded (nearly) flat,
  one face sits just on the side of the other it is folded onto; every other crease keeps its
  faces together (a least-squares fit over all creases, see `layer_offsets`). On which side an
  exactly flat fold lies is not in the geometry: it is the crease's assignment (M or V), else the
  side of the nearest frame where the fold is not flat, else valley. So flat folds render in
  the intended layer order only if the pattern carries assignments.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from origami_anim.io.atomic import atomic_path
from origami_anim.model.kinematics import assignment_signs, face_normals, fold_angles_from_corners, fold_sides
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners
from origami_anim.render.quality import DEFAULT_QUALITY, QUALITY, Quality, get_quality, quality_help

__all__ = [
    "CAPTIONS", "FORMATS", "QUALITY", "Camera", "Quality", "RenderError", "RenderResult", "Style",
    "check_rendering", "quality_help", "render_comparison", "render_frames", "render_still",
]

GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
FORMATS = ("mp4", "gif")
CAPTIONS = ("raw interpolation", "spring-hinge corrected")
LAYER_OFFSET = 2e-3
"""How far a flat-folded layer sits from the one it is folded onto, in units of the sheet's size."""


class RenderError(RuntimeError):
    """Rendering cannot run on this machine; the message is one line a person can act on."""


# ------------------------------------------------------------------------------ settings
def _srgb(hex_colour: str) -> np.ndarray:
    h = hex_colour.lstrip("#")
    return np.array([int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4)])


@dataclass(frozen=True)
class Style:
    """Colours (sRGB hex) of the paper, its lines, the background and the text."""

    front: str = "#e2a63c"  # the sheet's top side: a kami colour
    back: str = "#f7f3ea"  # the underside: off-white paper
    background: str = "#dfe2e5"
    mountain: str = "#b0281f"
    valley: str = "#1f5cbf"
    unassigned: str = "#6e665c"
    flat: str = "#b8ad9c"  # 'F' creases: drawn, but faint
    boundary: str = "#3a332b"
    text: str = "#1c1c1c"
    panel: str = "#ffffff"

    def crease_colour(self, assignment: str) -> str:
        return {"M": self.mountain, "V": self.valley, "F": self.flat}.get(assignment, self.unassigned)


@dataclass(frozen=True)
class Camera:
    """Where the viewer stands. Angles in degrees; the sheet's top side faces +z.

    The camera looks at the centre of the bounding box of all frames (of every sequence shown),
    so it does not jump; `distance=None` fits that box in view. `orbit` turns the azimuth by that
    many degrees over the whole sequence.
    """

    azimuth: float = -60.0  # about +z, measured from +x
    elevation: float = 40.0  # above the sheet's plane
    distance: float | None = None  # from the target, in sheet units
    orbit: float = 0.0
    fov: float = 30.0  # vertical field of view

    def __post_init__(self):
        for name in ("azimuth", "elevation", "orbit", "fov"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"camera: {name} must be a finite number of degrees")
        if not -90.0 <= self.elevation <= 90.0:
            raise ValueError(f"camera: elevation {self.elevation} is out of range (-90 to 90 degrees)")
        if not 1.0 <= self.fov <= 120.0:
            raise ValueError(f"camera: fov {self.fov} is out of range (1 to 120 degrees)")
        if self.distance is not None and not (math.isfinite(self.distance) and self.distance > 0):
            raise ValueError(f"camera: distance must be a positive number of sheet units, got {self.distance}")


@dataclass(frozen=True)
class _View:
    poses: np.ndarray  # (N, 4, 4) camera-to-world, one per frame
    yfov: float  # radians
    znear: float
    zfar: float
    units_per_pixel: float  # world size of one pixel at the target


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    back = eye - target
    back /= np.linalg.norm(back)
    up = np.array([0.0, 0.0, 1.0]) if abs(back[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, np.cross(back, right), back, eye
    return pose


def _view(camera: Camera, sequences: Sequence[np.ndarray], width: int, height: int) -> _View:
    stacked = np.concatenate([s.reshape(-1, 3) for s in sequences])
    lo, hi = stacked.min(axis=0), stacked.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
    n = sequences[0].shape[0]
    az = np.radians(camera.azimuth + (np.linspace(0.0, camera.orbit, n) if n > 1 else np.zeros(1)))
    el = math.radians(camera.elevation)
    back = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.full(n, np.sin(el))], axis=1)
    poses = np.stack([_look_at(target + b, target) for b in back])  # per frame, not per face: N small matrices
    yfov = math.radians(camera.fov)
    if camera.distance is None:
        # Without an orbit one view sees every frame: fit all corners. An orbit has a view per
        # frame: fit the bounding box's corners, to keep the work small.
        points = stacked - target if camera.orbit == 0 else _box_corners(0.5 * (hi - lo))
        axes = poses[:1, :3, :3] if camera.orbit == 0 else poses[:, :3, :3]
        distance = _fit_distance(axes, points, yfov, width / height)
    else:
        distance = camera.distance
    poses[:, :3, 3] = target + distance * back
    znear = max(distance - 1.5 * radius, 0.01 * distance)
    return _View(poses, yfov, znear, distance + 1.5 * radius, 2 * distance * math.tan(yfov / 2) / height)


def _box_corners(half_size: np.ndarray) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return signs * half_size


def _fit_distance(axes: np.ndarray, points: np.ndarray, yfov: float, aspect: float) -> float:
    """The distance at which points (relative to the target) fit every view, leaving room for the text."""
    local = np.einsum("pi,nij->npj", points, axes)  # camera coordinates: right, up, back
    tan_y = 0.80 * math.tan(yfov / 2)  # captions above, readouts below
    tan_x = 0.94 * math.tan(yfov / 2) * aspect
    need = local[..., 2] + np.maximum(np.abs(local[..., 0]) / tan_x, np.abs(local[..., 1]) / tan_y)
    return max(1.03 * float(need.max()), 1e-6)


# ------------------------------------------------------------------------------ geometry
def _crease_of_corner(pattern: CreasePattern) -> np.ndarray:
    """The crease along the edge from each corner to the next one, -1 on the sheet's outline, (C,)."""
    edge_to_crease = np.full(len(pattern.edges), -1)
    edge_to_crease[pattern.crease_edges] = np.arange(pattern.n_creases)
    return edge_to_crease[pattern.edge_of_corner]


def layer_offsets(pattern: CreasePattern, normals: np.ndarray, angles: np.ndarray, sides: np.ndarray, lift: float) -> np.ndarray:
    """Per-face world offsets (N, F, 3) that stack the layers of flat folds apart (see module).

    Least squares over every crease of every frame at once (one block-diagonal sparse system):
    a crease folded flat asks its right face to sit `lift` onto the left face's side it folds to;
    any other crease asks the two to stay together. Where a cycle of creases cannot satisfy both,
    the mismatch is spread thinly instead of landing on one crease.
    """
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    n, f = normals.shape[:2]
    t = np.clip((np.abs(angles) - 2 * math.pi / 3) / (math.pi / 3 - 0.15), 0.0, 1.0)
    flatness = t * t * (3 - 2 * t)  # 0 up to 120 degrees, 1 from about 171: no popping
    if n == 0 or not flatness.any():
        return np.zeros(normals.shape)
    left, right = pattern.crease_faces.T
    frame = (np.arange(n) * f)[:, None]
    li, ri = (frame + left).ravel(), (frame + right).ravel()  # unknowns: one per face per frame
    target = ((lift * flatness * sides)[..., None] * normals[:, left]).reshape(-1, 3)  # wanted o_right - o_left
    size, ones = n * f, np.ones(len(li))
    # Normal equations of sum |o_right - o_left - target|^2: a graph Laplacian per frame.
    laplacian = sparse.coo_matrix((np.concatenate([ones, ones, -ones, -ones]),
                                   (np.concatenate([li, ri, li, ri]), np.concatenate([li, ri, ri, li]))), shape=(size, size))
    system = (laplacian + 1e-6 * sparse.identity(size)).tocsc()  # the tiny diagonal pins the free translation
    rhs = np.stack([np.bincount(ri, target[:, k], size) - np.bincount(li, target[:, k], size) for k in range(3)], axis=1)
    return np.asarray(spsolve(system, rhs)).reshape(n, f, 3)


@dataclass(frozen=True)
class _PaperMesh:
    """Everything about the drawn mesh that does not change per frame.

    Vertices per side: the inset corners Q (C), then for each corner c its edge band
    (P_c, P_next, Q_next, Q_c) (4C). Q_c = P_c + a_c (P_next - P_c) + b_c (P_prev - P_c).
    """

    a: np.ndarray  # (C, 1)
    b: np.ndarray  # (C, 1)
    next: np.ndarray  # (C,) next corner around its face
    prev: np.ndarray  # (C,) previous corner around its face
    band: np.ndarray  # (4C,) corner index of each band vertex's P or Q
    band_is_inner: np.ndarray  # (4C,) True where the band vertex is a Q
    vertex_face: np.ndarray  # (5C,) face of each vertex of one side
    albedo: np.ndarray  # (10C, 3) linear RGB, front side then back side
    indices: np.ndarray  # (2 (T + 2C), 3) triangles, front side then back side

    @staticmethod
    def build(pattern: CreasePattern, line_width: float, style: Style) -> "_PaperMesh":
        c = pattern.n_corners
        nxt = pattern.next_corner
        prev = np.empty(c, dtype=np.int64)
        prev[nxt] = np.arange(c)
        xy = pattern.corner_xy
        is_crease = pattern.edge_face_count[pattern.edge_of_corner] == 2
        # Half the line on each face of a crease; the outline has one face, so it draws it whole.
        width_out = np.where(is_crease, 0.5, 1.0) * line_width  # band along edge c -> next
        d_out, d_in = xy[nxt] - xy, xy[prev] - xy
        len_out, len_in = np.linalg.norm(d_out, axis=1), np.linalg.norm(d_in, axis=1)
        sin = (d_out[:, 0] * d_in[:, 1] - d_out[:, 1] * d_in[:, 0]) / (len_out * len_in)
        # Thin bands on faces too small for them: at most 0.4 of the inradius (2 area / perimeter).
        inradius = 2 * pattern.areas / np.bincount(pattern.face_of_corner, len_out, minlength=pattern.n_faces)
        widest = np.maximum.reduceat(width_out, pattern.corner_offsets[:-1])
        width_out = width_out * np.minimum(1.0, 0.4 * inradius / widest)[pattern.face_of_corner]
        a = width_out[prev] / (sin * len_out)
        b = width_out / (sin * len_in)

        band = np.stack([np.arange(c), nxt, nxt, np.arange(c)], axis=1).ravel()
        band_is_inner = np.tile([False, False, True, True], c)
        vertex_face = np.concatenate([pattern.face_of_corner, np.repeat(pattern.face_of_corner, 4)])
        albedo = _PaperMesh._albedo(pattern, style)
        base = c + 4 * np.arange(c)[:, None]
        one_side = np.concatenate([pattern.triangles, base + [0, 1, 2], base + [0, 2, 3]])
        indices = np.concatenate([one_side, one_side[:, ::-1] + 5 * c])
        return _PaperMesh(a[:, None], b[:, None], nxt, prev, band, band_is_inner, vertex_face, albedo, indices)

    @staticmethod
    def _albedo(pattern: CreasePattern, style: Style) -> np.ndarray:
        crease = _crease_of_corner(pattern)
        palette = np.array([_srgb(style.crease_colour(a)) for a in pattern.crease_assignment] + [_srgb(style.boundary)])
        line = palette[np.where(crease >= 0, crease, len(palette) - 1)]  # (C, 3)
        band = np.repeat(line, 4, axis=0)
        c = pattern.n_corners
        sides = [np.concatenate([np.tile(_srgb(paper), (c, 1)), band]) for paper in (style.front, style.back)]
        return np.concatenate(sides) ** 2.2  # light adds in linear light

    def vertices(self, corners: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and normals (10C, 3) of both sides in one frame, from corners (C, 3), normals (F, 3)."""
        inner = corners + self.a * (corners[self.next] - corners) + self.b * (corners[self.prev] - corners)
        band = np.where(self.band_is_inner[:, None], inner[self.band], corners[self.band])
        positions = np.concatenate([inner, band])
        n = normals[self.vertex_face]
        return np.concatenate([positions, positions]).astype(np.float32), np.concatenate([n, -n])


def _prepare(pattern: CreasePattern, sequences: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per sequence: corners with flat layers lifted apart, and face normals."""
    lift = LAYER_OFFSET * pattern.sheet_size
    prepared = []
    for corners in sequences:
        normals = face_normals(pattern, corners)
        angles = fold_angles_from_corners(pattern, corners, normals=normals)
        sides = fold_sides(angles, assignment_signs(pattern))
        offsets = layer_offsets(pattern, normals, angles, sides, lift)
        prepared.append((corners + offsets[:, pattern.face_of_corner], normals))
    return prepared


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
@lru_cache(maxsize=16)
def _font(size: int, bold: bool = False):
    from importlib.util import find_spec

    from PIL import ImageFont

    spec = find_spec("pyrender")  # finds pyrender's bundled Open Sans without importing it (no GL)
    if spec and spec.submodule_search_locations:
        path = Path(spec.submodule_search_locations[0], "fonts", f"OpenSans-{'Bold' if bold else 'Regular'}.ttf")
        with contextlib.suppress(OSError):
            return ImageFont.truetype(str(path), size)
    return ImageFont.load_default(size=size)


LINE_SPACING = 1.25


@lru_cache(maxsize=1)
def _measure():
    """A drawing context only for measuring text."""
    from PIL import Image, ImageDraw

    return ImageDraw.Draw(Image.new("RGB", (1, 1)))


def _rgb255(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(round(255 * v)) for v in _srgb(hex_colour))


def _text_box(measure, lines, font, x, y, from_bottom=False):
    """Box (x, y, w, h) and padding of a text block with its top left (or bottom left) at x, y."""
    size = font.size
    pad = max(2, size // 3)
    w = int(max(measure.textlength(line, font=font) for line in lines)) + 2 * pad
    h = int(size * (1 + LINE_SPACING * (len(lines) - 1))) + 2 * pad
    return (x, y - h if from_bottom else y, w, h), pad


def _blend_panel(image: np.ndarray, box, style: Style) -> None:
    """A translucent light panel behind text, blended in place (Pillow has no alpha on RGB)."""
    x, y, w, h = (int(v) for v in box)
    region = image[max(y, 0):max(y + h, 0), max(x, 0):max(x + w, 0)]
    region[:] = (0.22 * region + 0.78 * 255 * _srgb(style.panel)).astype(np.uint8)


def _annotate(frame: np.ndarray, halves: list[dict], style: Style, legend: list[tuple[str, str, str]] | None) -> np.ndarray:
    """Each half's caption (top left) and readout lines (bottom left), a divider, and a legend."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    half_w = w // len(halves)
    margin = max(4, h // 40)
    big, small = _font(max(10, round(h * 0.042)), True), _font(max(9, round(h * 0.03)))
    measure = _measure()
    blocks = []  # (box, pad, lines, font)
    for k, half in enumerate(halves):
        x = k * half_w + margin
        if half.get("caption"):
            blocks.append((*_text_box(measure, [half["caption"]], big, x, margin), [half["caption"]], big))
        if half.get("lines"):
            blocks.append((*_text_box(measure, half["lines"], small, x, h - margin, from_bottom=True), half["lines"], small))
    image = frame.copy()
    for box, *_ in blocks:
        _blend_panel(image, box, style)
    if legend:
        layout = _legend_layout(measure, legend, small, margin, w, h)
        pad = small.size // 3
        _blend_panel(image, (layout[0] - pad, layout[1] - pad, layout[2] + 2 * pad, layout[3] * len(legend) + 2 * pad), style)
    if len(halves) > 1:
        image[:, half_w - 1:half_w + 1] = (0.4 * 255 + 0.6 * 255 * _srgb(style.boundary)).astype(np.uint8)
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    for (x, y, _, _), pad, lines, font in blocks:
        for i, line in enumerate(lines):
            draw.text((x + pad, y + pad + i * LINE_SPACING * font.size), line, font=font, fill=_rgb255(style.text), anchor="la")
    if legend:
        _draw_legend(draw, legend, small, layout, style)
    return np.asarray(pil)


def _legend_layout(measure, entries, font, margin, w, h):
    """Top-left corner, width and row height of the legend in the bottom right corner."""
    size = font.size
    row, key = 1.3 * size, 1.6 * size
    width = key + 0.4 * size + max(measure.textlength(label, font=font) for _, _, label in entries)
    return w - margin - width, h - margin - row * len(entries), width, row


def _draw_legend(draw, entries, font, layout, style):
    """Entries (kind, colour, label), one a row; kind is 'swatch' (paper) or 'line' (crease)."""
    x, y, _, row = layout
    size = font.size
    key = 1.6 * size
    for k, (kind, colour, label) in enumerate(entries):
        top = y + k * row
        if kind == "swatch":
            draw.rectangle([x, top + 0.25 * size, x + key, top + 1.1 * size], fill=_rgb255(colour), outline=_rgb255(style.boundary))
        else:
            draw.line([x, top + 0.7 * size, x + key, top + 0.7 * size], fill=_rgb255(colour), width=max(2, round(size / 6)))
        draw.text((x + key + 0.4 * size, top), label, font=font, fill=_rgb255(style.text), anchor="la")


def _legend(pattern: CreasePattern, style: Style) -> list[tuple[str, str, str]]:
    entries = [("swatch", style.front, "top side"), ("swatch", style.back, "underside")]
    present = set(pattern.crease_assignment)
    entries += [("line", style.mountain, "mountain")] if "M" in present else []
    entries += [("line", style.valley, "valley")] if "V" in present else []
    return entries


# ------------------------------------------------------------------------------ checks
def _check_texts(texts, n: int, name: str) -> list[list[str]] | None:
    """None, one string for every frame, or one string per frame -> per-frame lists of lines."""
    if texts is None:
        return None
    if isinstance(texts, str):
        texts = [texts] * n
    texts = list(texts)
    if len(texts) != n:
        raise ValueError(f"{name}: expected one string per frame ({n}), got {len(texts)}")
    return [str(t).splitlines() for t in texts]


def _check_overlay(overlay, n: int) -> tuple[list | None, list | None]:
    if overlay is None:
        return None, None
    if isinstance(overlay, str) or len(overlay) != 2:
        raise ValueError("overlay: expected a pair (raw lines, corrected lines), each one string per frame")
    return _check_texts(overlay[0], n, "overlay[0]"), _check_texts(overlay[1], n, "overlay[1]")


def _resolve_format(out_path: Path, fmt: str | None) -> str:
    if fmt is None:
        fmt = out_path.suffix.lstrip(".").lower()
        if fmt not in FORMATS:
            raise ValueError(f"format: cannot tell the format from {str(out_path)!r} (name it .mp4 or .gif, or pass format)")
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise ValueError(f"format: {fmt!r} is not one of {', '.join(FORMATS)}")
    return fmt


def _resolve_quality(quality) -> Quality:
    q = quality if isinstance(quality, Quality) else get_quality(str(quality))
    if q.width % 4 or q.height % 2:
        raise ValueError(f"quality: frame size {q.width}x{q.height} must have a width divisible by 4 and an even height (yuv420p video of two equal halves)")
    return q


def _frame_schedule(n: int, source_fps: float | None, max_fps: float) -> tuple[np.ndarray, float]:
    """Which frames to show and at what rate: thinned to max_fps, keeping the duration."""
    if source_fps is None or source_fps <= max_fps:
        return np.arange(n), float(source_fps or max_fps)
    if not (math.isfinite(source_fps) and source_fps > 0):
        raise ValueError(f"fps: must be a positive number, got {source_fps}")
    picks = np.unique(np.round(np.arange(0, n, source_fps / max_fps)).astype(int).clip(0, n - 1))
    if picks[-1] != n - 1:  # always end on the last keyframe
        picks = np.append(picks, n - 1)
    return picks, float(max_fps)


# ------------------------------------------------------------------------------ output
class _GifWriter:
    def __init__(self, path: Path, fps: float):
        import imageio.v3 as iio

        self._file = iio.imopen(path, "w", plugin="pillow", extension=".gif")
        self._duration = int(round(1000.0 / fps))

    def append_data(self, frame: np.ndarray) -> None:
        self._file.write(frame, duration=self._duration, loop=0)

    def close(self) -> None:
        self._file.close()


class _Mp4Writer:
    """H.264 in yuv420p (what players expect; needs even sizes) through imageio-ffmpeg's ffmpeg."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        import imageio_ffmpeg

        # Straight to imageio-ffmpeg: imageio itself refuses a path whose suffix is not a video's.
        self._frames = imageio_ffmpeg.write_frames(
            str(path), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
            ffmpeg_log_level="error", output_params=["-crf", "18", "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"])
        self._frames.send(None)

    def append_data(self, frame: np.ndarray) -> None:
        self._frames.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        self._frames.close()


def _open_writer(path: Path, fmt: str, size: tuple[int, int], fps: float):
    return _GifWriter(path, fps) if fmt == "gif" else _Mp4Writer(path, size, fps)


class _Progress:
    """tqdm on a terminal; otherwise a plain line to stderr about every 10%."""

    def __init__(self, total: int, enabled: bool, label: str):
        self.total, self.enabled, self.label, self.done, self.reported = total, enabled, label, 0, 0
        self.bar = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="frame", file=sys.stderr, leave=False)

    def update(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update()
        elif self.enabled and (self.done * 10 // self.total > self.reported or self.done == self.total):
            self.reported = self.done * 10 // self.total
            print(f"{self.label}: {self.done}/{self.total} frames ({100 * self.done // self.total}%)", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass(frozen=True)
class RenderResult:
    path: Path
    frames: int  # frames written
    fps: float
    width: int
    height: int
    seconds: float  # wall time of rendering and encoding

    @property
    def ms_per_frame(self) -> float:
        return 1000.0 * self.seconds / max(self.frames, 1)


# ------------------------------------------------------------------------------ public API
def render_frames(pattern: CreasePattern, corners, camera: Camera | None = None, width: int = 640, height: int = 480,
                  captions=None, style: Style | None = None, line_px: float = 2.0) -> np.ndarray:
    """Render every frame of one sequence of corner positions (N, C, 3): (N, height, width, 3) uint8.

    `captions`: None, one string for all frames or one per frame, drawn at the top left.
    """
    corners = checked_corners(pattern, corners, "corners")
    texts = _check_texts(captions, len(corners), "captions")
    style = style or Style()
    out = np.empty((len(corners), height, width, 3), dtype=np.uint8)
    with _Painter(pattern, [corners], camera or Camera(), width, height, line_px, style) as painter:
        for i in range(len(corners)):
            frame = painter.render(0, i)
            if texts and texts[i]:
                frame = _annotate(frame, [{"caption": " ".join(texts[i])}], style, None)
            out[i] = frame
    return out


class _Comparison:
    """Frames of the side-by-side video: raw on the left, corrected on the right."""

    def __init__(self, pattern, raw, corrected, quality: Quality, camera, captions, overlay, style):
        self.n = len(raw)
        self.style = style
        self.captions = tuple(captions) if captions is not None else ("", "")
        if len(self.captions) != 2:
            raise ValueError("captions: expected a pair (left caption, right caption)")
        self.overlay = _check_overlay(overlay, self.n)
        self.legend = _legend(pattern, style)
        self.painter = _Painter(pattern, [raw, corrected], camera or Camera(), quality.width // 2, quality.height,
                                quality.line_px, style)

    def frame(self, i: int) -> np.ndarray:
        halves = [self.painter.render(k, i) for k in (0, 1)]
        info = [{"caption": self.captions[k], "lines": [f"frame {i} / {self.n - 1}"] + (self.overlay[k][i] if self.overlay[k] else [])}
                for k in (0, 1)]
        return _annotate(np.concatenate(halves, axis=1), info, self.style, self.legend)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.painter.__exit__(*exc)


def _comparison_inputs(pattern, raw_corners, corrected_corners):
    raw = checked_corners(pattern, raw_corners, "raw_corners")
    corrected = checked_corners(pattern, corrected_corners, "corrected_corners")
    if len(raw) != len(corrected):
        raise ValueError(f"corrected_corners: {len(corrected)} frames, but raw_corners has {len(raw)} (they are shown side by side)")
    return raw, corrected


def render_comparison(pattern: CreasePattern, raw_corners, corrected_corners, out_path, quality=DEFAULT_QUALITY,
                      camera: Camera | None = None, fps: float | None = None, overlay=None, progress: bool = True,
                      format: str | None = None, captions=CAPTIONS, style: Style | None = None) -> RenderResult:
    """Write a video: the raw sequence on the left, the corrected one on the right.

    `quality`: a key of QUALITY or a Quality. `fps`: the rate the sequences were made at (the
    scene's animation fps); above the preset's rate they are thinned to it, keeping the duration;
    None plays every frame at the preset's rate. `overlay`: (raw lines, corrected lines), one
    string per frame each (may hold newlines), shown under the frame number. `format`: mp4 or gif,
    else from the suffix of out_path. The file appears only when complete; a failure or an
    interrupt leaves any earlier file at out_path as it was.
    """
    out_path = Path(out_path)
    fmt = _resolve_format(out_path, format)
    q = _resolve_quality(quality)
    raw, corrected = _comparison_inputs(pattern, raw_corners, corrected_corners)
    picks, out_fps = _frame_schedule(len(raw), fps, q.fps)
    start = time.perf_counter()
    with _Comparison(pattern, raw, corrected, q, camera, captions, overlay, style or Style()) as comparison:
        with atomic_path(out_path) as tmp:
            writer = _open_writer(tmp, fmt, (q.width, q.height), out_fps)
            bar = _Progress(len(picks), progress, f"render {out_path.name}")
            try:
                for i in picks:
                    writer.append_data(comparison.frame(int(i)))
                    bar.update()
            except BaseException:
                with contextlib.suppress(Exception):
                    writer.close()
                raise
            finally:
                bar.close()
            writer.close()
    return RenderResult(out_path, len(picks), out_fps, q.width, q.height, time.perf_counter() - start)


def render_still(pattern: CreasePattern, raw_corners, corrected_corners, out_path, frame: int = -1,
                 quality=DEFAULT_QUALITY, camera: Camera | None = None, overlay=None, captions=CAPTIONS,
                 style: Style | None = None) -> Path:
    """Write one frame of the comparison (default the last) as a PNG, e.g. for the README."""
    from PIL import Image

    out_path = Path(out_path)
    q = _resolve_quality(quality)
    raw, corrected = _comparison_inputs(pattern, raw_corners, corrected_corners)
    if not -len(raw) <= frame < len(raw):
        raise ValueError(f"frame: {frame} is out of range for {len(raw)} frames")
    with _Comparison(pattern, raw, corrected, q, camera, captions, overlay, style or Style()) as comparison:
        image = comparison.frame(frame % len(raw))
        with atomic_path(out_path) as tmp:
            Image.fromarray(image).save(tmp, format="PNG")
    return out_path
