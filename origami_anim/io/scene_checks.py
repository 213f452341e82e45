"""What the scene-file loader checks, for a Scene built in Python: `validate(scene)`.

A scene read from a file has been checked line by line already; one built in code (or changed with
`dataclasses.replace`) gets the same checks here: the sheet's geometry (`pattern_problems`),
assignments on edges that are not sides of faces, every key's crease names, face indices, root
faces and rotations, and what the solver and effects refuse (`Scene.problems`). One `SceneError` lists every problem, each named by its field, e.g.
`<scene my valley>: keyframes[1].fold_angles[1-3]: 1-3 is not a crease: ...`.
"""
from __future__ import annotations

import math

from origami_anim.errors import Problem, SceneError
from origami_anim.io.pattern_checks import pattern_problems
from origami_anim.model.pattern import face_sides
from origami_anim.model.scene import Scene

QUATERNION_TOLERANCE = 1e-3


def validate(scene: Scene) -> Scene:
    """Return the scene if it is sound; raise SceneError listing every problem otherwise."""
    problems = scene_problems(scene)
    if problems:
        raise SceneError(problems)
    return scene


def scene_problems(scene: Scene) -> list[Problem]:
    from origami_anim.io.scene_file import _not_a_crease, _parse_crease

    where = str(scene.source) if scene.source is not None else f"<scene {scene.name}>"
    problem = lambda field, message: Problem(where, None, None, field, message)  # noqa: E731
    pattern = scene.pattern
    problems = [problem(f"pattern.{f}", m) for f, m in pattern_problems(pattern)]
    sides = face_sides(pattern.faces)
    problems += [problem(f"pattern.assignments[{i}-{j}]", f"{i}-{j} is not a side of any face, so it cannot be "
                         "assigned") for (i, j) in pattern.assignments if (i, j) not in sides]
    problems += [problem(p.field, p.message) for p in scene.problems()]  # what the solver and effects refuse
    if len(scene.keyframes) < 2:
        problems.append(problem("keyframes", f"a scene needs at least 2 keyframes, got {len(scene.keyframes)}"))
    n_faces = pattern.n_faces
    for k, key in enumerate(scene.keyframes):
        at = f"keyframes[{k}]"
        for name in key.fold_angles:
            parsed = _parse_crease(name)
            if parsed is None:
                problems.append(problem(f"{at}.fold_angles[{name}]", f"{name!r} is not a crease name; creases are "
                                        "named 'i-j' by their two vertex indices"))
            elif f"{parsed[0]}-{parsed[1]}" not in pattern.crease_index:
                problems.append(problem(f"{at}.fold_angles[{name}]", _not_a_crease(f"{parsed[0]}-{parsed[1]}",
                                                                                  parsed, pattern)))
            elif not -180.0 <= float(key.fold_angles[name]) <= 180.0:
                problems.append(problem(f"{at}.fold_angles[{name}]", f"{key.fold_angles[name]} is outside "
                                        "-180..180 degrees"))
        if not 0 <= key.root < n_faces:
            problems.append(problem(f"{at}.root", f"root face {key.root} does not exist (faces are 0..{n_faces - 1})"))
        for face, pose in key.faces.items():
            if not 0 <= face < n_faces:
                problems.append(problem(f"{at}.faces[{face}]", f"face {face} does not exist (faces are "
                                        f"0..{n_faces - 1})"))
            norm = math.hypot(*pose.quaternion)
            if abs(norm - 1.0) > QUATERNION_TOLERANCE:
                problems.append(problem(f"{at}.faces[{face}].quaternion", f"quaternion {list(pose.quaternion)} has "
                                        f"norm {norm:.6g}; a rotation quaternion has norm 1, scalar last [x, y, z, w]"))
    return problems
