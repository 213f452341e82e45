"""A Scene written back as a scene file (YAML, format version 1) that loads to an equal scene.

The pattern is always written inline (vertices, faces, assignments by crease name), so a scene
imported from FOLD or SVG, or built in Python, becomes one self-contained file. Floats are written
with Python's shortest round-tripping repr, so numbers come back bit for bit.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from origami_anim.io.atomic import write_text
from origami_anim.model.pattern import crease_name
from origami_anim.model.scene import Correction, Effect, KeyframeSpec, Scene

FORMAT_VERSION = 1
_ITERATION_FIELDS = ("iterations", "until_gap", "max_iterations")


def save_scene(scene: Scene, path) -> Path:
    """Write `scene` to `path` as YAML; the file is replaced whole or not at all."""
    return write_text(path, scene_yaml(scene))


def scene_yaml(scene: Scene) -> str:
    header = f"# {scene.name}: written by origami-anim (pattern inline, {scene.pattern.n_faces} faces)\n"
    return header + yaml.dump(scene_data(scene), Dumper=_Dumper, sort_keys=False, default_flow_style=None, width=100)


def scene_data(scene: Scene) -> dict:
    return {
        "origami-anim": FORMAT_VERSION,
        "name": scene.name,
        "pattern": _pattern(scene.pattern),
        "animation": {"inbetweens": scene.animation.inbetweens, "fps": scene.animation.fps,
                      "interpolation": scene.animation.interpolation, "easing": scene.animation.easing,
                      "hold": float(scene.animation.hold)},
        "correction": _correction(scene.correction),
        "effects": [_effect(e) for e in scene.effects],
        "keyframes": [_keyframe(k) for k in scene.keyframes],
    }


def _pattern(pattern) -> dict:
    return {
        "vertices": [[float(x), float(y)] for x, y in pattern.vertices],
        "faces": [list(f) for f in pattern.faces],
        "assignments": {crease_name(*k): v for k, v in sorted(pattern.assignments.items())},
    }


def _correction(c: Correction) -> dict:
    """The flat settings a scene file's `correction:` holds (`Correction.as_dict`), iterations in file form."""
    out = {k: v for k, v in c.as_dict().items() if k not in _ITERATION_FIELDS and v is not None}
    if c.until_gap is not None:
        out["iterations"] = {"until": c.until_gap, "max": c.max_iterations}
    else:
        out["iterations"] = c.iterations
    return out


def _effect(effect: Effect) -> dict:
    """{kind: parameters as the scene file gives them}; derived values (gravity's vector) are left out."""
    params = {k: _plain(v) for k, v in effect.params.items() if k != "vector"}
    return {effect.kind: params}


def _keyframe(k: KeyframeSpec) -> dict:
    out: dict = {}
    if k.name:
        out["name"] = k.name
    if k.flat:
        out["pose"] = "flat"
    if k.fold_angles:
        out["fold_angles"] = {name: float(v) for name, v in k.fold_angles.items()}
    if k.root:
        out["root"] = k.root
    if k.interpolation is not None:
        out["interpolation"] = k.interpolation
    if k.inbetweens is not None:
        out["inbetweens"] = k.inbetweens
    if k.easing is not None:
        out["easing"] = k.easing
    if k.hold is not None:
        out["hold"] = float(k.hold)
    if k.faces:
        out["faces"] = {int(f): {"position": [float(x) for x in p.position],
                                 "quaternion": [float(x) for x in p.quaternion]} for f, p in k.faces.items()}
    if k.face_orders:
        out["face_orders"] = [[int(x) for x in t] for t in k.face_orders]
    out.update(_driven(k))
    return out


def _driven(k: KeyframeSpec) -> dict:
    """A driven key's `solve` and `fold` (targets written out: the pattern is written inline)."""
    if k.fold is None:
        return {"solve": k.solve} if k.solve != "none" else {}
    if not k.fold_except and k.fold_targets is None:
        return {"fold": float(k.fold)}
    fold: dict = {"amount": float(k.fold)}
    if k.fold_except:
        fold["except"] = {name: float(v) for name, v in k.fold_except.items()}
    if k.fold_targets is not None:
        fold["targets"] = {name: float(v) for name, v in k.fold_targets.items()}
    return {"fold": fold}


def _plain(value):
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if hasattr(value, "item"):  # a numpy scalar
        return value.item()
    return value


class _Dumper(yaml.SafeDumper):
    """Floats in Python's shortest repr (YAML 1.2 reads `1e-05` as a float, as the loader does)."""


def _represent_float(dumper, value: float):
    if value != value:
        text = ".nan"
    elif value in (float("inf"), float("-inf")):
        text = ".inf" if value > 0 else "-.inf"
    else:
        text = repr(value)
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


_Dumper.add_representer(float, _represent_float)
