"""SVG crease patterns in Origami Simulator's convention, read with svgelements.

Stroke colour gives the assignment: red mountain, blue valley, black boundary, yellow flat (facet)
crease, magenta undriven (unassigned, no target angle); green is a cut, which this project does not
fold (refused). A crease's target fold angle is its opacity (`opacity` times `stroke-opacity`,
and the colour's alpha) times 180 degrees, valley positive. Lines, polylines, polygons, paths
(straight segments) and rects are read, with their transforms applied by svgelements.

The segments become a planar graph: every segment is split where another crosses, touches or
overlaps it, points closer than SNAP times the sheet's size are one vertex, lines that end inside
a face (dangling) are dropped, and the faces are the graph's bounded regions (traced by turning
left at every vertex). A face that is not convex is cut into triangles by flat (F) creases, as
Origami Simulator triangulates its faces. The sheet is scaled to a longest side of 1 and y points
up (SVG's points down), so the drawing is seen from the sheet's top side as drawn.
"""
from __future__ import annotations

import io
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from origami_anim.errors import Problem, SceneError
from origami_anim.io.pattern_checks import pattern_problems
from origami_anim.io.yaml_source import read_text
from origami_anim.model.pattern import CreasePattern, PatternError, crease_key, crease_name, face_sides
from origami_anim.model.scene import KeyframeSpec, Scene

SNAP = 1e-3
"""Points closer than this times the sheet's size are one vertex (drawings keep 2 or 3 decimals)."""
COLOURS = {(1, 0, 0): "M", (0, 0, 1): "V", (0, 0, 0): "B", (1, 1, 0): "F", (1, 0, 1): "U", (0, 1, 0): "C"}
COLOUR_NAMES = "red mountain, blue valley, black boundary, yellow flat, magenta undriven, green cut"
SHAPES = {"SimpleLine": "line", "Line": "line", "Polyline": "polyline", "Polygon": "polygon", "Path": "path",
          "Rect": "rect"}
PRIORITY = {"B": 0, "M": 1, "V": 1, "F": 2, "U": 3}
"""Where two drawn lines overlap, the one with the lower number names the edge (the outline wins)."""


@dataclass(frozen=True)
class SvgImport:
    pattern: CreasePattern
    fold_angles: dict[str, float]  # degrees by crease name: the drawn creases' targets (M, V; F is 0)
    notes: tuple[str, ...]
    path: str

    def problem(self, field: str, message: str) -> Problem:
        return Problem(self.path, None, None, field, message)


@dataclass
class _Segments:
    starts: np.ndarray  # (S, 2)
    ends: np.ndarray  # (S, 2)
    assignment: list[str]
    opacity: np.ndarray  # (S,)


def read_svg(path) -> SvgImport:
    """Read an SVG crease pattern; raises SceneError with one located line per problem."""
    path = str(path)
    text = read_text(path)
    locations = _element_locations(text, path)
    segments = _segments(path, text, locations)
    pattern, angles, notes = _pattern(segments, Path(path).stem, path)
    return SvgImport(pattern, angles, tuple(notes), path)


def scene_from_svg(path) -> Scene:
    """An SVG as a scene of two keys: flat, then folded to the drawn target angles."""
    svg = read_svg(path)
    driven = {n: a for n, a in svg.fold_angles.items() if a != 0.0}
    if not driven:
        raise SceneError([Problem(str(path), None, None, "", "nothing to fold: no red (mountain) or blue (valley) "
                                  "line with a nonzero opacity; write a scene file with keyframes")])
    keys = (KeyframeSpec(name="flat", flat=True), KeyframeSpec(name="folded", fold_angles=svg.fold_angles))
    return Scene(name=svg.pattern.name, pattern=svg.pattern, keyframes=keys, source=Path(path))


# ----------------------------------------------------------------- reading
def _element_locations(text: str, path: str) -> dict[str, list[tuple[int, int]]]:
    """Line and column of every element, by tag, in document order (for located messages)."""
    found: dict[str, list[tuple[int, int]]] = {}
    parser = xml.parsers.expat.ParserCreate()

    def start(name, attributes):
        found.setdefault(name.rsplit(":", 1)[-1], []).append((parser.CurrentLineNumber, parser.CurrentColumnNumber + 1))

    parser.StartElementHandler = start
    try:
        parser.Parse(text.encode("utf-8"), True)
    except xml.parsers.expat.ExpatError as e:
        raise SceneError([Problem(path, e.lineno, e.offset + 1, "", f"not valid SVG (XML): "
                                  f"{xml.parsers.expat.ErrorString(e.code)}")]) from None
    return found


