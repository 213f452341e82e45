"""Keys -> raw frames: every in-between pose, each segment by its own method.

Methods (per segment, owned by the key that starts it):
- `linear`: the paper's: centroid positions and quaternion components interpolated linearly,
  then renormalised (the rotation path of slerp at uneven speed).
- `nlerp`: the same interpolation under the name graphics people use for it.
- `slerp`: centroids linearly, rotations at constant angular speed.
- `fold-angles`: crease angles interpolated linearly and faces placed by forward kinematics from
  the target key's root (whose own pose is slerped), so tree creases stay closed.
Timing is separate from shape: a key's `hold` repeats its pose for that many seconds, and a
segment's `easing` (linear, ease-in, ease-out, ease-in-out) only moves its in-betweens' parameters
along the same path (`frame_schedule`). For every method the key poses are reproduced exactly at
their frames: the fold-angles path
carries the keys' departure from forward kinematics (zero for consistent keys), blended across
the segment.

A face turned by 180 degrees between keys (every flat fold) has two equally short ways round.
The sign rule "negate q1 if q0 . q1 < 0" then decides by rounding (q0 . q1 ~ 1e-16). Here the way
comes from the fold itself: each face takes the way whose midpoint is nearer the fold-angle path's
midpoint, which follows the fold's direction (its angles' signs) and also allows turns past 180.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_anim.model import kinematics
from origami_anim.model.keyframes import Key
from origami_anim.model.poses import Poses, quat_conjugate, quat_from_rotvec, quat_multiply, quat_normalize
from origami_anim.model.rotations import rotvec_of
from origami_anim.model.scene import Scene

PIECE_FRAMES = 8
"""In-betweens interpolated at once: every in-between depends on its own parameter alone, so a
segment is made this many frames at a time into the whole sequence's arrays (the temporaries of
the rotations' arithmetic are a piece's, not a segment's)."""


def interpolate(scene: Scene, keys: list[Key]) -> Poses:
    """All frames: each key (and its held copies), then its segment's in-betweens, ..., the last key."""
    methods, easings = scene.segment_interpolation(), scene.segment_easing()
    counts, holds = scene.segment_inbetweens(), scene.key_holds()
    n_frames = sum(h + 1 for h in holds[:len(keys)]) + sum(counts[:len(keys) - 1])
    out = Poses(np.empty((n_frames,) + keys[0].poses.rot.shape[1:]), np.empty((n_frames,) + keys[0].poses.pos.shape[1:]))
    at = 0
    for k, key in enumerate(keys):
        out.rot[at:at + holds[k] + 1], out.pos[at:at + holds[k] + 1] = key.poses.rot, key.poses.pos
        at += holds[k] + 1
        if k + 1 < len(keys) and counts[k]:
            t = segment_times(counts[k], easings[k])
            for start in range(0, len(t), PIECE_FRAMES):
                piece = interpolate_segment(scene, key, keys[k + 1], t[start:start + PIECE_FRAMES], methods[k])
                out.rot[at:at + piece.n_frames], out.pos[at:at + piece.n_frames] = piece.rot, piece.pos
                at += piece.n_frames
    return out


# Timing curves of a segment's in-betweens: the parameter (0 at the key, 1 at the next) a frame
# is drawn at, as a function of its even share of the segment. They move frames along the same
# path, never off it. ease-in/-out are quadratic, ease-in-out is smoothstep (zero speed at both
# keys, C1), the shapes of Blender's and manim's defaults without their handles.
EASING = {
    "linear": lambda u: u,
    "ease-in": lambda u: u * u,
    "ease-out": lambda u: u * (2.0 - u),
    "ease-in-out": lambda u: u * u * (3.0 - 2.0 * u),
}


def segment_times(n_inbetweens: int, easing: str = "linear") -> np.ndarray:
    """Parameters of the in-betweens of one segment, strictly between 0 (its key) and 1, increasing."""
    if easing not in EASING:
        raise ValueError(f"easing: unknown curve {easing!r} (allowed: {', '.join(EASING)})")
    return EASING[easing](np.arange(1, n_inbetweens + 1) / (n_inbetweens + 1))


