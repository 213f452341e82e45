"""Poses: the state. Per face a rotation and the world position of its centroid, per frame.

`rot` is (N, F, 4) unit quaternions, scalar-last [x, y, z, w] as in scipy and glTF; `pos` is
(N, F, 3). A face's corner c is at `pos[f] + R(rot[f]) @ corner_local[c]` in world space.
The quaternion math lives in `rotations` (re-exported here, where the package has always
imported it from).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.rotations import (  # noqa: F401 (re-exported)
    cross,
    matrix_to_quat,
    orthonormality_error,
    quat_conjugate,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
)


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
    _refuse_frames(~np.isfinite(a).all(axis=(1, 2)), name, "corner positions (every position must be finite)")
    return a


def checked_poses(pattern: CreasePattern, poses: Poses, name: str) -> Poses:
    """`poses` if they are this pattern's faces' and finite, or a ValueError naming what is wrong."""
    if poses.n_faces != pattern.n_faces or poses.n_frames == 0:
        raise ValueError(f"{name}: expected poses of (frames, {pattern.n_faces}) faces for this pattern, got "
                         f"{poses.rot.shape[:2]}")
    finite = np.isfinite(poses.rot).all(axis=(1, 2)) & np.isfinite(poses.pos).all(axis=(1, 2))
    _refuse_frames(~finite, name, "poses (every pose must be finite)")
    return poses


def _refuse_frames(bad: np.ndarray, name: str, what: str) -> None:
    """A ValueError listing the first frames flagged in `bad` as having NaN or infinite `what`."""
    if bad.any():
        frames = np.flatnonzero(bad)
        listed = ", ".join(map(str, frames[:5])) + (", ..." if len(frames) > 5 else "")
        raise ValueError(f"{name}: frame {listed} has NaN or infinite {what}")


def corner_positions(pattern: CreasePattern, rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    f = pattern.face_of_corner
    return pos[:, f] + quat_rotate(rot[:, f], pattern.corner_local)