def _segments(path: str, text: str, locations) -> _Segments:
    from svgelements import SVG, Close, Line, Move, Path as SvgPath, Shape

    try:
        svg = SVG.parse(io.StringIO(text), reify=True)
    except Exception as e:  # svgelements raises many kinds on malformed input
        raise SceneError([Problem(path, None, None, "", f"cannot read the SVG: {e}")]) from None
    seen: dict[str, int] = {}
    problems, starts, ends, assignment, opacity = [], [], [], [], []
    for element in svg.elements():
        if not isinstance(element, Shape):
            continue
        tag = element.values.get("tag", type(element).__name__.lower()) if hasattr(element, "values") else ""
        tag = str(tag).rsplit("}", 1)[-1]
        k = seen[tag] = seen.get(tag, -1) + 1
        found = locations.get(tag, [])
        line, column = found[k] if k < len(found) else (None, None)
        where = lambda message: Problem(path, line, column, f"<{tag}>", message)  # noqa: E731
        if type(element).__name__ not in SHAPES:
            problems.append(where(f"<{tag}> is not read: crease lines are lines, polylines, polygons, paths or rects"))
            continue
        stroke = element.stroke
        if stroke is None or stroke.value is None or str(stroke) == "none":
            continue  # not drawn as a line (a filled background, say)
        letter = _assignment(stroke)
        if letter is None:
            problems.append(where(f"stroke {stroke.hex} is not a crease colour ({COLOUR_NAMES})"))
            continue
        if letter == "C":
            problems.append(where("a green line is a cut; origami-anim folds one uncut sheet, so cuts are not "
                                  "supported (draw the pieces as separate patterns)"))
            continue
        alpha = _opacity(element)
        for segment in SvgPath(element).segments():
            if isinstance(segment, (Move,)):
                continue
            if not isinstance(segment, (Line, Close)):
                problems.append(where(f"a curved segment ({type(segment).__name__}): crease lines are straight"))
                break
            if segment.start is None or segment.end is None:
                continue
            starts.append((segment.start.x, segment.start.y))
            ends.append((segment.end.x, segment.end.y))
            assignment.append(letter)
            opacity.append(alpha)
        if len(problems) >= 10:
            break
    if problems:
        raise SceneError(problems)
    if not starts:
        raise SceneError([Problem(path, None, None, "", f"no crease lines found ({COLOUR_NAMES} strokes)")])
    return _Segments(np.array(starts, float), np.array(ends, float), assignment, np.array(opacity, float))


def _assignment(colour) -> str | None:
    rgb = np.array([colour.red, colour.green, colour.blue]) / 255.0
    key = tuple(int(v) for v in np.round(rgb))
    if np.abs(rgb - key).max() > 0.25:  # a grey or an orange: not one of the convention's colours
        return None
    return COLOURS.get(key)


def _opacity(element) -> float:
    """`opacity` times `stroke-opacity` as written (the colour's own 8-bit alpha where there is none)."""
    values = element.values if hasattr(element, "values") else {}
    alpha = _number(values.get("opacity"), 1.0)
    stroke = _number(values.get("stroke-opacity"), None)
    return float(np.clip(alpha * (element.stroke.opacity if stroke is None else stroke), 0.0, 1.0))


def _number(text, default):
    try:
        return float(text) if text is not None else default
    except (TypeError, ValueError):
        return default