@dataclass(frozen=True)
class FrameSchedule:
    """Where every frame sits: the key its segment starts at and the parameter along it.

    `t` is 0 on a key's own frame and on its held copies, in (0, 1) on in-betweens; the last key's
    frames have segment K - 1. `key_frames` is the first frame showing each key.
    """

    segment: np.ndarray  # (N,) int
    t: np.ndarray  # (N,) float
    key_frames: np.ndarray  # (K,) int

    @property
    def at_key(self) -> np.ndarray:
        """(N,) bool: the frame shows a key exactly (its first frame or a held copy)."""
        return self.t == 0.0


def frame_schedule(scene: Scene) -> FrameSchedule:
    counts, holds, easings = scene.segment_inbetweens(), scene.key_holds(), scene.segment_easing()
    segment, t, starts = [], [], []
    for k in range(len(scene.keyframes)):
        starts.append(sum(len(s) for s in segment))
        inbetweens = segment_times(counts[k], easings[k]) if k < len(counts) else np.zeros(0)
        t.append(np.concatenate([np.zeros(holds[k] + 1), inbetweens]))
        segment.append(np.full(len(t[-1]), k, dtype=np.int64))
    return FrameSchedule(np.concatenate(segment), np.concatenate(t), np.array(starts, dtype=np.int64))


def key_names(scene: Scene) -> list[str]:
    """Each key's name, or `key N` (from 1) where it has none."""
    return [k.name or f"key {i + 1}" for i, k in enumerate(scene.keyframes)]


def frame_captions(scene: Scene) -> list[str]:
    """What each frame shows: a key's name on the key and its held copies, `A to B` in between (the bundled font has no arrow)."""
    names = key_names(scene)
    schedule = frame_schedule(scene)
    per_segment = [f"{a} to {b}" for a, b in zip(names[:-1], names[1:])] + [names[-1]]
    return [names[k] if at else per_segment[k] for k, at in zip(schedule.segment.tolist(), schedule.at_key.tolist())]


@dataclass(frozen=True, eq=False)
class Schedule:
    """What the correction needs to know of the frames' timing, as interpolation laid them out."""

    key_frames: np.ndarray  # (K,) frame index of every key (the first of its held frames)
    carry_weights: np.ndarray  # (N,) share of the previous frame's correction each frame keeps (0 at keys)
    root: int  # the face the keys hold still most often
    first_angles: np.ndarray  # (creases,) fold angles of the first key, radians: where crease sides start

    @property
    def n_frames(self) -> int:
        return len(self.carry_weights)


def schedule(scene: Scene, keys: list[Key]) -> Schedule:
    roots = [k.root for k in scene.keyframes]
    root = max(set(roots), key=roots.count)
    frames = frame_schedule(scene)
    return Schedule(frames.key_frames, carry_weights(frames), root, keys[0].angles)


def carry_weights(frames: FrameSchedule) -> np.ndarray:
    """Share of the previous frame's correction each frame keeps: 0 at keys (and held copies),
    shrinking toward the next key as (1 - t) / (1 - t_previous), so a correction made at a key
    is carried as (1 - t) and reaches 0 at the next key whatever the easing (evenly timed: frame
    j of a segment of n in-betweens keeps (n + 1 - j) / (n + 2 - j))."""
    previous = np.concatenate([[0.0], frames.t[:-1]])
    return np.where(frames.at_key, 0.0, (1.0 - frames.t) / (1.0 - previous))


def key_frame_indices(scene: Scene) -> np.ndarray:
    """Frame index of every key in the interpolated sequence (the first of its held frames)."""
    return frame_schedule(scene).key_frames


def interpolate_segment(scene: Scene, a: Key, b: Key, t: np.ndarray, method: str) -> Poses:
    along_folds = fold_angle_path(scene, a, b, t)
    if method == "fold-angles":
        return along_folds
    q1 = orient_like(a.poses.rot[0], b.poses.rot[0], fold_angle_path(scene, a, b, np.array([0.5])).rot[0])
    pos = lerp(a.poses.pos[0], b.poses.pos[0], t)
    if method == "slerp":
        rot = slerp(a.poses.rot[0], q1, t)
    elif method in ("linear", "nlerp"):
        rot = quat_normalize(lerp(a.poses.rot[0], q1, t))
    else:
        raise ValueError(f"interpolation: unknown method {method!r} (allowed: linear, nlerp, slerp, fold-angles)")
    return Poses(rot, pos)


