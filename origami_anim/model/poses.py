"""Poses: the state. Per face a rotation and the world position of its centroid, per frame.

`rot` is (N, F, 4) unit quaternions, scalar-last [x, y, z, w] as in scipy and glTF; `pos` is
(N, F, 3). A face's corner c is at `pos[f] + R(rot[f]) @ corner_local[c]` in world space.
The quaternion helpers here are the few hot-path operations done on whole arrays; anything that
is not hot goes through `scipy.spatial.transform.Rotation`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from origami_anim.model.pattern import CreasePattern


@dataclass(frozen=True, eq=False)
class Poses:
    rot: np.ndarray  # (N, F, 4) scalar-last unit quaternions
    pos: np.ndarray  # (N, F, 3) centroid positions

    def __post_init__(self):
        rot = np.asarray(self.rot, dtype=float)
        pos = np.asarray(self.pos, dtype=float)
        if rot.ndim == 2:
            rot, pos = rot[None], pos[None]
        if rot.shape[:2] != pos.shape[:2] or rot.shape[-1] != 4 or pos.shape[-1] != 3:
            raise ValueError(f"Poses: rot {rot.shape} and pos {pos.shape} do not match (N, F, 4) / (N, F, 3)")
        object.__setattr__(self, "rot", rot)
        object.__setattr__(self, "pos", pos)

    @property
    def n_frames(self) -> int:
        return self.rot.shape[0]

    @property
    def n_faces(self) -> int:
        return self.rot.shape[1]

    def __getitem__(self, frames) -> "Poses":
        rot, pos = self.rot[frames], self.pos[frames]
        if rot.ndim == 2:
            rot, pos = rot[None], pos[None]
        return Poses(rot, pos)

    @staticmethod
    def flat(pattern: CreasePattern, n_frames: int = 1) -> "Poses":
        """Every face at its crease-pattern place (z = 0, unrotated)."""
        rot = np.zeros((n_frames, pattern.n_faces, 4))
        rot[..., 3] = 1.0
        pos = np.zeros((n_frames, pattern.n_faces, 3))
        pos[..., :2] = pattern.centroids
        return Poses(rot, pos)

    @staticmethod
    def concatenate(parts: list["Poses"]) -> "Poses":
        return Poses(np.concatenate([p.rot for p in parts]), np.concatenate([p.pos for p in parts]))

    def matrices(self) -> np.ndarray:
        """Rotation matrices, (N, F, 3, 3)."""
        return quat_to_matrix(self.rot)

    def corners(self, pattern: CreasePattern) -> np.ndarray:
        """World positions of every corner, (N, C, 3)."""
        return corner_positions(pattern, self.rot, self.pos)

    def normals(self) -> np.ndarray:
        """Each face's top-side normal (its local +z) in world space, (N, F, 3)."""
        return self.matrices()[..., :, 2]

    def transformed(self, rotation: Rotation, translation=(0.0, 0.0, 0.0)) -> "Poses":
        """The whole fold moved rigidly: world' = rotation * world + translation."""
        q = rotation.as_quat()
        rot = quat_multiply(np.broadcast_to(q, self.rot.shape), self.rot)
        pos = rotation.apply(self.pos.reshape(-1, 3)).reshape(self.pos.shape) + np.asarray(translation)
        return Poses(rot, pos)


def checked_corners(pattern: CreasePattern, corners, name: str) -> np.ndarray:
    """Corner positions as a finite (N, C, 3) float array, or a ValueError naming what is wrong."""
    a = np.asarray(corners, dtype=float)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1:] != (pattern.n_corners, 3) or len(a) == 0:
        raise ValueError(f"{name}: expected corner positions of shape (frames, {pattern.n_corners}, 3) "
                         f"for this pattern's {pattern.n_corners} corners, got {a.shape}")
    bad = ~np.isfinite(a).all(axis=(1, 2))
    if bad.any():
        frames = np.flatnonzero(bad)
        listed = ", ".join(map(str, frames[:5])) + (", ..." if len(frames) > 5 else "")
        raise ValueError(f"{name}: frame {listed} has NaN or infinite corner positions (every position must be finite)")
    return a


def corner_positions(pattern: CreasePattern, rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    f = pattern.face_of_corner
    return pos[:, f] + quat_rotate(rot[:, f], pattern.corner_local)


# ------------------------------------------------------------------ quaternions (scalar-last)
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of broadcastable quaternion arrays."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of broadcastable (..., 3) arrays: np.cross's axis handling costs more than the sum
    on the small arrays of a frame-by-frame loop."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v by unit quaternions q (broadcast): v + 2w(u x v) + 2u x (u x v)."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Quaternions of rotation matrices of any leading shape (scipy's robust conversion)."""
    shape = m.shape[:-2]
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(*shape, 4)


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (axis * angle), stable at small angles."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0 (Taylor form below 1e-4 avoids 0/0).
    small = angle < 1e-4
    scale = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([v * scale, np.cos(half)], axis=-1)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def orthonormality_error(rot: np.ndarray) -> float:
    """Largest |R^T R - I| entry over all poses: 0 for exactly rigid faces."""
    m = quat_to_matrix(rot)
    err = np.einsum("...ji,...jk->...ik", m, m) - np.eye(3)
    return float(np.abs(err).max()) if err.size else 0.0
