"""FOLD `faceOrders`: the stated layer order of a folded state, as [f, g, s] triples.

s = +1: face f lies above face g, on the side g's normal points to in the folded state; -1 below;
0 unknown (FOLD spec 1.1, "Layer information"). Read from a FOLD file (crease pattern or folded
form) for its folded pose, or given on a scene key (`face_orders:`); used as the renderer's layer
order at that key and, with contact, to stack a flat folded first key `thickness` apart
(`effects.contact.layered_start`). Normals here are each face's top side (local +z): where a reader
turned a face over (reversed its vertex order, mirrored the sheet), `along_top_sides` flips the s
of the triples measured along that face's file normal.
"""
from __future__ import annotations

import numpy as np

MAX_LISTED = 10


def face_order_problems(value, n_faces: int) -> tuple[np.ndarray | None, list[tuple[tuple, str]]]:
    """The triples (M, 3) of `value` and what is wrong with them: (place within the list, message)."""
    if not isinstance(value, (list, tuple)):
        return None, [((), f"expected a list of [f, g, s] triples, got {type(value).__name__}")]
    problems, rows = [], []
    for k, triple in enumerate(value):
        message = _triple_message(triple, n_faces)
        if message:
            problems.append(((k,), message))
            if len(problems) >= MAX_LISTED:
                break
        else:
            rows.append([int(x) for x in triple])
    if problems:
        return None, problems
    return np.array(rows, dtype=np.int64).reshape(-1, 3), []


def _triple_message(triple, n_faces: int) -> str | None:
    if not (isinstance(triple, (list, tuple)) and len(triple) == 3
            and all(isinstance(x, int) and not isinstance(x, bool) for x in triple)):
        return f"expected [f, g, s]: two face indices and s in -1, 0, 1, got {triple!r}"
    f, g, s = triple
    for x in (f, g):
        if not 0 <= x < n_faces:
            return f"face {x} does not exist (faces are 0..{n_faces - 1})"
    if f == g:
        return f"[{f}, {g}, {s}] orders a face against itself; give two different faces"
    if s not in (-1, 0, 1):
        return f"s must be -1 (f below g), 0 (unknown) or 1 (f above g, on g's normal side), got {s}"
    return None


def along_top_sides(orders: np.ndarray, flipped: np.ndarray) -> np.ndarray:
    """Triples measured along the file's face normals, restated along the faces' top sides:
    `flipped` (F,) is True where a face's top side is its file normal turned over."""
    out = np.array(orders, dtype=np.int64).reshape(-1, 3)
    out[:, 2] = np.where(np.asarray(flipped)[out[:, 1]], -out[:, 2], out[:, 2])
    return out


def order_levels(n_faces: int, face_orders: np.ndarray, normals: np.ndarray, reference=None) -> np.ndarray:
    """Each face's level (F,) in a flat stack along `reference` (default the first ordered face's normal), from FOLD
    faceOrders triples (M, 3): 0 at the bottom, one more per layer above (the longest chain of
    faces below it); faces the order does not name are level 0. ValueError on a cycle."""
    orders = np.asarray(face_orders, dtype=np.int64).reshape(-1, 3)
    levels = np.zeros(n_faces, dtype=np.int64)
    if not len(orders):
        return levels
    f, g, s = orders.T
    reference = normals[f[0]] if reference is None else np.asarray(reference, dtype=float)
    known = s != 0
    f, g, s = f[known], g[known], s[known]
    up = s * np.sign(normals[g] @ reference) > 0  # f above g along the reference normal (FOLD: s is along g's)
    lower, upper = np.where(up, g, f), np.where(up, f, g)
    for _ in range(n_faces + 1):  # a longest-path relaxation: at most F rounds without a cycle
        before = levels.copy()
        np.maximum.at(levels, upper, levels[lower] + 1)
        if np.array_equal(before, levels):
            return levels
    raise ValueError("faceOrders: the order has a cycle (a face above itself through others)")
