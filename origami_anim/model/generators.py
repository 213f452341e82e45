"""Crease patterns made by program, with their rigid folding motions: test patterns at any size.

- `miura_ori(nx, ny)`: nx x ny parallelograms, one degree of freedom; `miura_fold_angles` gives
  every crease's angle for the zigzag creases' fold angle rho, exactly on the rigid motion
  (every vertex closes, gap ~1e-15, from flat at rho = 0 to flat-folded at rho = pi).
- `square_grid(nx, ny)`: unit cells, optionally cut by diagonals; `grid_pleat_angles` folds the
  lines of one family as an accordion (rigid too).
- `fold_keyframe`, `fold_scene`, `miura_scene`, `grid_scene`: keyframes and scenes for them;
  `folded_poses` and `perturbed` give exact and disturbed poses for correction benchmarks.

Everything is built as whole arrays; a 10,000-face pattern takes a fraction of a second.
Angles are radians here (degrees only in the keyframes, as in files).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses, quat_from_rotvec, quat_multiply
from origami_anim.model.scene import AnimationSettings, Correction, KeyframeSpec, Scene

SIGN_ASSIGNMENT = np.array(["M", "F", "V"])  # indexed by sign + 1


# ------------------------------------------------------------------- Miura-ori
def miura_ori(nx: int, ny: int, width: float = 1.0, side: float = 1.0, sector_angle: float = np.pi / 3,
              name: str | None = None) -> CreasePattern:
    """A Miura-ori of nx x ny parallelograms: sides `width` (along x) and `side` at `sector_angle` (radians).

    Rows of parallelograms lean alternately right and left, so the creases across y zigzag and
    those along x are straight lines. Assignments follow the rigid motion of `miura_fold_angles`:
    each zigzag line is one valley or mountain, alternating; the straight lines change at every
    vertex (3 to 1 at each vertex, as Maekawa requires).
    """
    _check_counts(nx, ny)
    if not 0 < sector_angle < np.pi / 2:
        raise ValueError(f"sector_angle: {sector_angle!r} must lie strictly between 0 and pi/2 radians")
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1))  # vertex v = j * (nx + 1) + i
    x = i * width + (j % 2) * side * np.cos(sector_angle)
    y = j * side * np.sin(sector_angle)
    vertices = np.stack([x.ravel(), y.ravel()], axis=1).astype(float)
    faces = _quad_faces(nx, ny)
    # Fold signs on the rigid motion (see miura_fold_angles): zigzag column i has (-1)^i, the
    # straight segment from (i, j) to (i + 1, j) has (-1)^(i + j + 1).
    zi, zj = np.meshgrid(np.arange(1, nx), np.arange(ny))
    hi, hj = np.meshgrid(np.arange(nx), np.arange(1, ny))
    zigzag = np.stack([_vid(zi, zj, nx), _vid(zi, zj + 1, nx)], axis=-1).reshape(-1, 2)
    straight = np.stack([_vid(hi, hj, nx), _vid(hi + 1, hj, nx)], axis=-1).reshape(-1, 2)
    signs = np.concatenate([(-1.0) ** zi.ravel(), (-1.0) ** (hi + hj + 1).ravel()])
    assignments = _assignments(np.concatenate([zigzag, straight]), signs)
    return CreasePattern(vertices, _tuples(faces), assignments, name or f"miura-ori {nx}x{ny}")


def miura_fold_angles(pattern: CreasePattern, rho) -> np.ndarray:
    """Fold angles of a `miura_ori` pattern, (K,) for a scalar rho or (N, K) for (N,) values.

    rho (radians, 0..pi) is the magnitude of every zigzag crease's angle. At each degree-4
    vertex the two zigzag creases share that angle, the two straight ones have opposite angles
    of magnitude rho_s with tan(rho_s / 2) = cos(alpha) tan(rho / 2), alpha the sector angle
    between the straight line and the zigzag. Read from the pattern itself: the straight
    creases are those along x, signs come from the assignments.
    """
    rho = np.asarray(rho, dtype=float)
    d = _crease_directions(pattern)
    straight = np.abs(d[:, 1]) < 1e-12
    cos_alpha = float(np.abs(d[~straight, 0]).max(initial=0.0))
    rho_s = 2.0 * np.arctan(cos_alpha * np.tan(0.5 * rho))
    magnitude = np.where(straight, rho_s[..., None], rho[..., None])
    return magnitude * kinematics.assignment_signs(pattern)


# ----------------------------------------------------------------- square grid
def square_grid(nx: int, ny: int, diagonals: bool = False, name: str | None = None) -> CreasePattern:
    """nx x ny unit squares (triangulated along the (i, j)-(i + 1, j + 1) diagonal if asked).

    Grid lines alternate valley and mountain in both families (x = 1 valley, x = 2 mountain, ...,
    likewise in y), so either family folds as an accordion (`grid_pleat_angles`); diagonals are
    flat (F).
    """
    _check_counts(nx, ny)
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1))
    vertices = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    quads = _quad_faces(nx, ny)
    faces = quads if not diagonals else np.stack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    vi, vj = np.meshgrid(np.arange(1, nx), np.arange(ny))  # lines x = i
    hi, hj = np.meshgrid(np.arange(nx), np.arange(1, ny))  # lines y = j
    vertical = np.stack([_vid(vi, vj, nx), _vid(vi, vj + 1, nx)], axis=-1).reshape(-1, 2)
    horizontal = np.stack([_vid(hi, hj, nx), _vid(hi + 1, hj, nx)], axis=-1).reshape(-1, 2)
    lines = np.concatenate([vertical, horizontal])
    signs = np.concatenate([-((-1.0) ** vi.ravel()), -((-1.0) ** hj.ravel())])
    if diagonals:
        lines = np.concatenate([lines, quads[:, [0, 2]]])
        signs = np.concatenate([signs, np.zeros(len(quads))])
    kind = "triangulated grid" if diagonals else "square grid"
    return CreasePattern(vertices, _tuples(faces), _assignments(lines, signs), name or f"{kind} {nx}x{ny}")


def grid_pleat_angles(pattern: CreasePattern, rho, axis: int = 0) -> np.ndarray:
    """A `square_grid` folded as an accordion: the lines across `axis` (0: lines x = const) by
    +-rho after their assignment, every other crease flat; (K,) or (N, K) like `miura_fold_angles`."""
    rho = np.asarray(rho, dtype=float)
    d = _crease_directions(pattern)
    across = np.abs(d[:, axis]) < 1e-12  # lines x = const run along y
    return rho[..., None] * np.where(across, kinematics.assignment_signs(pattern), 0.0)



def mid_fold_keys(family: str, n: int) -> tuple[CreasePattern, list[np.ndarray]]:
    """The benchmarks' `mid-fold` case: an n x n pattern and two keys whose in-betweens by fold angles
    leave the rigid motion. "miura"/"miura-ori": two states of the Miura-ori's rigid motion (linear
    fold angles leave it); "grid": pleated along x, then along y (in between, both half folded)."""
    if family in ("miura", "miura-ori"):
        pattern = miura_ori(n, n)
        return pattern, [miura_fold_angles(pattern, 0.3), miura_fold_angles(pattern, 2.4)]
    pattern = square_grid(n, n)
    return pattern, [grid_pleat_angles(pattern, 1.5, 0), grid_pleat_angles(pattern, 1.5, 1)]

# --------------------------------------------------------------- poses, scenes
def center_face(pattern: CreasePattern) -> int:
    """The face nearest the middle of the sheet: as a root it keeps the spanning tree shallow."""
    middle = 0.5 * (pattern.vertices.min(axis=0) + pattern.vertices.max(axis=0))
    return int(np.argmin(np.linalg.norm(pattern.centroids - middle, axis=1)))


def folded_poses(pattern: CreasePattern, angles: np.ndarray, root: int | None = None) -> Poses:
    """Poses of fold angles (K,) or (N, K) by forward kinematics, the root face flat in place."""
    return kinematics.forward(pattern, angles, center_face(pattern) if root is None else root)


def perturbed(poses: Poses, distance: float, angle: float, seed: int = 0) -> Poses:
    """Every face moved by a random vector of length `distance` and turned by `angle` radians
    about a random axis: open hinges of a known size, for correction benchmarks."""
    rng = np.random.default_rng(seed)
    shape = poses.pos.shape
    move = _random_unit(rng, shape) * distance
    turn = quat_from_rotvec(_random_unit(rng, shape) * angle)
    return Poses(quat_multiply(turn, poses.rot), poses.pos + move)


def fold_keyframe(pattern: CreasePattern, angles: np.ndarray, name: str = "", root: int | None = None) -> KeyframeSpec:
    """A keyframe giving every crease's angle (radians in, degrees stored, as in scene files)."""
    degrees = np.degrees(np.asarray(angles, dtype=float)).tolist()
    return KeyframeSpec(name=name, fold_angles=dict(zip(pattern.crease_names, degrees)),
                        root=center_face(pattern) if root is None else root)


