"""Where the viewer stands, and the per-frame camera poses that frame every sequence shown."""
from __future__ import annotations

import math
from dataclasses import dataclass

from typing import Sequence

import numpy as np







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