def fold_angle_path(scene: Scene, a: Key, b: Key, t: np.ndarray) -> Poses:
    pattern = scene.pattern
    root = b.root
    root_rot = slerp(a.poses.rot[0, root][None], shortest_like(a.poses.rot[0, root][None], b.poses.rot[0, root][None]), t)[:, 0]
    root_pos = lerp(a.poses.pos[0, root], b.poses.pos[0, root], t)
    angles = lerp(a.angles, b.angles, t)
    path = kinematics.forward(pattern, angles, root, root_rot, root_pos)
    # Blend each key's departure from forward kinematics (0 where the key is consistent).
    off_a = departure(a.poses, kinematics.forward(pattern, a.angles[None], root, a.poses.rot[:, root], a.poses.pos[:, root]))
    off_b = departure(b.poses, kinematics.forward(pattern, b.angles[None], root, b.poses.rot[:, root], b.poses.pos[:, root]))
    d_rot = slerp(off_a[0], shortest_like(off_a[0], off_b[0]), t)
    d_pos = lerp(off_a[1], off_b[1], t)
    return Poses(quat_multiply(d_rot, path.rot), path.pos + d_pos)


def departure(key: Poses, fk: Poses) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, offset) taking the forward-kinematics pose of each face to the key's pose."""
    return quat_multiply(key.rot[0], quat_conjugate(fk.rot[0])), key.pos[0] - fk.pos[0]


# ---------------------------------------------------------------- whole-array helpers
def lerp(x0: np.ndarray, x1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(..., D) endpoints, (T,) parameters -> (T, ..., D)."""
    t = t.reshape((-1,) + (1,) * x0.ndim)
    return x0 + t * (x1 - x0)


def relative_rotvec(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Rotation vector of conj(q0) * q1, keeping q1's sign: a negative w means the long way round."""
    return rotvec_of(quat_multiply(quat_conjugate(q0), q1))


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Constant-speed path from q0 to q1 (the way q1's sign gives), (T, ..., 4)."""
    rv = relative_rotvec(q0, q1)
    return quat_multiply(q0, quat_from_rotvec(lerp(np.zeros_like(rv), rv, t)))


def shortest_like(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """q1 with the sign of the short way from q0 (ties keep q1 as it is: deterministic)."""
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    return np.where(dot < 0, -q1, q1)


ORIENT_TIE = 1e-9
"""Two ways round whose midpoints are this close in nearness to the guide's are a tie."""


def orient_like(q0: np.ndarray, q1: np.ndarray, guide_mid: np.ndarray) -> np.ndarray:
    """q1 or -q1, whichever makes the path from q0 pass nearer the guide's midpoint rotation.

    A tie (both ways pass the guide alike) takes the short way. It happens when q1 is the same
    rotation as q0 up to sign, e.g. identical keys written as q and -q, or a crease taken from
    +180 to -180 (a full turn, which no path between two poses can show): keeping q1 = -q0 would
    make nlerp pass through the zero quaternion (NaN at the midpoint, a flash flat beside it).
    """
    mid_plus = slerp(q0, q1, np.array([0.5]))[0]
    mid_minus = slerp(q0, -q1, np.array([0.5]))[0]
    near_plus = np.abs(np.sum(mid_plus * guide_mid, axis=-1))
    near_minus = np.abs(np.sum(mid_minus * guide_mid, axis=-1))
    tie = np.abs(near_minus - near_plus) <= ORIENT_TIE
    return np.where(tie[..., None], shortest_like(q0, q1), np.where((near_minus > near_plus)[..., None], -q1, q1))


def key_face_orders(scene: Scene) -> dict:
    """Frame -> the stated face orders (M, 3) of the key it shows, for every key that states them
    (`KeyframeSpec.face_orders`): its own frame and its held copies."""
    frames = frame_schedule(scene)
    starts = set(frames.key_frames.tolist())
    out = {}
    for k, key in enumerate(scene.keyframes):
        if not key.face_orders:
            continue
        j = int(frames.key_frames[k])
        orders = np.asarray(key.face_orders, dtype=np.int64).reshape(-1, 3)
        while j < len(frames.t) and frames.at_key[j] and (j == frames.key_frames[k] or j not in starts):
            out[j] = orders
            j += 1
    return out
