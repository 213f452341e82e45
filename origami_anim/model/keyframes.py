"""Keyframe specifications -> resolved keys: a pose of every face and a fold angle of every crease.

A key lists only what changes: faces it does not list keep their pose from the previous key,
creases its `fold_angles` do not list keep their previous angle (0 at the first key). Fold angles
become poses by forward kinematics from the key's root face, which stays where the previous key
had it. A key given by face poses gets its fold angles measured, a flat fold (+-180) taking its
side from the previous key, else from the crease's assignment, so the side never comes from
rounding.

A driven key (`solve: rest`, or `fold: amount`) holds the creases it lists and solves the others
so the key closes, continuing from the previous key (model/closure.py); `Key.held` says which
creases were listed, `Key.gap` how well each key closes, and `resolved_scene` writes every key in
full, so what the solver chose can be seen and frozen.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from origami_anim.errors import BadInput
from origami_anim.model import kinematics
from origami_anim.model.closure import ClosureError, close_key
from origami_anim.model.pattern import crease_name
from origami_anim.model.poses import Poses, quat_normalize
from origami_anim.model.scene import KeyframeSpec, Scene


@dataclass(frozen=True, eq=False)
class Key:
    poses: Poses  # one frame
    angles: np.ndarray  # (K,) radians
    root: int
    spec: KeyframeSpec
    held: np.ndarray | None = None  # (K,) the creases the key lists
    gap: float = float("nan")  # the largest distance between copies of a vertex: 0 (to rounding) if it closes
    crease_names: tuple[str, ...] = ()

    @property
    def degrees(self) -> dict[str, float]:
        """Every crease's resolved angle, in degrees, by crease name."""
        return dict(zip(self.crease_names, np.degrees(self.angles).tolist()))


class KeyClosureError(BadInput):
    """A driven key that does not close: which key, and the closure's own error."""

    def __init__(self, index: int, spec: KeyframeSpec, error: ClosureError):
        label = f"keyframes[{index}]" + (f" ({spec.name})" if spec.name else "")
        super().__init__(f"{label}: {error}")
        self.index, self.spec, self.error = index, spec, error


def resolve_keyframes(scene: Scene) -> list[Key]:
    """Every key resolved: poses, every crease's angle (radians; `Key.degrees` by name), its gap.

    Raises KeyClosureError (exit 2) for a driven key that no closed key satisfies."""
    cached = scene.__dict__.get("_resolved_keys")
    if cached is not None:
        return list(cached)
    pattern = scene.pattern
    poses = Poses.flat(pattern)
    angles = np.zeros(pattern.n_creases)
    keys = []
    for index, spec in enumerate(scene.keyframes):
        try:
            poses, angles = _resolve_one(scene, spec, poses, angles)
        except ClosureError as e:
            raise KeyClosureError(index, spec, e) from None
        keys.append(Key(poses, angles, spec.root, spec, _listed(pattern, spec), _gap(pattern, poses),
                        tuple(pattern.crease_names)))
    if any(spec.driven for spec in scene.keyframes):  # solved once per scene (validation, then the run)
        object.__setattr__(scene, "_resolved_keys", tuple(keys))
    return keys


def resolved_scene(scene: Scene) -> Scene:
    """The scene with every key written in full: each crease's resolved angle (degrees), nothing
    left to solve. It resolves to the same keys, so a scene writer can freeze what was chosen."""
    keys = resolve_keyframes(scene)
    specs = tuple(k.spec if k.spec.flat else
                  replace(k.spec, fold_angles=k.degrees, solve="none", fold=None, fold_except={}, fold_targets=None)
                  for k in keys)
    return replace(scene, keyframes=specs)


def keys_table(keys: list[Key]) -> str:
    """Every crease's resolved angle (degrees) per key, one row a crease, `*` where the key lists
    it, and each key's gap in the last row."""
    head = ["crease"] + [k.spec.name or f"key {n}" for n, k in enumerate(keys)]
    rows = [[name] + [_degrees_text(k.angles[c]) + ("*" if k.held is not None and k.held[c] else "")
                      for k in keys] for c, name in enumerate(keys[0].crease_names)]
    rows.append(["gap"] + [f"{k.gap:.2g}" for k in keys])
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    return "\n".join("  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(r, widths))).rstrip()
                     for r in [head] + rows)


def _degrees_text(radians: float) -> str:
    return np.format_float_positional(round(float(np.degrees(radians)), 9) + 0.0, trim="-")


def _listed(pattern, spec: KeyframeSpec) -> np.ndarray:
    held = np.zeros(pattern.n_creases, bool)
    held[[pattern.crease_index[canonical_crease(n)] for n in spec.fold_angles]] = True
    return held


def _gap(pattern, poses: Poses) -> float:
    corners = poses.corners(pattern)
    i, j = pattern.copy_pairs.T
    return float(np.linalg.norm(corners[:, i] - corners[:, j], axis=-1).max(initial=0.0))


def _resolve_one(scene: Scene, spec: KeyframeSpec, poses: Poses, angles: np.ndarray):
    pattern = scene.pattern
    if spec.flat:
        return Poses.flat(pattern), np.zeros(pattern.n_creases)
    given = np.full(pattern.n_creases, np.nan)
    for name, degrees in spec.fold_angles.items():
        given[pattern.crease_index[canonical_crease(name)]] = np.radians(degrees)
    new_angles = _closed(pattern, spec, angles, given) if spec.driven else np.where(np.isnan(given), angles, given)
    if spec.fold_angles or spec.driven:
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


def _closed(pattern, spec: KeyframeSpec, previous: np.ndarray, given: np.ndarray) -> np.ndarray:
    """A driven key's angles: the listed ones held, the rest solved so the key closes.

    Under a fold percentage the creases it names as exceptions are held at their fraction of the
    target too (they are what the author decided), and the others start at `fold` of theirs."""
    held = ~np.isnan(given)
    goal = np.where(held, given, previous)
    guided = np.zeros(pattern.n_creases, bool)
    if spec.fold is not None:
        targets = fold_targets(pattern, spec)
        guided = ~np.isnan(targets) & ~held
        goal = np.where(guided, spec.fold * targets, goal)
        for name, amount in spec.fold_except.items():
            c = pattern.crease_index[canonical_crease(name)]
            if held[c]:
                continue
            if np.isnan(targets[c]) and amount != 0:
                raise ClosureError(f"crease {pattern.crease_names[c]} has no target angle (no M/V assignment, no "
                                   "edges_foldAngle), so a fraction of it means nothing: give it in fold_angles",
                                   np.nan, pattern.crease_names[c])
            goal[c] = 0.0 if amount == 0 else amount * targets[c]
            held[c], guided[c] = True, False
    return close_key(pattern, previous, goal, held, guided, root=spec.root).angles


def fold_targets(pattern, spec: KeyframeSpec) -> np.ndarray:
    """Each crease's full fold (K,) radians for a fold percentage: the spec's targets (a FOLD file's
    edges_foldAngle) where given, else the assignment's (M -180, V +180); NaN for creases with neither."""
    signs = kinematics.assignment_signs(pattern)
    targets = np.where(signs != 0, signs * np.pi, np.nan)
    for name, degrees in (spec.fold_targets or {}).items():
        targets[pattern.crease_index[canonical_crease(name)]] = np.radians(degrees)
    return targets


def canonical_crease(name: str) -> str:
    i, j = (int(v) for v in str(name).split("-"))
    return crease_name(i, j)