def fold_scene(pattern: CreasePattern, key_angles: Sequence[np.ndarray], inbetweens: int = 60,
               interpolation: str = "fold-angles", correction: Correction | None = None,
               name: str | None = None) -> Scene:
    """A scene whose keys are the given fold-angle sets (radians), all from the central face."""
    root = center_face(pattern)
    keys = tuple(fold_keyframe(pattern, a, f"key {k}", root) for k, a in enumerate(key_angles))
    return Scene(name or pattern.name, pattern, keys, AnimationSettings(inbetweens=inbetweens, interpolation=interpolation),
                 correction or Correction())


def miura_scene(nx: int, ny: int, rhos: Sequence[float] = (0.0, 0.5 * np.pi, 0.9 * np.pi), **scene_options) -> Scene:
    """A Miura-ori folding through keys on its rigid motion (zigzag angles `rhos`, radians).

    Interpolating the fold angles linearly between keys leaves the rigid motion (rho_s is not
    linear in rho), so the in-betweens have open hinges where the spanning tree does not reach.
    """
    pattern = miura_ori(nx, ny)
    return fold_scene(pattern, [miura_fold_angles(pattern, r) for r in rhos], **scene_options)


def grid_scene(nx: int, ny: int, diagonals: bool = False, rho: float = 0.5 * np.pi, **scene_options) -> Scene:
    """A square grid pleated along x to `rho`, then along y (unfolding x): in-betweens open hinges."""
    pattern = square_grid(nx, ny, diagonals)
    keys = [np.zeros(pattern.n_creases), grid_pleat_angles(pattern, rho, 0), grid_pleat_angles(pattern, rho, 1)]
    return fold_scene(pattern, keys, **scene_options)


