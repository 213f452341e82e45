"""FOLD folded forms (3D, no crease-pattern frame) read as scenes, and multi-frame FOLD read back.

A folded form is unfolded isometrically into the plane along a spanning tree of its face graph
(faces joined by a shared edge): each face is laid out in its own plane's coordinates, then turned
and moved in the plane so its shared edge lands on its parent's copy of that edge. Every face then
keeps its shape; the file's edges shared by two faces become creases with the angle they are folded
to in the file and the file's assignment. Refused, in one located line each: a face that is not
planar, a vertex the unfolding puts at two places (the faces around it do not lie flat), and an
unfolding that overlaps itself (the crease pattern's own checks). The scene goes from the flat
sheet to the file's folded form. FOLD gives mountain and valley from the sheet's top side; the
unfolding's top side is the one the faces' vertex order turns counter-clockwise around, mirrored
when the file's M/V assignments say the other side is meant.
"""
from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from origami_anim.errors import Problem, SceneError
from origami_anim.io.fold_format import (PLANAR, JsonLocator, _FoldReader, _looks_flat, _parse_json,
                                         _pattern_field_problem, read_fold)
from origami_anim.io.pattern_checks import pattern_problems
from origami_anim.io.yaml_source import read_text
from origami_anim.model.kinematics import assignment_signs, fold_angles_from_corners
from origami_anim.model.pattern import CreasePattern, PatternError, crease_key
from origami_anim.model.scene import KeyframeSpec, Scene

FACE_PLANAR = 1e-4
"""A corner further than this times the sheet's size from its face's plane: the face is not flat.
Files keep 6 or so digits (squaretwist.fold is off by 1e-6), so the tolerance is above rounding."""
CLOSES = 1e-4
"""Two placements of one vertex further apart than this times the sheet's size: it does not unfold.
Within it, the vertex goes to the mean of its placements."""


def is_folded_form(data: dict) -> bool:
    """3D vertices not in one plane, and no flat crease-pattern frame among file_frames."""
    coords = data.get("vertices_coords")
    if not (isinstance(coords, list) and coords and isinstance(coords[0], list) and len(coords[0]) == 3):
        return False
    if _looks_flat(coords):
        return False
    frames = data.get("file_frames") or []
    return not any(isinstance(f, dict) and _looks_flat(f.get("vertices_coords")) for f in frames)


def fold_file_is_folded_form(path) -> bool:
    try:
        data = json.loads(read_text(path))
    except (ValueError, RecursionError, SceneError):
        return False  # the ordinary reader reports what is wrong with it
    return isinstance(data, dict) and is_folded_form(data)


@dataclass(frozen=True)
class FoldedForm:
    pattern: CreasePattern  # the unfolded crease pattern (the file's vertex and face indices)
    fold_angles: dict[str, float]  # degrees by crease name, as folded in the file
    folded_corners: np.ndarray  # (C, 3) the file's 3D corner positions, in the pattern's corner order
    face_orders: list  # the file's faceOrders, along the unfolded faces' top sides (io/face_orders.py)
    notes: tuple[str, ...]


def read_folded_form(path) -> FoldedForm:
    path = str(path)
    text = read_text(path)
    locator = JsonLocator(text)
    reader = _FoldReader(_parse_json(text, path), path, locator)
    coords = reader.vertices()
    if coords.shape[1] != 3:
        raise reader.fail(reader.src("vertices_coords"), "not a 3D folded form: the vertices are 2D")
    faces = reader.faces(len(coords))

    def problem(field: str, message: str) -> Problem:
        return _pattern_field_problem(path, locator, reader.sources, field, message)

    size = float(np.linalg.norm(np.ptp(coords, axis=0))) or 1.0
    _check_planar(coords, faces, size, problem)
    faces, flat = _unfold(coords, faces, size, problem)
    assignments, _ = reader.edges(len(coords), faces)
    try:
        pattern = CreasePattern(flat, faces, assignments, name=str(reader.data.get("frame_title") or Path(path).stem))
    except PatternError as e:
        raise SceneError([problem(e.field, e.message)]) from None
    pattern, corners, notes = _top_side(pattern, coords)
    problems = [problem(f, "the unfolded crease pattern: " + m) for f, m in pattern_problems(pattern)]
    if problems:
        raise SceneError(problems)
    hint = assignment_signs(pattern)
    angles = np.degrees(fold_angles_from_corners(pattern, corners[None], hint)[0])
    pattern, notes = _assign_unassigned(pattern, angles, notes)
    fold_angles = dict(zip(pattern.crease_names, angles.tolist()))
    return FoldedForm(pattern, fold_angles, corners, _face_orders(reader, coords, faces, pattern, corners), tuple(notes))