# ------------------------------------------------------------- planar graph
def _pattern(seg: _Segments, name: str, path: str):
    notes = []
    points = np.concatenate([seg.starts, seg.ends])
    span = np.ptp(points, axis=0)
    scale = float(span.max()) or 1.0
    origin = points.min(axis=0)
    a = (seg.starts - origin) / scale * [1, -1] + [0, span[1] / scale]  # y up, sheet in [0, 1]
    b = (seg.ends - origin) / scale * [1, -1] + [0, span[1] / scale]
    tol = SNAP * float(np.hypot(*span / scale))
    keep = np.linalg.norm(b - a, axis=1) > tol
    a, b, opacity = a[keep], b[keep], seg.opacity[keep]
    letters = [x for x, k in zip(seg.assignment, keep) if k]
    vertices, edges, edge_letter, edge_opacity = _split(a, b, letters, opacity, tol)
    edges, dropped = _drop_dangling(edges, len(vertices))
    if dropped:
        notes.append(f"{dropped} line piece(s) ending inside a face (dangling) dropped")
    faces = _faces(vertices, edges[:, :2])
    if not faces:
        raise SceneError([Problem(path, None, None, "", "the lines enclose no face; the sheet needs a closed outline")])
    used = np.zeros(len(vertices), bool)
    used[[v for f in faces for v in f]] = True
    vertices = vertices[used]
    renumber = np.full(len(used), -1)
    renumber[used] = np.arange(used.sum())
    faces = [tuple(int(renumber[v]) for v in f) for f in faces]
    edge_keys = [crease_key(int(renumber[i]), int(renumber[j])) for i, j, _ in edges]
    letter_of = {key: edge_letter[e] for key, (_, _, e) in zip(edge_keys, edges)}
    opacity_of = {key: edge_opacity[e] for key, (_, _, e) in zip(edge_keys, edges)}
    faces, added = _convex_faces(vertices, faces)
    if added:
        notes.append(f"{added} non-convex face(s) cut into triangles by flat creases")
        letter_of.update({key: "F" for key in face_sides(faces) if key not in letter_of})
    assignments = {k: v for k, v in letter_of.items() if v != "U"}
    try:
        pattern = CreasePattern(vertices, faces, assignments, name=name)
    except PatternError as e:
        raise SceneError([Problem(path, None, None, e.field, e.message)]) from None
    problems = [Problem(path, None, None, f, "the pattern the lines make: " + m) for f, m in pattern_problems(pattern)]
    if problems:
        raise SceneError(problems)
    angles = {}
    for (i, j), letter in zip(pattern.creases, pattern.crease_assignment):
        key = (int(i), int(j))
        if letter in ("M", "V"):
            angles[crease_name(*key)] = (180.0 if letter == "V" else -180.0) * opacity_of.get(key, 1.0)
        elif letter == "F":
            angles[crease_name(*key)] = 0.0
    notes.append(f"scaled by 1/{scale:g} to a longest side of 1, y up")
    return pattern, angles, notes


def _split(a, b, letters, opacity, tol):
    """Split every segment at every point where another crosses, touches or overlaps it."""
    s = len(a)
    d = b - a
    length = np.linalg.norm(d, axis=1)
    # crossing points of every pair (whole arrays; S is a few hundred lines at most in drawings)
    i, j = np.triu_indices(s, k=1)
    denom = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
    w = a[j] - a[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * d[j, 1] - w[:, 1] * d[j, 0]) / denom
        u = (w[:, 0] * d[i, 1] - w[:, 1] * d[i, 0]) / denom
    slack_i, slack_j = tol / length[i], tol / length[j]
    cross = (np.abs(denom) > 1e-12) & (t >= -slack_i) & (t <= 1 + slack_i) & (u >= -slack_j) & (u <= 1 + slack_j)
    cuts = [np.zeros(s), np.ones(s)]
    owners = [np.arange(s), np.arange(s)]
    cuts += [np.clip(t[cross], 0, 1), np.clip(u[cross], 0, 1)]
    owners += [i[cross], j[cross]]
    # endpoints lying on another segment (T-junctions and collinear overlaps)
    ends = np.concatenate([a, b])
    seg = np.repeat(np.arange(s)[None], len(ends), axis=0)  # (2S, S)
    rel = ends[:, None, :] - a[None]
    along = np.einsum("psk,sk->ps", rel, d) / length ** 2
    off = np.abs(rel[..., 0] * d[None, :, 1] - rel[..., 1] * d[None, :, 0]) / length
    on = (off <= tol) & (along > 0) & (along < 1)
    cuts.append(along[on])
    owners.append(seg[on])
    cuts, owners = np.concatenate(cuts), np.concatenate(owners)
    points = a[owners] + cuts[:, None] * d[owners]
    vertex = _cluster(points, tol)
    order = np.lexsort((cuts, owners))
    owners, vertex = owners[order], vertex[order]
    same = owners[1:] == owners[:-1]
    u_, v_ = vertex[:-1][same], vertex[1:][same]
    seg_of = owners[:-1][same]
    keep = u_ != v_
    u_, v_, seg_of = u_[keep], v_[keep], seg_of[keep]
    lo, hi = np.minimum(u_, v_), np.maximum(u_, v_)
    n_vertices = int(vertex.max()) + 1
    centres = np.zeros((n_vertices, 2))
    np.add.at(centres, vertex, points[order])
    centres /= np.bincount(vertex, minlength=n_vertices)[:, None]
    # one edge per vertex pair; where drawn lines overlap the outline names it, then M/V, then F, U
    rank = np.array([PRIORITY[letters[k]] for k in seg_of])
    pick = np.lexsort((rank, hi, lo))
    lo, hi, seg_of = lo[pick], hi[pick], seg_of[pick]
    first = np.concatenate([[True], (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])])
    lo, hi, seg_of = lo[first], hi[first], seg_of[first]
    edges = np.stack([lo, hi, np.arange(len(lo))], axis=1)
    edge_letter = [letters[k] for k in seg_of]
    return centres, edges, edge_letter, opacity[seg_of]


