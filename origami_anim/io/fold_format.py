"""FOLD 1.x import: a crease pattern, its fold angles and assignments from a `.fold` file.

Read: `vertices_coords`, `faces_vertices` (required), and `edges_vertices` with `edges_assignment`
and `edges_foldAngle` where present (`null` fold angles, as Origami Simulator writes for boundary
edges, are ignored). Creases are named "i-j" by the file's own vertex indices (i < j).

What real files do, and what we do about it:
- 3D coordinates of a flat sheet (Origami Simulator writes the x-z plane, `[x, 0, z]`): the constant
  axis is dropped. A sheet lying flat in another plane is projected onto it.
- A 3D folded form (not planar) is not a crease pattern: it is rejected, unless one of its
  `file_frames` is a flat crease pattern, which is then used.
- A 2D flat-folded form (`frame_classes: [foldedForm]`, layers mirrored) is read through its
  `vertices_flatUnfoldCoords` when it has them, else rejected.
- FOLD asks for counter-clockwise faces but files do not always keep to it: a clockwise face is
  reversed and reading goes on (`notes` says so). For a 3D sheet the side it is seen from is only
  given by its faces, so a sheet whose faces are mostly clockwise in the kept axes is mirrored
  instead, which keeps every crease's mountain/valley sense.
- Assignment `J` (FOLD 1.2 join edge) is read as `F` (flat: a join folds nothing).
Problems are reported at the line and column of the offending JSON value.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from origami_anim.errors import Problem, SceneError
from origami_anim.model.pattern import ASSIGNMENTS, CreasePattern, PatternError, crease_key, crease_name, face_sides
from origami_anim.io.pattern_checks import MAX_COORDINATE, pattern_problems
from origami_anim.io.yaml_source import line_column, read_text

ASSIGNMENT_NAMES = {"B": "boundary", "M": "mountain", "V": "valley", "F": "flat", "U": "unassigned",
                    "C": "cut", "J": "join"}
PLANAR = 1e-9  # out-of-plane spread, relative to the sheet size, below which a 3D sheet is flat
MAX_LISTED = 10


@dataclass(frozen=True)
class FoldImport:
    """A FOLD file read as a crease pattern."""

    pattern: CreasePattern
    fold_angles: dict[str, float]  # degrees by crease name "i-j", from edges_foldAngle (non-null)
    assignments: dict[str, str]  # by edge name "i-j", every edge the file assigns
    notes: tuple[str, ...] = ()  # what was changed on the way in (reversed faces, dropped axis, ...)
    path: str = "<string>"
    face_orders: tuple = ()  # the file's faceOrders for its folded pose, along the faces' top sides (io/face_orders.py)
    _locator: "JsonLocator | None" = field(default=None, repr=False, compare=False)
    _sources: dict = field(default_factory=dict, repr=False, compare=False)  # key -> JSON path

    def problem(self, field_: str, message: str) -> Problem:
        """A problem named by a pattern field (`faces[3]`, `vertices[2]`, `faces`) at its FOLD line."""
        return _pattern_field_problem(self.path, self._locator, self._sources, field_, message)


def read_fold(path, *, check_geometry: bool = True) -> FoldImport:
    """Read a FOLD file; raises SceneError listing its problems (geometry too, if asked)."""
    return parse_fold(read_text(path), str(path), check_geometry=check_geometry)


def parse_fold(text: str, path: str = "<string>", *, check_geometry: bool = True) -> FoldImport:
    if not text.strip():
        raise SceneError([Problem(path, None, None, "", "the file is empty; expected a FOLD JSON object")])
    locator = JsonLocator(text)
    data = _parse_json(text, path)
    reader = _FoldReader(data, path, locator)
    result = reader.read()
    if check_geometry:
        problems = [result.problem(f, m) for f, m in pattern_problems(result.pattern)]
        if problems:
            raise SceneError(problems)
    return result


def _parse_json(text: str, path: str) -> dict:
    try:
        # NaN and Infinity parse; the checks below report them with a line. An integer too long for
        # Python (or for numpy, past 18 digits) is read as the float it is: 1e30 is beyond the range.
        data = json.loads(text, parse_int=_read_int)
    except json.JSONDecodeError as e:
        raise SceneError([Problem(path, e.lineno, e.colno, "", f"not valid JSON: {e.msg}; a FOLD file is "
                                  "a JSON object")]) from None
    except RecursionError:
        raise SceneError([Problem(path, None, None, "", "nesting is too deep to read")]) from None
    if not isinstance(data, dict):
        raise SceneError([Problem(path, 1, 1, "", f"expected a JSON object with FOLD keys (vertices_coords, "
                                  f"faces_vertices, ...), got a JSON {type(data).__name__}")])
    return data


def _read_int(text: str):
    return int(text) if len(text) <= 18 else float(text)


def _pattern_field_problem(path, locator, sources, field_: str, message: str) -> Problem:
    """Map `faces[3]` / `vertices[2]` / `assignments[1-4]` to the FOLD key that holds it."""
    name, _, rest = field_.partition("[")
    index = rest.rstrip("]")
    key = {"faces": "faces_vertices", "vertices": "vertices_coords"}.get(name)
    if key is None:
        return Problem(path, None, None, field_, message)
    json_path = list(sources.get(key, [key]))
    if index.isdigit():
        json_path.append(int(index))
    line, column = locator.locate(json_path) if locator else (None, None)
    return Problem(path, line, column, _json_field(json_path), message)


def _json_field(json_path) -> str:
    out = ""
    for part in json_path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


class _FoldReader:
    def __init__(self, data: dict, path: str, locator: "JsonLocator"):
        self.data = data
        self.path = path
        self.locator = locator
        self.notes: list[str] = []
        self.frame, self.sources = _frame_with_sources(data, 0)
        self.turned_over: set = set()  # faces whose top side is their file normal turned over
        self.mirrored = False

    def fail(self, json_path, message: str, field_: str | None = None) -> SceneError:
        return SceneError([self.at(json_path, message, field_)])

    def at(self, json_path, message: str, field_: str | None = None) -> Problem:
        line, column = self.locator.locate(json_path)
        return Problem(self.path, line, column, _json_field(json_path) if field_ is None else field_, message)

    def src(self, key: str) -> list:
        return list(self.sources.get(key, [key]))

    def read(self) -> FoldImport:
        coords = self.vertices()
        coords = self.flatten(coords, self.faces(len(coords)))
        faces = self.orient(coords, self.faces(len(coords)))  # the faces of the frame actually used
        assignments, angles = self.edges(len(coords), faces)
        try:
            pattern = CreasePattern(coords, faces, assignments,
                                    name=str(self.data.get("frame_title") or self.data.get("file_title") or "pattern"))
        except PatternError as e:
            raise SceneError([_pattern_field_problem(self.path, self.locator, self.sources, e.field, e.message)]) from None
        names = {crease_name(*k): v for k, v in assignments.items()}
        creases = set(pattern.crease_names)
        fold_angles = {crease_name(*k): v for k, v in angles.items() if crease_name(*k) in creases}
        flipped = np.isin(np.arange(len(faces)), list(self.turned_over)) ^ self.mirrored
        orders = tuple(map(tuple, self.face_orders(len(faces), flipped).tolist()))
        return FoldImport(pattern, fold_angles, names, tuple(self.notes), self.path, _locator=self.locator,
                          _sources=self.sources, face_orders=orders)

    def face_orders(self, n_faces: int, flipped: np.ndarray) -> np.ndarray:
        """The frame's faceOrders, checked (each bad triple at its line), along the faces' top sides."""
        from origami_anim.io.face_orders import along_top_sides, face_order_problems

        if self.frame.get("faceOrders") is None:
            return np.zeros((0, 3), dtype=np.int64)
        orders, problems = face_order_problems(self.frame["faceOrders"], n_faces)
        if problems:
            raise SceneError([self.at(self.src("faceOrders") + list(tail), message) for tail, message in problems])
        return along_top_sides(orders, flipped)

    # ------------------------------------------------------------ vertices
    def vertices(self) -> np.ndarray:
        if "vertices_coords" not in self.frame:
            raise self.fail([], "the FOLD file has no vertices_coords; a crease pattern needs its vertices",
                            "vertices_coords")
        coords = self.frame["vertices_coords"]
        where = self.src("vertices_coords")
        if not isinstance(coords, list) or len(coords) < 3:
            raise self.fail(where, "expected a list of at least 3 vertex coordinates [x, y] or [x, y, z]")
        dims = {len(c) if isinstance(c, list) else -1 for c in coords}
        problems = []
        for k, c in enumerate(coords):
            if not (isinstance(c, list) and len(c) in (2, 3) and all(_is_number(x) for x in c)):
                problems.append(self.at(where + [k], f"expected [x, y] or [x, y, z] numbers, got {_short(c)}"))
            elif not all(np.isfinite(c)):
                problems.append(self.at(where + [k], f"coordinates must be finite numbers, got {_short(c)}"))
            elif any(abs(x) > MAX_COORDINATE for x in c):
                problems.append(self.at(where + [k], f"coordinate beyond +-{MAX_COORDINATE:g}; use the sheet's "
                                        "own units (a unit square is 1 x 1)"))
            if len(problems) >= MAX_LISTED:
                break
        if problems:
            raise SceneError(problems)
        if len(dims) > 1:
            raise self.fail(where, "vertices mix 2D and 3D coordinates; give every vertex the same dimension")
        return np.array(coords, dtype=float)

    def flatten(self, coords: np.ndarray, faces) -> np.ndarray:
        if coords.shape[1] == 3:
            return self.flatten_3d(coords, faces)
        classes = self.frame.get("frame_classes") or []
        if "foldedForm" in classes and "creasePattern" not in classes and _mixed_orientation(coords, faces):
            unfolded = self.frame.get("vertices_flatUnfoldCoords")
            if isinstance(unfolded, list) and len(unfolded) == len(coords):
                self.notes.append("a flat-folded form: read through its vertices_flatUnfoldCoords")
                self.sources["vertices_coords"] = self.src("vertices_flatUnfoldCoords")
                self.frame = dict(self.frame, vertices_coords=unfolded)
                return self.vertices()[:, :2]
            raise self.fail(self.src("vertices_coords"), "this FOLD file is a flat-folded form (frame_classes: "
                            "foldedForm, its layers lie mirrored on each other), not a crease pattern; "
                            "export the unfolded crease pattern")
        return coords

    def flatten_3d(self, coords: np.ndarray, faces) -> np.ndarray:
        span = float(np.linalg.norm(np.ptp(coords, axis=0))) or 1.0
        spread = np.ptp(coords, axis=0)
        flat_axes = np.flatnonzero(spread <= PLANAR * span)
        if len(flat_axes):
            drop = int(flat_axes[-1])
            kept = [a for a in range(3) if a != drop]
            flat = coords[:, kept]
            self.notes.append(f"3D sheet in the {'xyz'[kept[0]]}-{'xyz'[kept[1]]} plane: dropped the constant "
                              f"{'xyz'[drop]} axis")
        else:
            centred = coords - coords.mean(axis=0)
            _, s, vt = np.linalg.svd(centred, full_matrices=False)
            if s[2] > PLANAR * span * np.sqrt(len(coords)):
                return self.frame_crease_pattern(faces)
            flat = centred @ vt[:2].T
            self.notes.append("3D sheet in a tilted plane: projected onto that plane")
        if _total_signed_area(flat, faces) < 0:
            flat = flat[:, ::-1].copy()
            self.mirrored = True
            self.notes.append("the sheet's faces were clockwise in the kept axes: mirrored (axes swapped) "
                              "so they are counter-clockwise seen from the top side")
        return flat

    def frame_crease_pattern(self, faces) -> np.ndarray:
        """A non-planar top frame: use a flat crease-pattern frame from file_frames, if there is one."""
        frames = self.data.get("file_frames")
        for k in range(1, len(frames) + 1 if isinstance(frames, list) else 1):
            frame, sources = _frame_with_sources(self.data, k)
            if _looks_flat(frame.get("vertices_coords")):
                self.frame, self.sources = frame, sources
                self.notes.append(f"the top frame is a folded form: used the crease pattern of file_frames[{k - 1}]")
                coords = self.vertices()
                return self.flatten(coords, self.faces(len(coords)))
        raise self.fail(self.src("vertices_coords"), "this FOLD file is a 3D folded form (its vertices do not lie "
                        "in one plane), not a crease pattern; export the flat crease pattern instead "
                        "(frame_classes: creasePattern, all vertices in one plane)")

    # --------------------------------------------------------------- faces
    def faces(self, n_vertices: int) -> list[list[int]]:
        if "faces_vertices" not in self.frame:
            raise self.fail([], "the FOLD file has no faces_vertices; origami-anim needs the faces of the "
                            "crease pattern (export with faces, e.g. from Origami Simulator or fold-convert)",
                            "faces_vertices")
        faces = self.frame["faces_vertices"]
        where = self.src("faces_vertices")
        if not isinstance(faces, list) or not faces:
            raise self.fail(where, "expected a non-empty list of faces, each a list of vertex indices")
        problems = []
        for k, face in enumerate(faces):
            message = _face_message(face, n_vertices)
            if message:
                problems.append(self.at(where + [k], message))
            if len(problems) >= MAX_LISTED:
                break
        if problems:
            raise SceneError(problems)
        return [list(f) for f in faces]

    def orient(self, coords: np.ndarray, faces: list[list[int]]) -> list[list[int]]:
        areas = _signed_areas(coords, faces)
        clockwise = np.flatnonzero(areas < 0)
        if len(clockwise):
            listed = ", ".join(map(str, clockwise[:MAX_LISTED])) + (", ..." if len(clockwise) > MAX_LISTED else "")
            self.notes.append(f"{len(clockwise)} clockwise face(s) reversed to counter-clockwise: {listed}")
            for k in clockwise:
                faces[k] = faces[k][::-1]
            self.turned_over.update(int(k) for k in clockwise)
        return faces

    # --------------------------------------------------------------- edges
    def edges(self, n_vertices: int, faces) -> tuple[dict, dict]:
        edges = self.frame.get("edges_vertices")
        if edges is None:
            return {}, {}
        where = self.src("edges_vertices")
        if not isinstance(edges, list):
            raise self.fail(where, "expected a list of [i, j] vertex index pairs")
        problems = [self.at(where + [k], f"expected a pair [i, j] of vertex indices 0..{n_vertices - 1}, "
                            f"got {_short(e)}") for k, e in enumerate(edges) if not _is_edge(e, n_vertices)]
        assignments = self.per_edge("edges_assignment", len(edges), problems)
        angles = self.per_edge("edges_foldAngle", len(edges), problems)
        if problems:
            raise SceneError(problems[:MAX_LISTED])
        sides = face_sides(faces)
        out_assign, out_angle = {}, {}
        for k, (i, j) in enumerate(edges):
            key = crease_key(int(i), int(j))
            if key not in sides:
                self.notes.append(f"edge {k} ({i}-{j}) is not a side of any face: ignored")
                continue
            if assignments is not None:
                self.assignment(k, assignments[k], key, out_assign, problems)
            if angles is not None and angles[k] is not None:
                self.angle(k, angles[k], out_angle, key, problems)
        if problems:
            raise SceneError(problems[:MAX_LISTED] + _more(problems, self.path))
        return out_assign, out_angle

    def per_edge(self, key: str, n_edges: int, problems: list) -> list | None:
        values = self.frame.get(key)
        if values is None:
            return None
        if not isinstance(values, list) or len(values) != n_edges:
            size = len(values) if isinstance(values, list) else type(values).__name__
            problems.append(self.at(self.src(key), f"expected one value per edge of edges_vertices "
                                    f"({n_edges}), got {size}"))
            return None
        return values

    def assignment(self, k, value, key, out: dict, problems: list) -> None:
        letter = value.upper() if isinstance(value, str) else None
        if letter == "J":
            letter = "F"
        if letter not in ASSIGNMENTS:
            allowed = ", ".join(f"{a} ({n})" for a, n in ASSIGNMENT_NAMES.items())
            problems.append(self.at(self.src("edges_assignment") + [k], f"edge {k} ({key[0]}-{key[1]}) has "
                                    f"unknown assignment {value!r}; allowed: {allowed}"))
            return
        out[key] = letter

    def angle(self, k, value, out: dict, key, problems: list) -> None:
        where = self.src("edges_foldAngle") + [k]
        if not _is_number(value) or not np.isfinite(value):
            problems.append(self.at(where, f"edge {k}: fold angle must be a number of degrees or null, "
                                    f"got {_short(value)}"))
        elif not -180 <= value <= 180:
            problems.append(self.at(where, f"edge {k}: fold angle {value:g} is outside -180..180 degrees"))
        else:
            out[key] = float(value)


def _more(problems: list, path: str) -> list[Problem]:
    if len(problems) <= MAX_LISTED:
        return []
    return [Problem(path, None, None, "", f"... and {len(problems) - MAX_LISTED} more problems like these")]


def _frame_with_sources(data: dict, k: int, depth: int = 0) -> tuple[dict, dict]:
    """Frame k (0 = the file's top level) with inherited keys, and the JSON path each key came from."""
    if k == 0:
        return data, {key: [key] for key in data}
    frames = data.get("file_frames") or []
    frame = frames[k - 1] if k - 1 < len(frames) else {}
    if not isinstance(frame, dict):
        return {}, {}
    own = {key: ["file_frames", k - 1, key] for key in frame}
    if frame.get("frame_inherit") and depth < 32:
        parent = frame.get("frame_parent", 0)
        parent = parent if isinstance(parent, int) and 0 <= parent <= len(frames) and parent != k else 0
        base, sources = _frame_with_sources(data, parent, depth + 1)
        return {**base, **frame}, {**sources, **own}
    return frame, own


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_index(x, n: int) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and 0 <= x < n


def _is_edge(e, n: int) -> bool:
    return isinstance(e, list) and len(e) == 2 and all(_is_index(v, n) for v in e) and e[0] != e[1]


def _face_message(face, n_vertices: int) -> str | None:
    if not isinstance(face, list) or len(face) < 3:
        return f"a face is a list of at least 3 vertex indices, got {_short(face)}"
    bad = [v for v in face if not _is_index(v, n_vertices)]
    if bad:
        return f"vertex index {_short(bad[0])} is not a vertex (indices 0..{n_vertices - 1})"
    if len(set(face)) != len(face):
        return f"face {face} lists a vertex twice"
    return None


def _short(value: Any, limit: int = 40) -> str:
    text = json.dumps(value) if not isinstance(value, float) or np.isfinite(value) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _signed_areas(xy: np.ndarray, faces) -> np.ndarray:
    """Signed face areas of faces already checked (vertex indices valid, no repeats), either orientation."""
    return CreasePattern(xy, faces).signed_areas


def _total_signed_area(xy: np.ndarray, faces) -> float:
    return float(_signed_areas(xy, faces).sum())


def _mixed_orientation(xy: np.ndarray, faces) -> bool:
    areas = _signed_areas(xy, faces)
    return bool((areas > 0).any() and (areas < 0).any())


def _looks_flat(coords) -> bool:
    try:
        xyz = np.array(coords, dtype=float)
    except (TypeError, ValueError):
        return False
    if xyz.ndim != 2 or xyz.shape[1] not in (2, 3) or len(xyz) < 3:
        return False
    if xyz.shape[1] == 2:
        return True
    span = float(np.linalg.norm(np.ptp(xyz, axis=0))) or 1.0
    s = np.linalg.svd(xyz - xyz.mean(axis=0), compute_uv=False)
    return bool(s[2] <= PLANAR * span * np.sqrt(len(xyz)))


class JsonLocator:
    """Line and column of a value inside JSON text, found by a JSON path like ["faces_vertices", 3].

    Only used when there is an error to report, so it scans the text instead of keeping positions.
    """

    def __init__(self, text: str):
        self.text = text
        self.decoder = json.JSONDecoder()

    def locate(self, json_path) -> tuple[int | None, int | None]:
        offset = self.offset(list(json_path))
        if offset is None:
            return (None, None) if json_path else (1, 1)
        return line_column(self.text, offset)

    def offset(self, json_path) -> int | None:
        pos = self._skip_ws(0)
        try:
            for part in json_path:
                found = self._member(pos, part) if isinstance(part, str) else self._element(pos, part)
                if found is None:
                    return None
                pos = found
        except (ValueError, IndexError):
            return None
        return pos

    def _skip_ws(self, pos: int) -> int:
        while pos < len(self.text) and self.text[pos] in " \t\r\n":
            pos += 1
        return pos

    def _member(self, pos: int, key: str) -> int | None:
        if self.text[pos] != "{":
            return None
        pos = self._skip_ws(pos + 1)
        while self.text[pos] == '"':
            name, pos = json.decoder.scanstring(self.text, pos + 1)
            pos = self._skip_ws(self._skip_ws(pos) + 1)  # past ':'
            if name == key:
                return pos
            _, pos = self.decoder.raw_decode(self.text, pos)
            pos = self._skip_ws(pos)
            if self.text[pos] != ",":
                return None
            pos = self._skip_ws(pos + 1)
        return None

    def _element(self, pos: int, index: int) -> int | None:
        if self.text[pos] != "[":
            return None
        pos = self._skip_ws(pos + 1)
        for _ in range(index):
            _, pos = self.decoder.raw_decode(self.text, pos)
            pos = self._skip_ws(pos)
            if self.text[pos] != ",":
                return None
            pos = self._skip_ws(pos + 1)
        return pos if self.text[pos] != "]" else None


def resolve_fold_path(scene_path, fold: str) -> Path:
    """A `pattern: {fold: ...}` path, relative to the folder of the scene file."""
    p = Path(fold)
    return p if p.is_absolute() else Path(scene_path).parent / p