def _face_orders(reader, coords, faces, pattern, corners) -> list:
    """The file's faceOrders (checked, located), restated along the unfolded faces' top sides."""
    from origami_anim.io.face_orders import along_top_sides
    from origami_anim.model.kinematics import face_normals

    file_faces = reader.faces(len(coords))  # as the file orders their vertices: FOLD normals follow that order
    file_normals = np.array([np.cross(coords[f], np.roll(coords[f], -1, axis=0)).sum(axis=0) for f in file_faces])
    flipped = np.einsum("fi,fi->f", file_normals, face_normals(pattern, corners[None])[0]) < 0
    orders = reader.face_orders(len(faces), np.zeros(len(faces), dtype=bool))
    return along_top_sides(orders, flipped).tolist()


def scene_from_folded_form(path) -> Scene:
    """The folded form as a scene: the flat sheet first, the file's folded form last."""
    form = read_folded_form(path)
    keys = (KeyframeSpec(name="flat", flat=True), KeyframeSpec(name="folded form", fold_angles=form.fold_angles,
                                                                face_orders=tuple(map(tuple, form.face_orders))))
    return Scene(name=form.pattern.name, pattern=form.pattern, keyframes=keys, source=Path(path))


def _check_planar(coords: np.ndarray, faces, size: float, problem) -> None:
    bad = []
    for k, face in enumerate(faces):
        p = coords[face] - coords[face].mean(axis=0)
        off = np.linalg.svd(p, compute_uv=False)[-1] if len(face) > 3 else 0.0
        if off > FACE_PLANAR * size:
            bad.append(problem(f"faces[{k}]", f"face {k} is not planar (its corners lie up to about {off:.3g} off "
                               "one plane); a folded form unfolds only when every face is flat"))
    if bad:
        raise SceneError(bad[:10])


def _plane_coordinates(points: np.ndarray) -> np.ndarray:
    """A planar polygon (n, 3) in 2D coordinates of its own plane, counter-clockwise as ordered."""
    normal = np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)  # Newell
    normal /= np.linalg.norm(normal)
    u = points[1] - points[0]
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    d = points - points[0]
    return np.stack([d @ u, d @ v], axis=1)


def _face_graph(faces) -> dict:
    """Undirected side -> [(face, runs it forward i<j)], for every side of every face."""
    sides: dict = {}
    for f, face in enumerate(faces):
        for a, b in zip(face, face[1:] + face[:1]):
            sides.setdefault(crease_key(a, b), []).append((f, a < b))
    return sides


def _unfold(coords: np.ndarray, faces, size: float, problem):
    faces = [list(f) for f in faces]
    sides = _face_graph(faces)
    neighbours = [[] for _ in faces]
    for key, users in sides.items():
        if len(users) == 2:
            (f, _), (g, _) = users
            neighbours[f].append((g, key))
            neighbours[g].append((f, key))
    placed: list[dict | None] = [None] * len(faces)
    for root in range(len(faces)):  # one tree per connected piece
        if placed[root] is not None:
            continue
        placed[root] = dict(zip(faces[root], _plane_coordinates(coords[faces[root]])))
        queue = deque([root])
        while queue:
            f = queue.popleft()
            for g, (a, b) in neighbours[f]:
                if placed[g] is not None:
                    continue
                if _runs(faces[f], a, b) == _runs(faces[g], a, b):
                    faces[g].reverse()  # the file's face turns the other way round: match its neighbour's
                placed[g] = _placed_on(faces[g], coords, placed[f], a, b)
                queue.append(g)
    vertex_xy: dict[int, list] = {}
    for f, face in enumerate(faces):
        for v in face:
            xy = placed[f][v]
            first = vertex_xy.setdefault(v, [xy])[0]
            if np.linalg.norm(first - xy) > CLOSES * size:
                raise SceneError([problem(f"faces[{f}]", f"the folded form does not unfold flat: face {f} puts "
                                          f"vertex {v} {np.linalg.norm(first - xy):.3g} away from where its "
                                          "other faces do (the paper around it is not a flat sheet)")])
            vertex_xy[v].append(xy)
    flat = np.array([np.mean(vertex_xy[v][1:], axis=0) if v in vertex_xy else (np.nan, np.nan)
                     for v in range(len(coords))])
    if np.isnan(flat).any():
        unused = int(np.flatnonzero(np.isnan(flat[:, 0]))[0])
        raise SceneError([problem(f"vertices[{unused}]", f"vertex {unused} is on no face; a folded form's "
                                  "vertices are its faces' corners")])
    return [tuple(f) for f in faces], flat


