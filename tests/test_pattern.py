import numpy as np
import pytest

from origami_anim import CreasePattern
from origami_anim.model.pattern import PatternError


def test_valley_derived_arrays(valley_pattern):
    p = valley_pattern
    assert p.n_corners == 8
    assert p.crease_names == ("1-4",)
    assert np.allclose(p.areas, [0.5, 0.5])
    assert np.allclose(p.centroids, [[0.25, 0.5], [0.75, 0.5]])
    # face 0 (x < 0.5) runs 1 -> 4 and so lies on its left; face 1 runs 4 -> 1
    assert p.crease_faces.tolist() == [[0, 1]]
    assert np.allclose(p.masses.sum(), 1.0)
    assert len(p.copy_pairs) == 2  # vertices 1 and 4, two copies each


def test_inertia_of_a_square_lamina():
    p = CreasePattern([[0, 0], [2, 0], [2, 1], [0, 1]], [[0, 1, 2, 3]])
    i = p.inertia_body[0]
    m = 1.0
    assert np.isclose(i[0, 0], m * 1 / 12)  # about x: height 1
    assert np.isclose(i[1, 1], m * 4 / 12)  # about y: width 2
    assert np.isclose(i[2, 2], i[0, 0] + i[1, 1])
    assert np.isclose(i[0, 1], 0.0)


def test_spanning_tree_levels_cover_all_faces(petal_scene):
    p = petal_scene.pattern
    tree = p.spanning_tree(3)
    assert tree.order[0] == 3 and sorted(tree.order) == list(range(p.n_faces))
    assert sum(len(level) for level in tree.levels) == p.n_faces - 1
    assert len(tree.tree_creases) == p.n_faces - 1


def test_copy_pairs_of_petal(petal_scene):
    p = petal_scene.pattern
    counts = p.copy_count
    assert len(p.copy_pairs) == int((counts * (counts - 1) // 2).sum())
    i, j = p.copy_pairs.T
    assert (p.vertex_of_corner[i] == p.vertex_of_corner[j]).all()


def test_crease_corners_point_at_crease_ends(petal_scene):
    p = petal_scene.pattern
    ends = p.vertex_of_corner[p.crease_corners]  # (K, side, end)
    assert (ends[:, 0] == p.creases).all() and (ends[:, 1] == p.creases).all()


@pytest.mark.parametrize("faces, field", [([[0, 1]], "faces[0]"), ([[0, 1, 9]], "faces[0]"), ([[0, 1, 1]], "faces[0]"), ([], "faces")])
def test_bad_patterns_raise_with_field(faces, field):
    with pytest.raises(PatternError) as e:
        CreasePattern([[0, 0], [1, 0], [1, 1]], faces)
    assert e.value.field == field


def test_bad_assignment_is_named():
    with pytest.raises(PatternError, match="assignments"):
        CreasePattern([[0, 0], [1, 0], [1, 1]], [[0, 1, 2]], {(0, 1): "Q"})


TOPOLOGY_TABLES = ("previous_corner", "crease_of_corner", "face_corner_pairs", "face_corner_pair_lengths",
                   "own_copy_weight", "next_corner", "crease_corners", "copy_pairs")


def test_topology_tables_are_built_once_and_read_only(petal_scene):
    p = petal_scene.pattern
    for name in TOPOLOGY_TABLES:
        table = getattr(p, name)
        assert getattr(p, name) is table  # cached, not rebuilt
        with pytest.raises(ValueError):
            table[...] = 0
    corners, real = p.padded_face_corners
    assert not corners.flags.writeable and not real.flags.writeable
    assert (p.next_corner[p.previous_corner] == np.arange(p.n_corners)).all()
    with pytest.raises(AttributeError):  # still frozen to its users
        p.name = "other"


def test_crease_of_corner_and_padded_corners_agree_with_the_crease_and_face_tables(petal_scene):
    p = petal_scene.pattern
    k = p.crease_of_corner
    on_crease = np.flatnonzero(k >= 0)
    assert len(on_crease) == 2 * p.n_creases  # every crease runs along one side of each of its two faces
    assert set(np.unique(p.face_of_corner[on_crease] * p.n_creases + k[on_crease])) == {
        f * p.n_creases + c for c, pair in enumerate(p.crease_faces) for f in pair}
    corners, real = p.padded_face_corners
    assert (p.face_of_corner[corners] == np.arange(p.n_faces)[:, None]).all()
    assert (real.sum(axis=1) == p.face_sizes).all()
    i, j = p.face_corner_pairs.T
    assert np.allclose(p.face_corner_pair_lengths, np.linalg.norm(p.corner_xy[i] - p.corner_xy[j], axis=1))


def test_cached_builds_a_solver_table_once_per_key(valley_pattern):
    calls = []

    def build(pattern):
        calls.append(pattern)
        return np.arange(pattern.n_faces)

    first = valley_pattern.cached(("test", 0), build)
    assert valley_pattern.cached(("test", 0), build) is first
    assert valley_pattern.cached(("test", 1), build) is not first
    assert calls == [valley_pattern, valley_pattern]
    assert valley_pattern.spanning_tree(0) is valley_pattern.spanning_tree(0)
