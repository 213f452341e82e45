"""The paper as triangles (no GL): two-sided faces, crease bands cut from the faces, and the
layer offsets that keep flat-folded layers apart in the depth buffer."""
from __future__ import annotations

import math
from dataclasses import dataclass

from typing import Sequence

import numpy as np

from origami_anim.model.kinematics import assignment_signs, face_normals, fold_angles_from_corners, fold_sides
from origami_anim.model.pattern import CreasePattern

from origami_anim.io.face_orders import order_levels  # noqa: F401  (the stated order's levels; tests use it here)
from origami_anim.render.style import Style, _srgb


LAYER_OFFSET = 2e-3
"""How far a flat-folded layer sits from the one it is folded onto, in units of the sheet's size."""



# ------------------------------------------------------------------------------ geometry
def layer_offsets(pattern: CreasePattern, normals: np.ndarray, angles: np.ndarray, sides: np.ndarray, lift: float) -> np.ndarray:
    """Per-face world offsets (N, F, 3) that stack the layers of flat folds apart (see module).

    Least squares over every crease of each frame: a crease folded flat asks its right face to sit
    `lift` onto the left face's side it folds to; any other crease asks the two to stay together.
    Where a cycle of creases cannot satisfy both, the mismatch is spread thinly instead of landing
    on one crease. Every crease enters every frame's system (only the targets change with the
    fold), so all frames share one matrix: it is factorised once and every frame with a flat
    crease is a column of one multi-right-hand-side solve.
    """
    n, f = normals.shape[:2]
    t = np.clip((np.abs(angles) - 2 * math.pi / 3) / (math.pi / 3 - 0.15), 0.0, 1.0)
    flatness = t * t * (3 - 2 * t)  # 0 up to 120 degrees, 1 from about 171: no popping
    offsets = np.zeros(normals.shape)
    folded = flatness.any(axis=1)  # frames with nothing flat have zero targets, so zero offsets
    if n == 0 or not folded.any():
        return offsets
    left, right = pattern.crease_faces.T
    # Wanted o_right - o_left per crease, laid out (K, frames, 3) so the frames are columns.
    target = normals[folded].transpose(1, 0, 2)[left]
    target *= (lift * flatness[folded] * sides[folded]).T[..., None]
    rhs = np.ascontiguousarray(_crease_incidence(pattern) @ target.reshape(len(left), -1))  # (F, frames x 3)
    del target
    solution = np.empty_like(rhs)
    _crease_laplacian_solver(pattern).solve(rhs, solution)
    offsets[folded] = solution.reshape(f, -1, 3).transpose(1, 0, 2)
    return offsets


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
        band = np.where(self.band_is_inner[:, None], inner[self.band], corners[self.band])
        positions = np.concatenate([inner, band])
        n = normals[self.vertex_face]
        return np.concatenate([positions, positions]).astype(np.float32), np.concatenate([n, -n])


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


def _prepare(pattern: CreasePattern, sequences: Sequence[np.ndarray],
             layers: Layers | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per sequence: corners with flat layers lifted apart (by a stated order where `layers` gives
    one, not at all where the layers already lie apart), and face normals."""
    lift = LAYER_OFFSET * pattern.sheet_size
    layers = layers or Layers()
    prepared = []
    for k, corners in enumerate(sequences):
        normals = face_normals(pattern, corners)
        if layers.is_real(k):
            prepared.append((corners, normals))
            continue
        angles = fold_angles_from_corners(pattern, corners, normals=normals)
        sides = fold_sides(angles, assignment_signs(pattern))
        offsets = layer_offsets(pattern, normals, angles, sides, lift)
        for frame, triples in (layers.orders or {}).items():
            if 0 <= frame < len(corners) and len(triples) and _one_stack(normals[frame], triples):
                offsets[frame] = order_offsets(pattern, normals[frame], triples, lift)
        prepared.append((corners + offsets[:, pattern.face_of_corner], normals))
    return prepared
