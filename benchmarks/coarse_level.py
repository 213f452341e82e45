"""Issue 12 target 2, an experiment: does a coarse level on the face graph take the projection
solver to <= 1 % of the gap in 10 iterations? (It does not; this script reproduces why.)

    .venv/bin/python benchmarks/coarse_level.py [--size 32] [--width 4] [--smooth 0 4]

The frames are benchmarks/scale.py's (`perturbed`, `mid-fold`, 8 frames, n x n cells). A coarse
step is one Gauss-Newton step of the gap energy E = sum_c |r_c - mean_v|^2 over a few rigid
motions: faces are aggregated into patches (the connected faces within `--width` x `--width`
squares of the flat sheet), each patch gets a small rotation and translation (6 numbers), and a
face moves by its patch's motion (`--smooth 0`) or by a blend of its neighbours' patches' motions
(`--smooth k`: k averaging passes over the face graph, smoothed aggregation, so the coarse space
holds smooth bends as well as patch-rigid moves). The step solves (P^T H P + lambda) d = -P^T g
(H, g: E's Gauss-Newton matrix and gradient over every face's motion, P the prolongation), then
turns every face by exp(theta) exactly; if E would rise the step halves, to nothing (the guard).
Printed: the worst gap left after 10 steps (share of the worst before, worst frame) for the
solver's 10 fine iterations, for fine and coarse steps alternating (5 + 5, the coarse ones counted
as iterations), and for coarse steps with one face a patch (a full Gauss-Newton step over the
faces' poses, what solver `newton` does), with their CPU ms per frame.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit
from scipy import sparse
from scipy.sparse import csgraph
from scipy.sparse.linalg import spsolve
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
import scale  # noqa: E402  (the same test frames as benchmarks/scale.py)

from origami_anim.metrics.gaps import gap_stats  # noqa: E402
from origami_anim.solvers import projection  # noqa: E402

MOMENTUM, ITERATIONS, REGULARISATION = 0.7, 10, 1e-8


def patches(pattern, width: float) -> tuple[int, np.ndarray]:
    """Faces grouped by `width` squares of the flat sheet, split into connected pieces."""
    cell = np.floor(pattern.centroids / width).astype(np.int64)
    key = cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]
    left, right = pattern.crease_faces.T
    same = key[left] == key[right]
    graph = sparse.coo_matrix((np.ones(same.sum()), (left[same], right[same])), shape=(pattern.n_faces,) * 2)
    return csgraph.connected_components(graph, directed=False)


def blend_weights(pattern, label: np.ndarray, n_patches: int, smooth: int) -> sparse.csr_matrix:
    """(F, P): each face's share of each patch's motion; rows sum to 1."""
    f = pattern.n_faces
    weights = sparse.csr_matrix((np.ones(f), (np.arange(f), label)), shape=(f, n_patches))
    left, right = pattern.crease_faces.T
    adjacency = sparse.coo_matrix((np.ones(2 * len(left)), (np.r_[left, right], np.r_[right, left])), shape=(f, f)).tocsr()
    averaging = sparse.identity(f) + sparse.diags(1.0 / np.maximum(adjacency.sum(axis=1).A1, 1)) @ adjacency
    for _ in range(smooth):
        weights = averaging @ weights
    return (sparse.diags(1.0 / weights.sum(axis=1).A1) @ weights).tocsr()


@njit(cache=True)
def _jacobian(r, centre):
    """d r / d (theta, t) of a point r moved by a rotation theta about `centre` and a translation t."""
    d = r - centre
    j = np.zeros((3, 6))
    j[0, 1], j[0, 2], j[1, 0], j[1, 2], j[2, 0], j[2, 1] = d[2], -d[1], -d[2], d[0], d[1], -d[0]
    j[0, 3] = j[1, 4] = j[2, 5] = 1.0
    return j


@njit(cache=True)
def _gauss_newton(r, means, starts, members, face_of_corner, centres, rows, cols, values, gradient):
    """E's Gauss-Newton matrix (COO, 6 x 6 blocks) and gradient over every face's motion about its
    centroid: a vertex with k copies adds (delta_ab - 1/k) J_a^T J_b for each pair of its copies."""
    n = 0
    gradient[:] = 0.0
    for v in range(len(starts) - 1):
        k = starts[v + 1] - starts[v]
        for a in range(starts[v], starts[v + 1]):
            ca = members[a]
            fa = face_of_corner[ca]
            ja = _jacobian(r[ca], centres[fa])
            gradient[6 * fa:6 * fa + 6] += ja.T @ (r[ca] - means[v])
            for b in range(starts[v], starts[v + 1]):
                cb = members[b]
                fb = face_of_corner[cb]
                block = ((1.0 if a == b else 0.0) - 1.0 / k) * (ja.T @ _jacobian(r[cb], centres[fb]))
                for i in range(6):
                    for j in range(6):
                        rows[n], cols[n], values[n] = 6 * fa + i, 6 * fb + j, block[i, j]
                        n += 1
    return n


def prolongation(weights: sparse.csr_matrix, centres: np.ndarray, origins: np.ndarray) -> sparse.csr_matrix:
    """(6F, 6P): patch p's motion (theta, t about its origin) seen at face f: theta, t + theta x (c_f - o_p)."""
    w = weights.tocoo()
    f, p, share = w.row, w.col, w.data
    d = centres[f] - origins[p]
    cross = np.zeros((len(f), 3, 3))  # -[d]x: theta -> theta x d
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 0] = d[:, 2], -d[:, 1], -d[:, 2]
    cross[:, 1, 2], cross[:, 2, 0], cross[:, 2, 1] = d[:, 0], d[:, 1], -d[:, 0]
    rows, cols, values = [], [], []
    for i in range(3):
        rows += [6 * f + i, 6 * f + 3 + i]
        cols += [6 * p + i, 6 * p + 3 + i]
        values += [share, share]
        for j in range(3):
            rows.append(6 * f + 3 + i)
            cols.append(6 * p + j)
            values.append(share * cross[:, i, j])
    shape = (6 * weights.shape[0], 6 * weights.shape[1])
    return sparse.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=shape)


