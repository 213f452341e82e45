"""Keyframes that cannot be folded as written: what `validate` and `report` say about each key.

- closure gap: the key's own gap (the largest distance between copies of a shared vertex once its
  fold angles are applied by forward kinematics from its root). A key whose creases cannot all
  take the written angles at once (a waterbomb with every diagonal at 90 and every midline at
  -90) has a gap above `CLOSURE_TOLERANCE`; the correction then moves it away from what is written.
- assignment conflict: a key's written angle folds a crease the other way from its assignment (a
  positive, valley angle on an M crease, a negative one on a V crease). F, U, B and C creases take
  any angle.
- moved keys (`report`): creases whose corrected angle at a key frame differs from the written one
  by more than `KEY_ANGLE_TOLERANCE` degrees, and per key how far it moved (`key_moves`: the worst
  crease's turn in degrees, the worst corner's distance once the sheet is aligned rigidly): keys
  are the animator's, met to 1e-9 unless an effect such as contact's thickness must move them.
Warnings are lines like the errors' (`path:line:column: field: warning: ...`); they never change
the exit code.
"""
from __future__ import annotations

import numpy as np

from origami_anim.errors import Problem
from origami_anim.model.pattern import crease_name
from origami_anim.model.scene import Scene

CLOSURE_TOLERANCE = 1e-6  # sheet sizes: a key with a larger gap cannot be folded rigidly as written
KEY_ANGLE_TOLERANCE = 1.0  # degrees a corrected key may differ from the written angle without a note
LISTED = 5  # creases named per key before the rest are counted
SIGNS = {"M": -1.0, "V": 1.0}


def key_closure_gaps(scene: Scene, keys=None) -> np.ndarray:
    """Each key's own closure gap (sheet units), from its resolved pose."""
    from origami_anim.metrics.gaps import gap_stats
    from origami_anim.model.keyframes import resolve_keyframes

    keys = resolve_keyframes(scene) if keys is None else keys
    corners = np.concatenate([k.poses.corners(scene.pattern) for k in keys])
    return gap_stats(scene.pattern, corners)[0]


def assignment_conflicts(scene: Scene) -> list[tuple[int, str, float, str]]:
    """(key index, crease name, written degrees, assignment) where a written angle folds against M/V."""
    assigned = dict(zip(scene.pattern.crease_names, scene.pattern.crease_assignment))
    out = []
    for i, spec in enumerate(scene.keyframes):
        for name, degrees in spec.fold_angles.items():
            sign = SIGNS.get(assigned.get(_canonical(name), "U"))
            if sign is not None and degrees * sign < 0:
                out.append((i, _canonical(name), float(degrees), assigned[_canonical(name)]))
    return out


def key_warnings(scene: Scene, doc=None, keys=None) -> list[Problem]:
    """Warnings for keys that cannot be folded as written, located in the scene file where `doc` is given."""
    path = str(scene.source or scene.name)
    gaps = key_closure_gaps(scene, keys)
    limit = CLOSURE_TOLERANCE * scene.pattern.sheet_size
    out = []
    for i in np.flatnonzero(gaps > limit):
        out.append(_problem(doc, path, ("keyframes", int(i)), (
            f"warning: key {i}{_named(scene, i)} cannot be folded rigidly as written: its closure gap is "
            f"{gaps[i]:.3g} (over {limit:.3g}); the correction will move it away from the written angles")))
    for i, name, degrees, assignment in assignment_conflicts(scene):
        side = "valley (positive)" if degrees > 0 else "mountain (negative)"
        out.append(_problem(doc, path, ("keyframes", i, "fold_angles", _written_name(doc, i, name)), (
            f"warning: {degrees:g} folds crease {name} as a {side}, but the pattern assigns it {assignment} "
            f"({'mountain: negative' if assignment == 'M' else 'valley: positive'} angles)")))
    return out


def moved_keys(run) -> list[dict]:
    """Per key, the creases whose corrected angle differs from the written one by more than the tolerance."""
    scene = run.scene
    frames = run.key_frames
    corrected = run.corrected_metrics.fold_angles
    out = []
    for i, spec in enumerate(scene.keyframes):
        moved = []
        for name, written in spec.fold_angles.items():
            k = scene.pattern.crease_index[_canonical(name)]
            got = float(corrected[frames[i], k])
            if abs((got - written + 180.0) % 360.0 - 180.0) > KEY_ANGLE_TOLERANCE:
                moved.append({"crease": _canonical(name), "written": float(written), "corrected": round(got, 6)})
        out.append({"key": i, "name": spec.name, "frame": int(frames[i]), "creases": moved})
    return out


