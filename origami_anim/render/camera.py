"""Where the viewer stands, and the per-frame camera poses that frame every sequence shown."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class Camera:
    """Where the viewer stands. Angles in degrees; the sheet's top side faces +z.

    The camera is fitted once to every frame of the sequence it frames (the corrected one in a
    comparison) and centred on it, so it does not jump; `distance=None` fits the fold to the
    pane, a given distance keeps the centring. `orbit` turns the azimuth by that many degrees
    over the whole sequence.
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


PAD = 0.04
"""Share of the pane's width and of its height kept free at each edge around the framed fold."""


class CameraError(ValueError):
    """A camera that cannot show the fold (e.g. placed inside it); the message is one line."""


def _view(camera: Camera, sequences: Sequence[np.ndarray], width: int, height: int, frame_on: int | None = None,
          clear: tuple[float, float] = (0.0, 0.0)) -> _View:
    """Per-frame camera poses for one pane of `width` x `height`, the same for every sequence shown.

    The view is fitted to sequence `frame_on` (default: all of them) over all its frames, and
    centred on it in the part of the pane that `clear` (shares of the height kept for text at the
    top and at the bottom) leaves; the other sequences may leave the view. The clipping planes
    take in every sequence.
    """
    from origami_anim.render.frames import CornerSource

    # Each sequence (corners (N, C, 3), or a `frames.CornerSource`) is read a few frames at a time.
    sources = [s if isinstance(s, CornerSource) else CornerSource(None, corners=np.asarray(s, dtype=float))
               for s in sequences]
    framed = sources if frame_on is None else [sources[frame_on]]
    lo, hi = _bounds(framed)
    everything_lo, everything_hi = _bounds(sources)
    centre = 0.5 * (lo + hi)
    n = sources[0].n_frames
    az = np.radians(camera.azimuth + (np.linspace(0.0, camera.orbit, n) if n > 1 else np.zeros(1)))
    el = math.radians(camera.elevation)
    back = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.full(n, np.sin(el))], axis=1)
    poses = np.stack([_look_at(centre + b, centre) for b in back])  # per frame, not per face: N small matrices
    yfov = math.radians(camera.fov)
    window = _window(yfov, width / height, clear)
    if camera.orbit == 0:
        # One view sees every frame: fit every point of the framed sequence, centred.
        axes = poses[0, :3, :3]
        shift, distance = _fit_centred(_fit_points(framed, centre, axes), window, camera.distance)
        target = centre + axes[:, :2] @ shift
    else:
        # An orbit has a view per frame: fit the framed box's corners in every view, about its centre.
        target = centre
        distance = camera.distance or _fit_distance(poses[:, :3, :3], _box_corners(0.5 * (hi - lo)), window)
    _check_outside(camera, framed, target, back, distance, max(float(np.linalg.norm(hi - lo)), 1e-6))
    poses[:, :3, 3] = target + distance * back
    radius = max(float(np.linalg.norm(np.maximum(everything_hi - target, target - everything_lo))), 1e-6)
    znear = max(distance - 1.5 * radius, 0.01 * distance)
    return _View(poses, yfov, znear, distance + 1.5 * radius, 2 * distance * math.tan(yfov / 2) / height)


EXACT_FIT_POINTS = 50_000
"""Up to this many points the fit uses every one; beyond, each frame's box in camera coordinates."""


def _bounds(sources) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest coordinates (3,) over every frame of every source."""
    lows, highs = zip(*(s.bounds() for s in sources))
    return np.min(lows, axis=0), np.max(highs, axis=0)


def _fit_points(framed, centre: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """The points to fit, in camera axes about `centre`: all of them, or for large patterns the 8
    corners of each frame's camera-aligned box (it holds the frame's points, so their image fits
    where the box's does), found a few frames at a time."""
    # right, up, back (einsum: numpy's (P, 3) @ (3, 3) is several times slower on millions of points)
    points = sum(s.n_frames * s.n_corners for s in framed)
    if points <= EXACT_FIT_POINTS or len(framed) > 1:  # a few points, or several sequences framed: all at once
        every = np.concatenate([s.all().reshape(-1, 3) for s in framed])
        return _few_points(np.einsum("pi,ij->pj", every - centre, axes), framed[0].n_frames)
    boxes = []
    for _, corners in framed[0].chunks():
        local = np.einsum("pi,ij->pj", corners.reshape(-1, 3) - centre, axes).reshape(len(corners), -1, 3)
        boxes.append(_frame_boxes(local.min(axis=1), local.max(axis=1)))
    return np.concatenate(boxes)


