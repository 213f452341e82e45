"""Keyframe specifications -> resolved keys: a pose of every face and a fold angle of every crease.

A key lists only what changes: faces it does not list keep their pose from the previous key,
creases its `fold_angles` do not list keep their previous angle (0 at the first key). Fold angles
become poses by forward kinematics from the key's root face, which stays where the previous key
had it. A key given by face poses gets its fold angles measured, a flat fold (+-180) taking its
side from the previous key, else from the crease's assignment, so the side never comes from
rounding.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_anim.model import kinematics
from origami_anim.model.pattern import crease_name
from origami_anim.model.poses import Poses, quat_normalize
from origami_anim.model.scene import KeyframeSpec, Scene


@dataclass(frozen=True, eq=False)
class Key:
    poses: Poses  # one frame
    angles: np.ndarray  # (K,) radians
    root: int
    spec: KeyframeSpec


def resolve_keyframes(scene: Scene) -> list[Key]:
    pattern = scene.pattern
    poses = Poses.flat(pattern)
    angles = np.zeros(pattern.n_creases)
    keys = []
    for spec in scene.keyframes:
        poses, angles = _resolve_one(scene, spec, poses, angles)
        keys.append(Key(poses, angles, spec.root, spec))
    return keys


def _resolve_one(scene: Scene, spec: KeyframeSpec, poses: Poses, angles: np.ndarray):
    pattern = scene.pattern
    if spec.flat:
        return Poses.flat(pattern), np.zeros(pattern.n_creases)
    given = np.full(pattern.n_creases, np.nan)
    for name, degrees in spec.fold_angles.items():
        given[pattern.crease_index[canonical_crease(name)]] = np.radians(degrees)
    new_angles = np.where(np.isnan(given), angles, given)
    if spec.fold_angles:
        poses = kinematics.forward(pattern, new_angles[None], spec.root, poses.rot[:, spec.root], poses.pos[:, spec.root])
    if not spec.faces:
        return poses, new_angles
    rot, pos = poses.rot.copy(), poses.pos.copy()
    for face, pose in spec.faces.items():
        rot[0, face] = quat_normalize(np.asarray(pose.quaternion, dtype=float))
        pos[0, face] = pose.position
    poses = Poses(rot, pos)
    hint = np.where(np.sign(new_angles) != 0, np.sign(new_angles), kinematics.assignment_signs(pattern))
    measured = kinematics.fold_angles(pattern, poses, hint)[0]
    # Creases the key names keep the angle it gives; the rest are what the face poses make.
    return poses, np.where(np.isnan(given), measured, given)


def canonical_crease(name: str) -> str:
    i, j = (int(v) for v in str(name).split("-"))
    return crease_name(i, j)
