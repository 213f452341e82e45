"""Rotation math, each piece written once: unit quaternions scalar-last [x, y, z, w] (scipy, glTF).

Two forms, only where both are needed, side by side:
- whole-array numpy functions (`quat_*`, `rotvec_of`, `cross`) on stacks of any leading shape,
  for the vectorised code (interpolation, poses, the dynamic solvers);
- scalar functions (`*_one`) for the compiled loops (forward kinematics, the projection solver),
  which take them through `compiled(fn)` (numba's njit of the same function).
tests/test_rotations.py runs both forms on the same random stacks and holds them to each other and
to `scipy.spatial.transform.Rotation`. Anything that is not hot goes through scipy itself.

Importing this module loads neither numba nor scipy: the scalar forms are plain Python until a
compiled loop asks for them. numba's cache (`cache=True`) keys a compiled loop on its own file
only: after editing a scalar form here, clear the callers' caches (`find origami_anim -name
'*.nb[ic]' -delete`) or they keep the old code.
"""
from __future__ import annotations

import functools

import numpy as np

SMALL_ROTATION = 1e-4
"""Below this angle (radians) `quat_from_rotvec` takes sin(angle / 2) / angle from its Taylor form."""

SMALL_SINE = 1e-12
"""Below this |sin(angle / 2)| `rotvec_of` takes angle / sin(angle / 2) as its limit 2 / w."""


@functools.cache
def compiled(fn):
    """The numba-compiled form of a scalar function of this module (one per function)."""
    from numba import njit

    return njit(cache=True, inline="always")(fn)  # inlined: no call in the inner loops


# ------------------------------------------------------------------ Hamilton product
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


def multiply_one(a, b):
    """The Hamilton product a * b of two quaternions (4,)."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# ------------------------------------------------------------------ rotating vectors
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


def rotate_one(q, v):
    """v (3,) turned by the unit quaternion q (4,), as `quat_rotate`."""
    ux, uy, uz, w = q[0], q[1], q[2], q[3]
    tx = 2.0 * (uy * v[2] - uz * v[1])
    ty = 2.0 * (uz * v[0] - ux * v[2])
    tz = 2.0 * (ux * v[1] - uy * v[0])
    return np.array([v[0] + w * tx + (uy * tz - uz * ty),
                     v[1] + w * ty + (uz * tx - ux * tz),
                     v[2] + w * tz + (ux * ty - uy * tx)])


# ------------------------------------------------------------------ matrices
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def first_columns_one(x, y, z, w):
    """The first two columns of the rotation matrix of the unit quaternion (x, y, z, w), as
    `quat_to_matrix` (a planar face's corners need no third): (r00, r10, r20, r01, r11, r21).
    Scalars in and out, so a compiled loop makes no array views for it."""
    return (1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w),
            2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Quaternions of rotation matrices of any leading shape (scipy's robust conversion)."""
    from scipy.spatial.transform import Rotation

    shape = m.shape[:-2]
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(*shape, 4)


def quat_from_first_columns_one(r00, r10, r20, r01, r11, r21):
    """The unit quaternion (x, y, z, w) of the rotation whose first two columns are (r00, r10, r20)
    and (r01, r11, r21), as scipy's `from_matrix` computes it (Shepperd: from the largest of w^2,
    x^2, y^2, z^2), the sign included; `matrix_to_quat` is its whole-array form."""
    r02, r12, r22 = r10 * r21 - r20 * r11, r20 * r01 - r00 * r21, r00 * r11 - r10 * r01
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        x, y, z, w = r21 - r12, r02 - r20, r10 - r01, 1 + trace
    elif r00 >= r11 and r00 >= r22:
        x, y, z, w = 1 + r00 - r11 - r22, r01 + r10, r02 + r20, r21 - r12
    elif r11 >= r22:
        x, y, z, w = r01 + r10, 1 - r00 + r11 - r22, r12 + r21, r02 - r20
    else:
        x, y, z, w = r02 + r20, r12 + r21, 1 - r00 - r11 + r22, r10 - r01
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


# ------------------------------------------------------------------ rotation vectors
def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (axis * angle), stable at small angles."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0 (the Taylor form below SMALL_ROTATION avoids 0/0).
    small = angle < SMALL_ROTATION
    scale = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([v * scale, np.cos(half)], axis=-1)


def axis_angle_one(axis, angle):
    """The unit quaternion (4,) of a turn by `angle` about the unit vector `axis` (3,), as
    `quat_from_rotvec(angle * axis)`."""
    s, c = np.sin(0.5 * angle), np.cos(0.5 * angle)
    return np.array([axis[0] * s, axis[1] * s, axis[2] * s, c])


def rotvec_of(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis * angle) of quaternions, keeping their sign: a negative w is the
    long way round (angle in [0, 2 pi]); scipy's `as_rotvec` takes the short way instead."""
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > SMALL_SINE, angle / s, 2.0 / np.where(w == 0, 1.0, w))
    return v * scale[..., None]


def power_one(x, y, z, w, t):
    """q^t of the unit quaternion q = (x, y, z, w): the turn by t times its rotation vector, its sign
    kept: `quat_from_rotvec(t * rotvec_of(q))` (a slerp from identity to q) operation for
    operation, so the two agree to the last bit. Scalars in and out."""
    s = np.sqrt(x * x + y * y + z * z)
    angle = 2.0 * np.arctan2(s, w)
    scale = angle / s if s > SMALL_SINE else 2.0 / (1.0 if w == 0 else w)
    ux, uy, uz = t * (x * scale), t * (y * scale), t * (z * scale)
    turn = np.sqrt(ux * ux + uy * uy + uz * uz)
    half = 0.5 * turn
    k = 0.5 - turn * turn / 48.0 if turn < SMALL_ROTATION else np.sin(half) / turn
    return ux * k, uy * k, uz * k, np.cos(half)


def orthonormality_error(rot: np.ndarray) -> float:
    """Largest |R^T R - I| entry over all rotations: 0 for exactly rigid faces."""
    m = quat_to_matrix(rot)
    err = np.einsum("...ji,...jk->...ik", m, m) - np.eye(3)
    return float(np.abs(err).max()) if err.size else 0.0