def key_moves(run) -> tuple[np.ndarray, np.ndarray]:
    """How far the corrected pose of each key frame lies from the key as written (the raw frame,
    which passes through the key as resolved): the largest change of any crease's angle (degrees)
    and the largest distance of any corner once the whole sheet is aligned rigidly (sheet units,
    so a correction that only turns or shifts the sheet as a whole moves no key), (keys,) each."""
    frames = run.key_frames
    pattern = run.scene.pattern
    written, corrected = run.raw_corners(frames), run.corrected_corners(frames)  # the key frames' alone
    from origami_anim.model.kinematics import assignment_signs, fold_angles_from_corners

    hint = np.sign(fold_angles_from_corners(pattern, written, assignment_signs(pattern)))
    turn = fold_angles_from_corners(pattern, corrected, np.where(hint == 0, 1.0, hint)) - \
        fold_angles_from_corners(pattern, written, np.where(hint == 0, 1.0, hint))
    degrees = np.degrees(np.abs(np.angle(np.exp(1j * turn)))).max(axis=1, initial=0.0)
    return degrees, np.array([aligned_distance(a, b) for a, b in zip(written, corrected)])


def aligned_distance(written: np.ndarray, corrected: np.ndarray) -> float:
    """The largest corner distance (C, 3 each) after the best rigid alignment of `corrected` onto `written`."""
    from scipy.spatial.transform import Rotation

    a, b = written - written.mean(axis=0), corrected - corrected.mean(axis=0)
    turn = Rotation.align_vectors(a, b)[0]
    return float(np.linalg.norm(a - turn.apply(b), axis=1).max())


def key_report(run) -> list[dict]:
    """The report's `keys`: each key's frame, closure gap, assignment conflicts and moved creases,
    and how far the correction moved it (`key_moves`: degrees, and the sheet's units)."""
    gaps = run.raw_metrics.gap_max[run.key_frames]  # the raw sequence passes through the keys as resolved
    conflicts = assignment_conflicts(run.scene)
    degrees, distances = key_moves(run)
    out = []
    for entry, gap, turned, moved in zip(moved_keys(run), gaps, degrees, distances):
        i = entry["key"]
        out.append({"key": i, "name": entry["name"], "frame": entry["frame"], "closure_gap": float(gap),
                    "assignment_conflicts": [n for k, n, _, _ in conflicts if k == i],
                    "moved_creases": entry["creases"], "moved_degrees": float(turned), "moved_distance": moved})
    return out


def moved_notes(run) -> list[str]:
    """One line per key the correction moved away from what is written."""
    notes = []
    for entry in moved_keys(run):
        if not entry["creases"]:
            continue
        listed = ", ".join(f"{c['crease']} written {c['written']:g}, corrected {c['corrected']:.1f}"
                           for c in entry["creases"][:LISTED])
        more = f", and {len(entry['creases']) - LISTED} more" if len(entry["creases"]) > LISTED else ""
        notes.append(f"note: key {entry['key']}{_named(run.scene, entry['key'])} (frame {entry['frame']}): the "
                     f"corrected pose differs from the written one by more than {KEY_ANGLE_TOLERANCE:g} degree"
                     f"{'s' if KEY_ANGLE_TOLERANCE != 1 else ''}: {listed}{more}")
    return notes


def _named(scene: Scene, i: int) -> str:
    name = scene.keyframes[i].name
    return f" ({name!r})" if name else ""


def _canonical(name: str) -> str:
    i, j = (int(v) for v in str(name).split("-"))
    return crease_name(i, j)


def _written_name(doc, i: int, canonical: str):
    """The crease's name as the file writes it in key i (`4-1` for 1-4), to point at its line."""
    try:
        written = doc.data["keyframes"][i]["fold_angles"]
    except (TypeError, KeyError, IndexError, AttributeError):
        return canonical
    return next((n for n in written if _safe_canonical(n) == canonical), canonical)


def _safe_canonical(name):
    try:
        return _canonical(name)
    except ValueError:
        return None


def _problem(doc, path: str, loc: tuple, message: str) -> Problem:
    if doc is None:
        return Problem(path, None, None, doc_field(loc), message)
    return doc.problem(loc, message)


def doc_field(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out
