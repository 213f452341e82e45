"""The face hierarchy's broad phase against every pair tested (`all_box_pairs`): the same pairs,
whatever the boxes, the leaves' size and how many pairs there are."""
import numpy as np
import pytest

from origami_anim.metrics import broad_phase
from origami_anim.metrics.broad_phase import all_box_pairs, box_pairs, face_tree
from origami_anim.model import generators as gen


def every_pair(lo, hi):
    pairs = all_box_pairs(np.ascontiguousarray(lo), np.ascontiguousarray(hi))
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def test_the_tree_holds_every_face_once_and_children_follow_their_parent():
    pattern = gen.miura_ori(9, 7)
    tree = face_tree(pattern, 3)
    assert sorted(tree.order.tolist()) == list(range(pattern.n_faces))
    inner = np.flatnonzero(tree.left >= 0)
    assert (tree.left[inner] > inner).all()
    assert (tree.first[tree.left[inner]] == tree.first[inner]).all()
    assert (tree.last[tree.left[inner] + 1] == tree.last[inner]).all()
    leaves = tree.left < 0
    assert (tree.last[leaves] - tree.first[leaves] <= 3).all() and (tree.last - tree.first)[leaves].sum() == pattern.n_faces
    assert face_tree(pattern, 3) is tree  # built once per pattern


@pytest.mark.parametrize("leaf_faces", [1, 4, 1000])
@pytest.mark.parametrize("spread", [0.3, 3.0, 10.0])
def test_random_boxes_of_a_sheet_meet_as_every_pair_tested(leaf_faces, spread):
    # each face's box moved anywhere within `spread` of its flat place: from a crumpled heap in
    # which most boxes meet (the pairs outgrow the walk's first buffer) to a scattered cloud
    pattern = gen.square_grid(12, 12)
    rng = np.random.default_rng(int(spread * 10) + leaf_faces)
    centre = np.column_stack([pattern.centroids, np.zeros(pattern.n_faces)]) * (spread / 12)
    centre += rng.normal(scale=0.3, size=centre.shape)
    size = rng.uniform(0.05, 0.6, size=centre.shape)
    lo, hi = centre - size, centre + size
    expected = every_pair(lo, hi)
    assert len(expected) > 0
    assert box_pairs(pattern, lo, hi, leaf_faces).tolist() == expected.tolist()


def test_folded_frames_and_touching_boxes():
    # a pleated grid folded flat: stacked faces' boxes coincide, neighbours' boxes touch at a face
    pattern = gen.square_grid(10, 10)
    corners = gen.folded_poses(pattern, gen.grid_pleat_angles(pattern, np.pi, 0)).corners(pattern)[0]
    ring = [corners[pattern.corner_offsets[f]:pattern.corner_offsets[f + 1]] for f in range(pattern.n_faces)]
    lo, hi = np.array([r.min(axis=0) for r in ring]), np.array([r.max(axis=0) for r in ring])
    expected = every_pair(lo, hi)
    assert len(expected) > 4 * pattern.n_faces  # many layers on each other
    for leaf_faces in (1, broad_phase.LEAF_FACES, 16):
        assert box_pairs(pattern, lo, hi, leaf_faces).tolist() == expected.tolist()


def test_one_face_and_two():
    one = gen.square_grid(1, 1)
    assert box_pairs(one, np.zeros((1, 3)), np.ones((1, 3))).tolist() == []
    two = gen.square_grid(2, 1)
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    assert box_pairs(two, lo, hi, 1).tolist() == [[0, 1]]
    assert box_pairs(two, lo + [[0, 0, 0], [2, 0, 0]], hi + [[0, 0, 0], [2, 0, 0]], 1).tolist() == []