# ------------------------------------------------------------------ internals
def _check_counts(nx: int, ny: int) -> None:
    if int(nx) != nx or int(ny) != ny or nx < 1 or ny < 1:
        raise ValueError(f"nx, ny: need whole numbers of cells >= 1, got {nx!r}, {ny!r}")


def _vid(i: np.ndarray, j: np.ndarray, nx: int) -> np.ndarray:
    return j * (nx + 1) + i


def _quad_faces(nx: int, ny: int) -> np.ndarray:
    """Cells (i, j) as counter-clockwise vertex quadruples, row by row, (nx * ny, 4)."""
    i, j = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny)))
    return np.stack([_vid(i, j, nx), _vid(i + 1, j, nx), _vid(i + 1, j + 1, nx), _vid(i, j + 1, nx)], axis=1)


def _tuples(faces: np.ndarray) -> tuple[tuple[int, ...], ...]:
    return tuple(map(tuple, faces.tolist()))


def _assignments(creases: np.ndarray, signs: np.ndarray) -> dict[tuple[int, int], str]:
    letters = SIGN_ASSIGNMENT[np.sign(signs).astype(int) + 1]
    return dict(zip(map(tuple, np.sort(creases, axis=1).tolist()), letters.tolist()))


def _crease_directions(pattern: CreasePattern) -> np.ndarray:
    return kinematics.crease_axes(pattern)[0][:, :2]


def _random_unit(rng: np.random.Generator, shape) -> np.ndarray:
    v = rng.normal(size=shape)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