def _few_points(local: np.ndarray, frames: int) -> np.ndarray:
    """`_fit_points` of points already in camera axes (frames x points, 3)."""
    if len(local) <= EXACT_FIT_POINTS:
        return local
    per_frame = local.reshape(frames, -1, 3)
    return _frame_boxes(per_frame.min(axis=1), per_frame.max(axis=1))


def _frame_boxes(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of each frame's box (frames x 8, 3) from its lowest and highest coordinates (frames, 3)."""
    signs = _box_corners(np.ones(3)) > 0  # (8, 3): which end of each axis
    return np.where(signs[None], hi[:, None], lo[:, None]).reshape(-1, 3)


def _window(yfov: float, aspect: float, clear: tuple[float, float]) -> tuple[float, float, float, float]:
    """(u_lo, u_hi, v_lo, v_hi): the part of the image plane (at unit depth) the fold may use."""
    tan_y = math.tan(yfov / 2)
    tan_x = tan_y * aspect
    top, bottom = clear
    return (-tan_x * (1 - 2 * PAD), tan_x * (1 - 2 * PAD),
            -tan_y * (1 - 2 * (bottom + PAD)), tan_y * (1 - 2 * (top + PAD)))


def _box_corners(half_size: np.ndarray) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return signs * half_size


def _fit_distance(axes: np.ndarray, points: np.ndarray, window) -> float:
    """The distance at which points (relative to the target) fit every view's window, about its centre."""
    u_lo, u_hi, v_lo, v_hi = window
    local = np.einsum("pi,nij->npj", points, axes)  # camera coordinates: right, up, back
    tan_x, tan_y = min(-u_lo, u_hi), min(-v_lo, v_hi)
    need = local[..., 2] + np.maximum(np.abs(local[..., 0]) / tan_x, np.abs(local[..., 1]) / tan_y)
    return max(1.03 * float(need.max()), 1e-6)


def _fit_centred(local: np.ndarray, window, distance: float | None) -> tuple[np.ndarray, float]:
    """Shift (right, up) of the target and the distance along `back` at which the points' image
    fills the window and sits centred in it (perspective: a shift is not a translation of the
    image, so both are solved for by bisection). With `distance` given, only the shift."""
    u_lo, u_hi, v_lo, v_hi = window
    x, y, z = local.T

    def layout(d):
        depth = d - z
        sx, sy = _centre(x, depth, u_lo + u_hi), _centre(y, depth, v_lo + v_hi)
        u, v = (x - sx) / depth, (y - sy) / depth
        fill = max((u.max() - u.min()) / (u_hi - u_lo), (v.max() - v.min()) / (v_hi - v_lo))
        return np.array([sx, sy]), fill

    if distance is not None:
        return layout(distance)[0], distance
    near = float(z.max()) + 1e-9 * (1.0 + float(np.abs(local).max()))
    far = near + 1.0
    while layout(far)[1] > 1.0:
        far = near + 2.0 * (far - near)
    for _ in range(60):
        mid = 0.5 * (near + far)
        near, far = (mid, far) if layout(mid)[1] > 1.0 else (near, mid)
    return layout(far)[0], far


def _centre(a: np.ndarray, depth: np.ndarray, middle_twice: float) -> float:
    """The shift s at which min and max of (a - s) / depth sum to `middle_twice` (bisection: the
    sum falls as s grows)."""
    reach = float(np.abs(a).max()) + abs(middle_twice) * float(depth.max()) + 1.0
    lo, hi = -reach, reach
    for _ in range(60):
        s = 0.5 * (lo + hi)
        image = (a - s) / depth
        lo, hi = (s, hi) if image.max() + image.min() > middle_twice else (lo, s)
    return 0.5 * (lo + hi)


def _check_outside(camera: Camera, framed, target: np.ndarray, back: np.ndarray, distance: float, size: float) -> None:
    """Refuse a given distance that puts the camera inside the framed fold's extent (it would see
    the paper from within, or nothing)."""
    if camera.distance is None:
        return
    # How far behind the target along `back` each point is, (P, N), a few frames of points at a time.
    reach = max(float(((c.reshape(-1, 3) - target) @ back.T).max()) for s in framed for _, c in s.chunks())
    if distance - reach < 0.02 * size:
        needed = reach + 0.02 * size
        raise CameraError(f"camera: distance {camera.distance:g} puts the camera inside the fold (it spans "
                          f"{size:.3g} sheet units); use at least {needed:.2g}, or leave distance out to fit the fold")