def energy(pattern, corners: np.ndarray) -> float:
    means = np.zeros((pattern.n_vertices, 3))
    np.add.at(means, pattern.vertex_of_corner, corners)
    d = corners - means[pattern.vertex_of_corner] / pattern.copy_count[pattern.vertex_of_corner, None]
    return float(np.einsum("ci,ci->", d, d))


def face_corners(pattern, x: np.ndarray) -> np.ndarray:
    arrays, f = projection.ProjectionArrays.of(pattern), pattern.face_of_corner
    return x[f, 0:3] + arrays.lx[:, None] * x[f, 3:6] + arrays.ly[:, None] * x[f, 6:9]


def coarse_step(state, weights: sparse.csr_matrix, label: np.ndarray) -> None:
    """One guarded Gauss-Newton step over the coarse motions, every frame of `state` in turn."""
    pattern = state.pattern
    members = np.argsort(pattern.vertex_of_corner, kind="stable")
    starts = np.searchsorted(pattern.vertex_of_corner[members], np.arange(pattern.n_vertices + 1))
    size = int((pattern.copy_count ** 2).sum()) * 36
    rows, cols, values, gradient = np.empty(size, np.int64), np.empty(size, np.int64), np.empty(size), np.empty(6 * pattern.n_faces)
    every = state.corners()
    for n in range(state.n_frames):
        r, x = np.ascontiguousarray(every[n]), state.x[:, :, n]
        means = np.zeros((pattern.n_vertices, 3))
        np.add.at(means, pattern.vertex_of_corner, r)
        means /= pattern.copy_count[:, None]
        centres = np.ascontiguousarray(x[:, 0:3])
        k = _gauss_newton(r, means, starts, members, pattern.face_of_corner, centres, rows, cols, values, gradient)
        h = sparse.csr_matrix((values[:k], (rows[:k], cols[:k])), shape=(6 * pattern.n_faces,) * 2)
        origins = np.zeros((weights.shape[1], 3))
        np.add.at(origins, label, centres)
        origins /= np.bincount(label, minlength=weights.shape[1])[:, None]
        p = prolongation(weights, centres, origins)
        coarse = (p.T @ h @ p).tocsc()
        lam = REGULARISATION * coarse.diagonal().mean()
        motion = (p @ spsolve(coarse + lam * sparse.identity(coarse.shape[0], format="csc"), -(p.T @ gradient))).reshape(-1, 6)
        before = energy(pattern, r)
        for share in (1.0, 0.5, 0.25, 0.125):
            turn = Rotation.from_rotvec(share * motion[:, :3]).as_matrix()
            moved = np.concatenate([centres + share * motion[:, 3:], np.einsum("fij,fj->fi", turn, x[:, 3:6]),
                                    np.einsum("fij,fj->fi", turn, x[:, 6:9])], axis=1)
            if energy(pattern, face_corners(pattern, moved)) <= before:
                state.x[:, :, n] = moved
                break
    state._measure()  # the poses moved from outside: the fine steps' momentum starts again


def run(pattern, frames, schedule: str, weights=None, label=None) -> tuple[float, float]:
    """Worst gap left (share of the worst before, worst frame) and CPU ms per frame of a schedule of
    fine ("f") and coarse ("c") steps."""
    start = time.process_time()
    state = projection.ProjectionState(pattern, frames)
    for step in schedule:
        if step == "c":
            coarse_step(state, weights, label)
        else:
            projection.projection_step(state, momentum=MOMENTUM)
    ms = 1000.0 * (time.process_time() - start) / frames.n_frames
    before = gap_stats(pattern, frames.corners(pattern))[0]
    return float(np.max(gap_stats(pattern, state.corners())[0] / before)), ms


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=32, help="n x n cells (32: 1,024 faces)")
    parser.add_argument("--width", type=float, default=4.0, help="patch width in sheet units (a cell is about 1)")
    parser.add_argument("--smooth", type=int, nargs="+", default=[0, 4], help="averaging passes of the prolongation")
    args = parser.parse_args(argv)
    alternating = "fc" * (ITERATIONS // 2)
    for family in scale.SIZES:
        for case, make in (("perturbed", scale.perturbed_scene_and_frames), ("mid-fold", scale.mid_fold_scene_and_frames)):
            scene, frames = make(family, args.size)
            pattern = scene.pattern
            n_patches, label = patches(pattern, args.width)
            left, ms = run(pattern, frames, "f" * ITERATIONS)
            print(f"{family:12s} {case:10s} {pattern.n_faces:6d} faces: fine x {ITERATIONS} {100 * left:6.2f} % "
                  f"({ms:.1f} ms/frame)", flush=True)
            for smooth in args.smooth:
                weights = blend_weights(pattern, label, n_patches, smooth)
                left, ms = run(pattern, frames, alternating, weights, label)
                print(f"    {n_patches} patches, smooth {smooth}: fine + coarse alternating {100 * left:6.2f} % "
                      f"({ms:.0f} ms/frame)", flush=True)
            faces = np.arange(pattern.n_faces)
            left, ms = run(pattern, frames, "ccc", blend_weights(pattern, faces, pattern.n_faces, 0), faces)
            print(f"    one face a patch (Gauss-Newton over every pose), 3 coarse steps: {100 * left:6.2f} % "
                  f"({ms:.0f} ms/frame)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
