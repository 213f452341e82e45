"""The previous formulation of `render.paper_mesh.layer_offsets`: one sparse system over every face of
every frame (N x F unknowns), solved once. tests/test_render.py checks the current one (the per-frame
matrix factorised once, all frames as right-hand sides) against it; benchmarks/layer_offsets.py times
the two side by side."""
import math

import numpy as np


def block_diagonal_layer_offsets(pattern, normals, angles, sides, lift):
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    n, f = normals.shape[:2]
    t = np.clip((np.abs(angles) - 2 * math.pi / 3) / (math.pi / 3 - 0.15), 0.0, 1.0)
    flatness = t * t * (3 - 2 * t)
    if n == 0 or not flatness.any():
        return np.zeros(normals.shape)
    left, right = pattern.crease_faces.T
    frame = (np.arange(n) * f)[:, None]
    li, ri = (frame + left).ravel(), (frame + right).ravel()
    target = ((lift * flatness * sides)[..., None] * normals[:, left]).reshape(-1, 3)
    size, ones = n * f, np.ones(len(li))
    laplacian = sparse.coo_matrix((np.concatenate([ones, ones, -ones, -ones]),
                                   (np.concatenate([li, ri, li, ri]), np.concatenate([li, ri, ri, li]))), shape=(size, size))
    system = (laplacian + 1e-6 * sparse.identity(size)).tocsc()
    rhs = np.stack([np.bincount(ri, target[:, k], size) - np.bincount(li, target[:, k], size) for k in range(3)], axis=1)
    return np.asarray(spsolve(system, rhs)).reshape(n, f, 3)