def _runs(face, a, b) -> bool:
    """True if the face goes a -> b along its side."""
    i = face.index(a)
    return face[(i + 1) % len(face)] == b


def _placed_on(face, coords, parent: dict, a: int, b: int) -> dict:
    local = dict(zip(face, _plane_coordinates(coords[face])))
    turn = np.arctan2(*(parent[b] - parent[a])[::-1]) - np.arctan2(*(local[b] - local[a])[::-1])
    c, s = np.cos(turn), np.sin(turn)
    rotation = np.array([[c, -s], [s, c]])
    shift = parent[a] - rotation @ local[a]
    return {v: rotation @ xy + shift for v, xy in local.items()}


def _top_side(pattern: CreasePattern, coords: np.ndarray):
    """Mirror the unfolding if the file's M/V assignments fold the other way from the top side laid out."""
    notes = []
    corners = coords[pattern.vertex_of_corner]
    signs = assignment_signs(pattern)
    angles = fold_angles_from_corners(pattern, corners[None], signs)[0]
    measured = np.sign(angles)
    assigned = (signs != 0) & (np.abs(angles) < np.pi - 1e-6)  # a flat fold's side comes from the hint: no vote
    if assigned.any() and np.count_nonzero(measured[assigned] != signs[assigned]) > assigned.sum() / 2:
        mirrored = pattern.vertices * [-1.0, 1.0]
        pattern = CreasePattern(mirrored, tuple(f[::-1] for f in pattern.faces), pattern.assignments, pattern.name)
        corners = coords[pattern.vertex_of_corner]
        notes.append("the faces' order turned the sheet's underside up: the unfolding was mirrored so the "
                     "file's mountains and valleys fold as assigned")
    return pattern, corners, notes


def _assign_unassigned(pattern: CreasePattern, angles: np.ndarray, notes: list):
    """Creases the file leaves unassigned get M or V from the way they are folded (F when flat)."""
    missing = [k for k, a in enumerate(pattern.crease_assignment) if a == "U"]
    if not missing:
        return pattern, notes
    assignments = dict(pattern.assignments)
    for k in missing:
        a = angles[k]
        assignments[tuple(int(v) for v in pattern.creases[k])] = "V" if a > 1e-9 else "M" if a < -1e-9 else "F"
    notes = notes + [f"{len(missing)} unassigned crease(s) assigned by the way they are folded"]
    return CreasePattern(pattern.vertices, pattern.faces, assignments, pattern.name), notes


# ------------------------------------------------------------ multi-frame read
@dataclass(frozen=True)
class FoldFrames:
    """A multi-frame FOLD file read back: its crease pattern and every folded frame."""

    pattern: CreasePattern
    vertices: np.ndarray  # (N, V, 3) each frame's vertices_coords
    edge_fold_angles: np.ndarray  # (N, E) each frame's edges_foldAngle, NaN where absent
    fps: float | None


def read_fold_frames(path) -> FoldFrames:
    """Frame 0 as the crease pattern (read_fold), then file_frames' vertices and fold angles."""
    top = read_fold(path)
    data = json.loads(read_text(path))
    frames = data.get("file_frames") or []
    problems, vertices, angles = [], [], []
    n_vertices, n_edges = top.pattern.n_vertices, len(data.get("edges_vertices") or [])
    for k, frame in enumerate(frames):
        coords = np.array(frame.get("vertices_coords", []), dtype=float) if isinstance(frame, dict) else np.zeros(0)
        if coords.shape != (n_vertices, 3):
            problems.append(Problem(str(path), None, None, f"file_frames[{k}].vertices_coords",
                                    f"expected {n_vertices} [x, y, z] vertices, got shape {coords.shape}"))
            continue
        vertices.append(coords)
        edge = frame.get("edges_foldAngle")
        angles.append(np.array(edge, dtype=float) if isinstance(edge, list) and len(edge) == n_edges
                      else np.full(n_edges, np.nan))
    if problems:
        raise SceneError(problems)
    fps = data.get("origami-anim:fps")
    return FoldFrames(top.pattern, np.array(vertices).reshape(-1, n_vertices, 3),
                      np.array(angles).reshape(-1, n_edges), fps)
