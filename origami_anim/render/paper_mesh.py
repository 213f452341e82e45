"""The paper as triangles (no GL): two-sided faces, crease bands cut from the faces, and the
layer offsets that keep flat-folded layers apart in the depth buffer."""
from __future__ import annotations

import math
from dataclasses import dataclass

from typing import Sequence

import numpy as np

from origami_anim.model.kinematics import assignment_signs, crease_angles, face_normals, fold_sides
from origami_anim.model.pattern import CreasePattern

from origami_anim.io.face_orders import order_levels  # noqa: F401  (the stated order's levels; tests use it here)
from origami_anim.render.style import Style, _srgb


LAYER_OFFSET = 2e-3
"""How far a flat-folded layer sits from the one it is folded onto, in units of the sheet's size."""



# ------------------------------------------------------------------------------ geometry
LAYER_GROUP = 4
"""Frames whose layer offsets are solved together. The Cholesky solve takes its right-hand sides
in blocks of 4 columns with a tail of its own: groups of 4 frames (12 columns), counted from the
first frame that has a flat crease, put every column in the same place of a block as a solve of
every frame at once, so the offsets are the same numbers however many frames are solved at a time."""


def flatness(angles: np.ndarray) -> np.ndarray:
    """How flat each crease of angles (..., K) is folded: 0 up to 120 degrees, 1 from about 171 (no popping)."""
    t = np.clip((np.abs(angles) - 2 * math.pi / 3) / (math.pi / 3 - 0.15), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def layer_offsets(pattern: CreasePattern, normals: np.ndarray, angles: np.ndarray, sides: np.ndarray, lift: float) -> np.ndarray:
    """Per-face world offsets (N, F, 3) that stack the layers of flat folds apart (see module).

    Least squares over every crease of each frame: a crease folded flat asks its right face to sit
    `lift` onto the left face's side it folds to; any other crease asks the two to stay together.
    Where a cycle of creases cannot satisfy both, the mismatch is spread thinly instead of landing
    on one crease. Every crease enters every frame's system (only the targets change with the
    fold), so all frames share one matrix: it is factorised once (per pattern) and the frames with
    a flat crease are columns of multi-right-hand-side solves, LAYER_GROUP frames at a time.
    """
    flat = flatness(angles)
    offsets = np.zeros(normals.shape)
    folded = np.flatnonzero(flat.any(axis=1))  # frames with nothing flat have zero targets, so zero offsets
    for start in range(0, len(folded), LAYER_GROUP):
        frames = folded[start:start + LAYER_GROUP]
        offsets[frames] = grouped_offsets(pattern, normals[frames], flat[frames], sides[frames], lift)
    return offsets


def grouped_offsets(pattern: CreasePattern, normals: np.ndarray, flat: np.ndarray, sides: np.ndarray,
                    lift: float) -> np.ndarray:
    """`layer_offsets` (g, F, 3) of one group of frames with a flat crease (their normals (g, F, 3),
    flatness and sides (g, K)): one solve of 3 g right-hand sides."""
    left, right = pattern.crease_faces.T
    # Wanted o_right - o_left per crease, laid out (K, frames, 3) so the frames are columns.
    target = normals.transpose(1, 0, 2)[left]
    target *= (lift * flat * sides).T[..., None]
    incidence, solver = pattern.cached(("render", "crease laplacian"), _crease_system)
    rhs = np.ascontiguousarray(incidence @ target.reshape(len(left), -1))  # (F, frames x 3)
    del target
    solution = np.empty_like(rhs)
    solver.solve(rhs, solution)
    return solution.reshape(pattern.n_faces, -1, 3).transpose(1, 0, 2)


def _crease_system(pattern: CreasePattern):
    """The crease incidence and its Laplacian's Cholesky factor (made once per pattern)."""
    return _crease_incidence(pattern), _crease_laplacian_solver(pattern)


def _crease_incidence(pattern: CreasePattern):
    """Sparse (F, K): +1 at each crease's right face, -1 at its left face."""
    from scipy import sparse

    left, right = pattern.crease_faces.T
    k = np.arange(len(left))
    values = np.concatenate([np.ones(len(k)), -np.ones(len(k))])
    return sparse.csr_matrix((values, (np.concatenate([right, left]), np.concatenate([k, k]))),
                             shape=(pattern.n_faces, len(k)))


def _crease_laplacian_solver(pattern: CreasePattern):
    """Cholesky factor of the normal equations of sum |o_right - o_left - target|^2 over creases:
    the creases' graph Laplacian, plus a tiny diagonal that pins the free translation."""
    import cholespy
    from scipy import sparse

    incidence = _crease_incidence(pattern)
    system = (incidence @ incidence.T + 1e-6 * sparse.identity(pattern.n_faces)).tocsc()
    system.sort_indices()
    return cholespy.CholeskySolverD(pattern.n_faces, system.indptr, system.indices, system.data, cholespy.MatrixType.CSC)


@dataclass(frozen=True)
class _PaperMesh:
    """Everything about the drawn mesh that does not change per frame.

    Vertices per side: the inset corners Q (C), then for each corner c its edge band
    (P_c, P_next, Q_next, Q_c) (4C). Q_c = P_c + a_c (P_next - P_c) + b_c (P_prev - P_c).
    """

    a: np.ndarray  # (C, 1)
    b: np.ndarray  # (C, 1)
    next: np.ndarray  # (C,) next corner around its face
    prev: np.ndarray  # (C,) previous corner around its face
    band: np.ndarray  # (4C,) corner index of each band vertex's P or Q
    band_is_inner: np.ndarray  # (4C,) True where the band vertex is a Q
    vertex_face: np.ndarray  # (5C,) face of each vertex of one side
    albedo: np.ndarray  # (10C, 3) linear RGB, front side then back side
    indices: np.ndarray  # (2 (T + 2C), 3) triangles, front side then back side

    @staticmethod
    def build(pattern: CreasePattern, line_width: float, style: Style) -> "_PaperMesh":
        c = pattern.n_corners
        nxt, prev = pattern.next_corner, pattern.previous_corner
        xy = pattern.corner_xy
        is_crease = pattern.edge_face_count[pattern.edge_of_corner] == 2
        # Half the line on each face of a crease; the outline has one face, so it draws it whole.
        width_out = np.where(is_crease, 0.5, 1.0) * line_width  # band along edge c -> next
        d_out, d_in = xy[nxt] - xy, xy[prev] - xy
        len_out, len_in = np.linalg.norm(d_out, axis=1), np.linalg.norm(d_in, axis=1)
        sin = (d_out[:, 0] * d_in[:, 1] - d_out[:, 1] * d_in[:, 0]) / (len_out * len_in)
        # Thin bands on faces too small for them: at most 0.4 of the inradius (2 area / perimeter).
        inradius = 2 * pattern.areas / np.bincount(pattern.face_of_corner, len_out, minlength=pattern.n_faces)
        widest = np.maximum.reduceat(width_out, pattern.corner_offsets[:-1])
        width_out = width_out * np.minimum(1.0, 0.4 * inradius / widest)[pattern.face_of_corner]
        a = width_out[prev] / (sin * len_out)
        b = width_out / (sin * len_in)

        band = np.stack([np.arange(c), nxt, nxt, np.arange(c)], axis=1).ravel()
        band_is_inner = np.tile([False, False, True, True], c)
        vertex_face = np.concatenate([pattern.face_of_corner, np.repeat(pattern.face_of_corner, 4)])
        albedo = _PaperMesh._albedo(pattern, style)
        base = c + 4 * np.arange(c)[:, None]
        one_side = np.concatenate([pattern.triangles, base + [0, 1, 2], base + [0, 2, 3]])
        indices = np.concatenate([one_side, one_side[:, ::-1] + 5 * c])
        return _PaperMesh(a[:, None], b[:, None], nxt, prev, band, band_is_inner, vertex_face, albedo, indices)

    @staticmethod
    def _albedo(pattern: CreasePattern, style: Style) -> np.ndarray:
        crease = pattern.crease_of_corner
        palette = np.array([_srgb(style.crease_colour(a)) for a in pattern.crease_assignment] + [_srgb(style.boundary)])
        line = palette[np.where(crease >= 0, crease, len(palette) - 1)]  # (C, 3)
        band = np.repeat(line, 4, axis=0)
        c = pattern.n_corners
        sides = [np.concatenate([np.tile(_srgb(paper), (c, 1)), band]) for paper in (style.front, style.back)]
        return np.concatenate(sides) ** 2.2  # light adds in linear light

    def vertices(self, corners: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and normals (10C, 3) of both sides in one frame, from corners (C, 3), normals (F, 3)."""
        inner = corners + self.a * (corners[self.next] - corners) + self.b * (corners[self.prev] - corners)
        c = len(inner)
        positions = np.empty((10 * c, 3), dtype=np.float32)  # both sides, written in place (no float64 copies)
        positions[:c] = inner
        band = positions[c:5 * c]
        band[:] = corners[self.band]
        band[self.band_is_inner] = inner[self.band[self.band_is_inner]]
        positions[5 * c:] = positions[:5 * c]
        vertex_normals = np.empty((10 * c, 3))
        np.take(normals, self.vertex_face, axis=0, out=vertex_normals[:5 * c])
        np.negative(vertex_normals[:5 * c], out=vertex_normals[5 * c:])
        return positions, vertex_normals


@dataclass(frozen=True)
class Layers:
    """What the renderer knows of the layers beyond the geometry.

    `real`: per sequence, True where its layers already lie apart (the contact effect holds them
    about its thickness apart): drawn where they are, no offsets. `orders`: frame -> FOLD
    faceOrders triples (M, 3) [f, g, s] (s = +1: f above g, on the side g's normal points to; -1
    below; 0 unknown), the
    stated order of a flat stack at that frame (a key's `face_orders`), drawn in that order."""

    real: tuple[bool, ...] = ()
    orders: dict = None

    def is_real(self, sequence: int) -> bool:
        return sequence < len(self.real) and self.real[sequence]


def order_offsets(pattern: CreasePattern, normals: np.ndarray, face_orders: np.ndarray, lift: float) -> np.ndarray:
    """Per-face offsets (F, 3) of one frame that stack its faces `lift` apart in the stated order."""
    levels = order_levels(pattern.n_faces, face_orders, normals)
    reference = normals[int(np.asarray(face_orders).reshape(-1, 3)[0, 0])]
    return lift * (levels - levels.mean())[:, None] * reference


STACK_PARALLEL = math.cos(math.radians(15.0))
"""Faces within 15 degrees of parallel are layers of one flat stack (a stated order applies to them)."""


def _one_stack(normals: np.ndarray, triples) -> bool:
    """Whether the faces a stated order names lie as one flat stack (else crease offsets stay)."""
    faces = np.unique(np.asarray(triples, dtype=np.int64).reshape(-1, 3)[:, :2])
    return bool((np.abs(normals[faces] @ normals[faces[0]]) > STACK_PARALLEL).all())


class DrawnSequence:
    """One sequence as it is drawn, a frame at a time (`frame(i)`): its corners with flat layers
    lifted apart (by a stated order where `orders` gives one for the frame, not at all where the
    layers already lie apart: `real`) and its face normals.

    Nothing of every frame is kept but each crease's side (int8, (N, K)) and which frames have a
    flat crease: the corners come from the source, the normals and crease angles from them, and
    the offsets of LAYER_GROUP frames with a flat crease are solved together when one of them is
    drawn (the group last solved is kept: frames are drawn in order). The sides need the whole
    sequence (a flat fold takes its side from the nearest frame where it has one): they are found
    once, a few frames' corners at a time."""

    def __init__(self, pattern: CreasePattern, source, real: bool = False, orders: dict | None = None):
        self.pattern, self.source, self.real = pattern, source, real
        self.lift = LAYER_OFFSET * pattern.sheet_size
        n = source.n_frames
        self.orders = {f: t for f, t in (orders or {}).items() if 0 <= f < n and len(t)}
        self._group = (None, None)  # (index, offsets (g, F, 3)) of the group last solved
        self._block = (None, None)  # (index, (frames, corners, normals)) of the block last made
        if real:
            return
        angles = np.empty((n, pattern.n_creases))
        folded = np.zeros(n, dtype=bool)
        for frames, corners in source.chunks():
            # The unsided angles: the sides below take the sign only where a fold is not flat, and
            # flatness the size, so the drawn offsets are those of fold_angles_from_corners' angles.
            angles[frames] = crease_angles(pattern, corners, face_normals(pattern, corners))
            folded[frames] = flatness(angles[frames]).any(axis=1)
        self.sides = _sides_by_columns(angles, assignment_signs(pattern))
        self.folded = np.flatnonzero(folded)

    @property
    def n_frames(self) -> int:
        return self.source.n_frames

    @property
    def block_frames(self) -> int:
        """Frames made at once (`block`): a multiple of 4, the frames a render worker is given at a time."""
        return 4 * max(1, int(BLOCK_BYTES // (4 * 24 * max(self.pattern.n_corners, 1))))

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame i's drawn corners (C, 3) and its faces' normals (F, 3)."""
        frames, corners, normals = self.block(i // self.block_frames)
        return corners[i - frames.start], normals[i - frames.start]

    def block(self, b: int) -> tuple[slice, np.ndarray, np.ndarray]:
        """Block b of `block_frames` frames: (its frames, their drawn corners (n, C, 3), normals (n, F, 3)),
        made as whole arrays (the block last made is kept: frames are drawn in order)."""
        if self._block[0] != b:
            self._block = (None, None)
            frames = slice(b * self.block_frames, min((b + 1) * self.block_frames, self.n_frames))
            corners = self.source.corners(frames)
            normals = face_normals(self.pattern, corners)
            if not self.real:
                offsets = np.stack([self._offsets(i, normals[k]) for k, i in enumerate(range(frames.start, frames.stop))])
                corners = corners + offsets[:, self.pattern.face_of_corner]
            self._block = (b, (frames, corners, normals))
        return self._block[1]

    def blocks(self):
        """Every block in turn (`block`)."""
        return (self.block(b) for b in range(-(-self.n_frames // self.block_frames)))

    def _offsets(self, i: int, normals: np.ndarray) -> np.ndarray:
        triples = self.orders.get(i)
        if triples is not None and _one_stack(normals, triples):
            return order_offsets(self.pattern, normals, triples, self.lift)
        at = int(np.searchsorted(self.folded, i))
        if at == len(self.folded) or self.folded[at] != i:
            return np.zeros((self.pattern.n_faces, 3))
        group = at // LAYER_GROUP
        if self._group[0] != group:
            frames = self.folded[group * LAYER_GROUP:(group + 1) * LAYER_GROUP]
            corners = self.source.corners(frames)
            frame_normals = face_normals(self.pattern, corners)
            flat = flatness(crease_angles(self.pattern, corners, frame_normals))
            self._group = (group, grouped_offsets(self.pattern, frame_normals, flat, self.sides[frames].astype(float),
                                                  self.lift))
        return self._group[1][at - group * LAYER_GROUP]

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("_group", "_block")}  # a worker makes its own

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._group = self._block = (None, None)


BLOCK_BYTES = 4e6
"""About this much of corners made at once when frames are drawn (4 frames at 10,000 faces; every
frame at once for a small pattern): whole arrays, not a frame's many small calls."""

SIDE_COLUMNS = 2048
"""Creases whose sides are found at once (each crease's column along the frames is independent)."""


def _sides_by_columns(angles: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """`fold_sides(angles, hint)` as int8 (N, K), a block of creases at a time (its temporaries are a block's)."""
    sides = np.empty(angles.shape, dtype=np.int8)
    for k in range(0, angles.shape[1], SIDE_COLUMNS):
        block = slice(k, k + SIDE_COLUMNS)
        sides[:, block] = fold_sides(angles[:, block], hint[block])
    return sides


def _prepare(pattern: CreasePattern, sequences: Sequence, layers: Layers | None = None) -> list[DrawnSequence]:
    """Per sequence (a `frames.CornerSource` or corners (N, C, 3)): how it is drawn (`DrawnSequence`)."""
    from origami_anim.render.frames import CornerSource

    layers = layers or Layers()
    return [DrawnSequence(pattern, CornerSource.of(pattern, s), layers.is_real(k), layers.orders)
            for k, s in enumerate(sequences)]