def _cluster(points: np.ndarray, tol: float) -> np.ndarray:
    """Vertex id of every point: points within tol of each other (chained) are one vertex."""
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
        coo_matrix((n, n))
    _, labels = connected_components(graph, directed=False)
    return labels


def _drop_dangling(edges: np.ndarray, n_vertices: int):
    dropped = 0
    while len(edges):
        degree = np.bincount(edges[:, :2].ravel(), minlength=n_vertices)
        loose = (degree[edges[:, 0]] == 1) | (degree[edges[:, 1]] == 1)
        if not loose.any():
            break
        dropped += int(loose.sum())
        edges = edges[~loose]
    return edges, dropped


def _faces(vertices: np.ndarray, edges: np.ndarray) -> list[tuple[int, ...]]:
    """The bounded faces of the planar graph, counter-clockwise (face on the left of each half-edge)."""
    tail = np.concatenate([edges[:, 0], edges[:, 1]])
    head = np.concatenate([edges[:, 1], edges[:, 0]])
    delta = vertices[head] - vertices[tail]
    angle = np.arctan2(delta[:, 1], delta[:, 0])
    order = np.lexsort((angle, tail))  # half-edges around each vertex, counter-clockwise
    position = np.empty_like(order)
    position[order] = np.arange(len(order))
    starts = np.searchsorted(tail[order], np.arange(len(vertices)))
    degree = np.bincount(tail, minlength=len(vertices))
    h = len(edges)
    twin = np.concatenate([np.arange(h) + h, np.arange(h)])
    # next of u->v: at v, the half-edge just clockwise of v->u
    t = twin
    rank = position[t] - starts[tail[t]]
    nxt = order[starts[tail[t]] + (rank - 1) % degree[tail[t]]]
    faces, seen = [], np.zeros(2 * h, bool)
    for start in range(2 * h):
        if seen[start]:
            continue
        loop, e = [], start
        while not seen[e]:
            seen[e] = True
            loop.append(e)
            e = nxt[e]
        face = tail[loop]
        xy = vertices[face]
        area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - xy[:, 1] * np.roll(xy[:, 0], -1))
        if area > 0 and len(set(face.tolist())) == len(face):
            faces.append(tuple(int(v) for v in face))
    return faces


def _convex_faces(vertices: np.ndarray, faces) -> tuple[list[tuple[int, ...]], int]:
    """Faces that turn inward somewhere, cut into triangles by ear clipping (flat creases between)."""
    out, cut = [], 0
    for face in faces:
        xy = vertices[list(face)]
        turns = _turns(xy)
        if (turns >= -1e-12).all():  # convex; a vertex on a straight side stays (its neighbour's corner)
            out.append(tuple(face))
            continue
        out += _ear_clip(list(face), vertices)
        cut += 1
    return out, cut


def _turns(xy: np.ndarray) -> np.ndarray:
    prev, nxt = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
    e1, e2 = xy - prev, nxt - xy
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    return cross / (np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1))


def _ear_clip(face: list[int], vertices: np.ndarray) -> list[tuple[int, ...]]:
    triangles = []
    ring = list(face)
    while len(ring) > 3:
        xy = vertices[ring]
        turns = _turns(xy)
        for k in range(len(ring)):
            if turns[k] <= 1e-12:
                continue
            p, q, r = (k - 1) % len(ring), k, (k + 1) % len(ring)
            others = [m for m in range(len(ring)) if m not in (p, q, r)]
            if not any(_inside(vertices[ring[m]], xy[p], xy[q], xy[r]) for m in others):
                triangles.append((ring[p], ring[q], ring[r]))
                del ring[q]
                break
        else:
            break  # no ear found (degenerate): leave the rest whole, the checks report it
    triangles.append(tuple(ring))
    return triangles


def _inside(point, a, b, c) -> bool:
    def side(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    return side(a, b, point) > 0 and side(b, c, point) > 0 and side(c, a, point) > 0
