"""The compiled penetration pass against a brute-force reference (every face pair, every triangle
pair, whole-array numpy: tests/penetration_reference.py), on random and on real frames."""
import numpy as np
import pytest

import origami_anim.metrics.penetration as module
from origami_anim.metrics import broad_phase
from origami_anim import correct
from origami_anim.interpolation import interpolate
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.penetration import penetration
from origami_anim.model import generators as gen
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.scene import Correction
from penetration_reference import reference_offending

PROJECTION = Correction.from_flat(solver="projection", iterations=10, carry=False)


def assert_matches_reference(pattern, corners, min_pairs: int):
    result = penetration(pattern, corners)
    expected = reference_offending(pattern, corners)
    assert len(expected) >= min_pairs  # the frames have crossings to find (and candidates that are not)
    assert result.offending.tolist() == expected.tolist()
    assert result.pairs.sum() == len(expected)
    return result


def depth_reference(pattern, corners, rows) -> np.ndarray:
    """depth = min(d_a, d_b) of the module docstring, pair by pair, in plain numpy."""
    out = []
    for frame, a, b in rows:
        ring = {f: corners[frame, pattern.corner_offsets[f]:pattern.corner_offsets[f + 1]] for f in (a, b)}

        def reach(f, other):
            p = ring[other]
            normal = sum(np.cross(p[k] - p[0], p[k + 1] - p[0]) for k in range(1, len(p) - 1))
            s = (ring[f] - p.mean(axis=0)) @ (normal / np.linalg.norm(normal))
            return min(max(s.max(), 0), max(-s.min(), 0))

        out.append(min(reach(a, b), reach(b, a)))
    return np.array(out)


def random_folded(pattern, angles, frames: int, distance: float, angle: float, seed: int) -> np.ndarray:
    poses = gen.folded_poses(pattern, np.repeat(angles[None], frames, axis=0))
    return gen.perturbed(poses, distance, angle, seed).corners(pattern)


@pytest.mark.parametrize("all_pairs_max, sorted_rows", [(module.ALL_PAIRS_MAX_FACES, 4), (0, 4), (0, 0)])
def test_random_soup_of_triangles(monkeypatch, all_pairs_max, sorted_rows):
    # every corner anywhere in a small box: faces of a triangulated grid crossing each other every way
    # (sorted_rows 0: each frame's crossings put in order by the sort, not by buckets)
    monkeypatch.setattr(module, "ALL_PAIRS_MAX_FACES", all_pairs_max)
    monkeypatch.setattr(module, "SORTED_ROWS_PER_FACE", sorted_rows)
    pattern = gen.square_grid(3, 3, diagonals=True)
    corners = np.random.default_rng(3).uniform(0, 1, size=(6, pattern.n_corners, 3))
    result = assert_matches_reference(pattern, corners, min_pairs=100)
    assert np.allclose(result.pair_depth, depth_reference(pattern, corners, result.offending), rtol=0, atol=1e-12)


@pytest.mark.parametrize("family", ["miura-ori", "square grid"])
def test_randomly_moved_faces_of_a_folded_sheet(family):
    if family == "miura-ori":
        pattern = gen.miura_ori(8, 8)
        angles = gen.miura_fold_angles(pattern, 2.0)
    else:
        pattern = gen.square_grid(8, 8)
        angles = gen.grid_pleat_angles(pattern, 2.6, 0)
    corners = random_folded(pattern, angles, frames=4, distance=0.2, angle=0.4, seed=5)
    result = assert_matches_reference(pattern, corners, min_pairs=20)
    assert np.allclose(result.pair_depth, depth_reference(pattern, corners, result.offending), rtol=0, atol=1e-12)


@pytest.mark.parametrize("leaf_faces", [broad_phase.LEAF_FACES, 1, 64])
def test_mid_fold_inbetweens_raw_and_corrected(monkeypatch, leaf_faces):
    # benchmarks/measure.py's frames, smaller: Miura-ori in-betweens off its rigid motion; leaves of
    # the face hierarchy of one face, of a few, and the whole sheet in one leaf
    monkeypatch.setattr(broad_phase, "LEAF_FACES", leaf_faces)
    pattern = gen.miura_ori(10, 10)
    keys = [gen.miura_fold_angles(pattern, 0.3), gen.miura_fold_angles(pattern, 2.4)]
    scene = gen.fold_scene(pattern, keys, inbetweens=4, correction=PROJECTION)
    raw = interpolate(scene, resolve_keyframes(scene))
    assert_matches_reference(pattern, raw.corners(pattern), min_pairs=50)
    assert_matches_reference(pattern, correct(scene, raw, PROJECTION).corners, min_pairs=50)


def test_flat_folded_stack_is_contact_and_a_strip_swung_through_it_is_not():
    # a strip pleated flat (coplanar layers: contact); opened by a degree (layers fanned out in their
    # order) with its first crease swung the wrong way, that strip crosses the four beyond its neighbour
    pattern = gen.square_grid(6, 1)
    corners = gen.folded_poses(pattern, gen.grid_pleat_angles(pattern, np.pi, 0)).corners(pattern)
    assert penetration(pattern, corners).offending.tolist() == reference_offending(pattern, corners).tolist() == []
    opened = gen.grid_pleat_angles(pattern, np.radians(179), 0)
    swung = gen.folded_poses(pattern, np.where(np.arange(pattern.n_creases) == 0, np.radians(-150), opened))
    result = assert_matches_reference(pattern, swung.corners(pattern), min_pairs=4)
    assert result.offending.tolist() == [[0, 0, 2], [0, 0, 3], [0, 0, 4], [0, 0, 5]]


def test_petal_fold_scene_raw_and_corrected(monkeypatch):
    scene = load_scene("keyframes/petal_fold.yaml")
    pattern, raw = scene.pattern, interpolate(scene, resolve_keyframes(scene))
    corrected = correct(scene, raw, PROJECTION).corners
    for all_pairs_max in (module.ALL_PAIRS_MAX_FACES, 0):
        monkeypatch.setattr(module, "ALL_PAIRS_MAX_FACES", all_pairs_max)
        assert_matches_reference(pattern, raw.corners(pattern), min_pairs=100)
        assert_matches_reference(pattern, corrected, min_pairs=100)

