"""Penetration metric on folds whose answer is known by construction."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from origami_anim.model.kinematics import forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.metrics.penetration import penetration

D = np.pi / 180


def strips(n: int, scale: float = 1.0) -> CreasePattern:
    """A square of side `scale` cut into n vertical strips (creases at x = k/n)."""
    x = np.linspace(0, scale, n + 1)
    vertices = [(xi, 0.0) for xi in x] + [(xi, scale) for xi in x]
    faces = [(k, k + 1, n + 2 + k, n + 1 + k) for k in range(n)]
    return CreasePattern(np.array(vertices), faces)


def corners_from_angles(pattern: CreasePattern, degrees: dict[str, float], root: int = 0) -> np.ndarray:
    angles = np.zeros(pattern.n_creases)
    for name, value in degrees.items():
        angles[pattern.crease_index[name]] = value * D
    return forward(pattern, angles[None], root=root).corners(pattern)


def z_fold(rho_deg: float, scale: float = 1.0):
    """Three strips of width 1/3, both creases folded by rho: above 120 degrees strip 2 passes through strip 0."""
    pattern = strips(3, scale)
    return pattern, corners_from_angles(pattern, {"1-5": rho_deg, "2-6": rho_deg})


# Side view (x, z), w = 1/3, rho = 150: strip 1 rises from (w, 0) to (w(1 - cos 30), w/2), strip 2
# runs on to (w(3/2 - cos 30), -w(sqrt 3 - 1)/2), through strip 0. So strip 2 reaches w/2 above
# strip 0's plane and w(sqrt 3 - 1)/2 below it; strip 0's edges x = w and x = 0 are w/2 and
# w(sqrt 3 - 1)/2 from strip 2's plane, on either side. Both shallower sides are w(sqrt 3 - 1)/2.
Z_FOLD_150_DEPTH = (np.sqrt(3) - 1) / 2 / 3


def fan(centre=(0.5, 0.65)) -> CreasePattern:
    """Four triangles around an off-centre vertex: faces 0 (c1 c2 C), 1 (c2 c3 C), 2 (c3 c4 C), 3 (c4 c1 C)."""
    vertices = np.array([(0, 0), (1, 0), (1, 1), (0, 1), centre], dtype=float)
    return CreasePattern(vertices, [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)])


def petal_pattern() -> CreasePattern:
    t = (np.sqrt(2) - 1) / 2
    vertices = np.array([
        (0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5),  # c1 c2 c3 c4 C
        (0.5, 0), (1, 0.5), (0.5, 1), (0, 0.5),  # M1 M2 M3 M4
        (0.5, t), (1 - t, 0.5), (0.5, 1 - t), (t, 0.5),  # K1 K2 K3 K4
    ])
    c1, c2, c3, c4, C, M1, M2, M3, M4, K1, K2, K3, K4 = range(13)
    front = [(c1, M1, K1), (c1, K1, K4), (c1, K4, M4), (K1, C, K4), (M1, c2, K1), (K1, c2, C), (c2, K2, C), (c2, M2, K2)]
    mirror = {c1: c3, c3: c1, c2: c4, c4: c2, M1: M3, M3: M1, M2: M4, M4: M2, K1: K3, K3: K1, K2: K4, K4: K2, C: C}
    return CreasePattern(vertices, front + [tuple(mirror[v] for v in f) for f in front])


def petal_angles(hinge: float, kite: float, k1m1: float) -> dict[str, float]:
    names = {"C-K1": -180, "C-K2": -180, "C-K3": -180, "C-K4": -180, "K1-M1": k1m1, "K4-M4": k1m1,
             "K2-M2": -180, "K3-M3": -180, "C-c2": 180, "C-c4": 180, "K1-K4": hinge,
             "c1-K1": kite, "c1-K4": kite, "c2-K1": kite, "c4-K4": kite}
    index = dict(c1=0, c2=1, c3=2, c4=3, C=4, M1=5, M2=6, M3=7, M4=8, K1=9, K2=10, K3=11, K4=12)
    out = {}
    for name, value in names.items():
        i, j = sorted(index[v] for v in name.split("-"))
        out[f"{i}-{j}"] = value
    return out


KITE_HALF = -2 * np.degrees(np.arctan(np.sin(np.pi / 8)))
PETAL_STATES = {
    "base": petal_angles(0, 0, -180),
    "half-lifted": petal_angles(90, KITE_HALF, -90),
    "petal": petal_angles(180, -180, 0),
}


def petal_corners(angles: dict[str, float]):
    pattern = petal_pattern()
    return pattern, corners_from_angles(pattern, angles, root=3)


# ------------------------------------------------------------------ contact is not penetration
@pytest.mark.parametrize("rho", [90, 180])
def test_valley_fold_of_a_square_does_not_penetrate(rho):
    pattern = strips(2)
    result = penetration(pattern, corners_from_angles(pattern, {"1-4": rho}))
    assert result.pairs.tolist() == [0] and result.depth.tolist() == [0.0]


def test_flat_accordion_of_ten_strips_is_contact():
    pattern = strips(10)
    angles = {pattern.crease_names[k]: 180 * (-1) ** k for k in range(pattern.n_creases)}
    corners = corners_from_angles(pattern, angles)
    assert np.ptp(corners[..., 0]) == pytest.approx(0.1)  # really stacked: ten layers on one strip
    assert penetration(pattern, corners).pairs.tolist() == [0]


def test_strip_closing_onto_an_edge_only_touches():
    pattern, corners = z_fold(120)  # strip 2's far edge lands on strip 0's free edge
    assert np.abs(corners[0, pattern.corner_offsets[2]:, 0]).min() < 1e-12
    assert penetration(pattern, corners).pairs.tolist() == [0]


def test_faces_meeting_at_a_vertex_only_touch():
    pattern = fan()
    corners = corners_from_angles(pattern, {"1-4": 170})  # face 1 over face 0, face 3 flat
    assert penetration(pattern, corners).pairs.tolist() == [0]


# -------------------------------------------------------------------------------- penetration
def test_z_fold_past_closing_crosses_with_known_depth():
    pattern, corners = z_fold(150)
    result = penetration(pattern, corners)
    assert result.pairs.tolist() == [1]
    assert result.pairs_at(0).tolist() == [[0, 2]]
    assert result.depth[0] == pytest.approx(Z_FOLD_150_DEPTH, rel=1e-12)


def test_faces_sharing_only_a_vertex_can_cross():
    # Face 1 folded over face 0 by 170 degrees overhangs the crease C-c1 (its angle at C is larger
    # than face 0's), just above the sheet; face 3 stood up on C-c1 is in its way.
    pattern = fan()
    corners = corners_from_angles(pattern, {"1-4": 170, "0-4": 90})
    result = penetration(pattern, corners)
    assert result.pairs_at(0).tolist() == [[1, 3]]
    assert pattern.face_adjacency[1, 3] == 0  # no crease between them, only the vertex C
    assert result.depth[0] > 0


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_counts_and_relative_depth_do_not_depend_on_scale(scale):
    pattern, corners = z_fold(150, scale)
    result = penetration(pattern, corners)
    assert result.pairs.tolist() == [1]
    assert result.depth[0] / scale == pytest.approx(Z_FOLD_150_DEPTH, rel=1e-9)


def test_rigid_motion_changes_nothing():
    rng = np.random.default_rng(7)
    motion = Rotation.random(random_state=rng)
    for pattern, corners in [z_fold(150), z_fold(120), (fan(), corners_from_angles(fan(), {"1-4": 170, "0-4": 90})),
                             petal_corners(PETAL_STATES["half-lifted"])]:
        moved = motion.apply(corners.reshape(-1, 3)).reshape(corners.shape) + rng.normal(size=3) * 10
        before, after = penetration(pattern, corners), penetration(pattern, moved)
        assert after.offending.tolist() == before.offending.tolist()
        assert after.depth == pytest.approx(before.depth, abs=1e-12)


def test_all_frames_at_once_match_frame_by_frame():
    pattern = strips(3)
    rho = np.linspace(0, 180, 37) * D
    corners = forward(pattern, np.stack([rho, rho], axis=1)).corners(pattern)
    result = penetration(pattern, corners)
    one_by_one = [penetration(pattern, corners[k]).pairs[0] for k in range(len(rho))]
    assert result.pairs.tolist() == one_by_one
    crossing = (rho > 120.001 * D) & (rho < 179.999 * D)  # at 180 strip 2 lies flat on strip 0 again
    assert ((result.pairs == 1) == crossing).all()


# ------------------------------------------------------------------------------ the petal fold
def test_petal_fold_geometry_closes():
    pattern = petal_pattern()
    assert pattern.n_faces == 16
    for angles in PETAL_STATES.values():
        corners = corners_from_angles(pattern, angles, root=3)
        pairs = pattern.copy_pairs
        assert np.abs(corners[:, pairs[:, 0]] - corners[:, pairs[:, 1]]).max() < 1e-12


@pytest.mark.parametrize("state", PETAL_STATES)
def test_petal_fold_keyframes_do_not_penetrate(state):
    pattern, corners = petal_corners(PETAL_STATES[state])
    assert penetration(pattern, corners).pairs.tolist() == [0]


def opened(angles: dict[str, float], by: float = 1.0) -> dict[str, float]:
    """Every flat fold opened by `by` degrees: the stacked layers fan out in their stacking order."""
    return {k: np.sign(v) * (abs(v) - by) if abs(v) == 180 else v for k, v in angles.items()}


@pytest.mark.parametrize("state", PETAL_STATES)
def test_petal_fold_keyframes_do_not_penetrate_with_their_layers_fanned_out(state):
    pattern, corners = petal_corners(opened(PETAL_STATES[state]))
    assert penetration(pattern, corners).pairs.tolist() == [0]


@pytest.mark.parametrize("state, hinge", [("half-lifted", -90), ("petal", -170)])
def test_petal_flap_swung_the_wrong_way_crosses_the_layers(state, hinge):
    wrong = dict(PETAL_STATES[state], **{"9-12": hinge})
    pattern, corners = petal_corners(opened(wrong))
    result = penetration(pattern, corners)
    assert result.pairs[0] > 0
    flap = {0, 1, 2}  # the faces (c1 M1 K1), (c1 K1 K4), (c1 K4 M4)
    assert all(bool(flap & {a, b}) for a, b in result.pairs_at(0).tolist())


def test_zero_thickness_stack_hides_which_way_the_flap_went():
    # With every layer of the base in the plane z = 0 the wrong-way flap hangs below all of them and
    # meets them only along the hinge line: a touch, not a crossing. Only the layers' order (seen
    # above by opening the flat folds a little) tells it apart; and at -180 the flap is exactly
    # where +180 puts it.
    wrong = dict(PETAL_STATES["half-lifted"], **{"9-12": -90})
    pattern, corners = petal_corners(wrong)
    assert penetration(pattern, corners).pairs.tolist() == [0]
    _, flipped = petal_corners(dict(PETAL_STATES["petal"], **{"9-12": -180}))
    _, right = petal_corners(PETAL_STATES["petal"])
    assert np.abs(flipped - right).max() < 1e-12


# ------------------------------------------------------------------ narrow phase, broad phase
def two_faces(second: int = 3) -> CreasePattern:
    """A unit square face and a separate face of `second` vertices (no creases between them)."""
    ring = [(2 + np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, second, endpoint=False)]
    vertices = np.array([(0, 0), (1, 0), (1, 1), (0, 1)] + ring)
    return CreasePattern(vertices, [(0, 1, 2, 3), tuple(range(4, 4 + second))])


def square_and(triangle) -> np.ndarray:
    return np.array([[(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), *triangle]], dtype=float)


def test_face_crossing_along_its_fan_diagonal_is_found():
    # The triangle stands in the plane x = y, which holds the square's diagonal 0-2 (its fan split).
    pattern = two_faces()
    result = penetration(pattern, square_and([(0.3, 0.3, -0.5), (0.7, 0.7, -0.5), (0.5, 0.5, 0.5)]))
    assert result.pairs.tolist() == [1]
    assert result.depth[0] == pytest.approx(0.5)  # the triangle's side; the square reaches sqrt(1/2)


def test_face_edge_on_another_face_only_touches():
    pattern = two_faces()
    standing_on_edge = [(0, 0.3, -0.5), (0, 0.7, -0.5), (0, 0.5, 0.5)]  # in the plane of the square's edge x = 0
    poking_from_above = [(0.3, 0.3, 0), (0.7, 0.3, 0), (0.5, 0.6, 0.5)]  # one edge lies on the square
    for triangle in (standing_on_edge, poking_from_above):
        assert penetration(pattern, square_and(triangle)).pairs.tolist() == [0]


def segment_pierces(a, b, tri) -> np.ndarray:
    """Reference: whether segments a-b (M, 3) pass through triangles (M, 3, 3) (Möller-Trumbore)."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    d = b - a
    h = np.cross(d, e2)
    det = np.einsum("mi,mi->m", e1, h)
    s = a - tri[:, 0]
    u = np.einsum("mi,mi->m", s, h) / det
    q = np.cross(s, e1)
    v = np.einsum("mi,mi->m", d, q) / det
    t = np.einsum("mi,mi->m", e2, q) / det
    return (u > 0) & (v > 0) & (u + v < 1) & (t > 0) & (t < 1)


def test_random_triangles_agree_with_edge_piercing_reference():
    # In general position two triangles' interiors cross exactly when an edge of one pierces the other.
    rng = np.random.default_rng(1)
    pattern = two_faces()
    corners = rng.uniform(0, 1, size=(4000, pattern.n_corners, 3))
    corners[:, 2] = corners[:, 1] + corners[:, 3] - corners[:, 0]  # the quad is a planar parallelogram
    result = penetration(pattern, corners)
    expected = np.zeros(len(corners), dtype=bool)
    tri_a = [corners[:, [0, 1, 2]], corners[:, [0, 2, 3]]]
    edges_a = [(0, 1), (1, 2), (2, 3), (3, 0)]
    tri_b = corners[:, 4:7]
    for i, j in edges_a:
        expected |= segment_pierces(corners[:, i], corners[:, j], tri_b)
    for i, j in [(4, 5), (5, 6), (6, 4)]:
        for tri in tri_a:
            expected |= segment_pierces(corners[:, i], corners[:, j], tri)
    assert 0.05 < expected.mean() < 0.95
    assert (result.pairs == expected).all()


@pytest.mark.parametrize("leaf_faces", [4, 1, 64])  # 64: every face in one leaf
def test_hierarchy_broad_phase_matches_all_pairs(monkeypatch, leaf_faces):
    import origami_anim.metrics.penetration as module
    from origami_anim.metrics import broad_phase
    pattern = petal_pattern()
    start, end = (np.array([angles.get(name, 0.0) for name in pattern.crease_names]) * D
                  for angles in (opened(PETAL_STATES["base"]), opened(dict(PETAL_STATES["petal"], **{"9-12": -170}))))
    corners = forward(pattern, start + np.linspace(0, 1, 24)[:, None] * (end - start), root=3).corners(pattern)
    all_pairs = penetration(pattern, corners)
    assert all_pairs.pairs.sum() > 20
    monkeypatch.setattr(module, "ALL_PAIRS_MAX_FACES", 0)
    monkeypatch.setattr(broad_phase, "LEAF_FACES", leaf_faces)
    tree = penetration(pattern, corners)
    assert tree.offending.tolist() == all_pairs.offending.tolist()
    assert tree.depth.tolist() == all_pairs.depth.tolist()


# ----------------------------------------------------------------------------------- input
def test_nan_corners_are_refused():
    pattern, corners = z_fold(150)
    corners = np.repeat(corners, 3, axis=0)
    corners[1, 4, 2] = np.nan
    with pytest.raises(ValueError, match="frame 1 has NaN"):
        penetration(pattern, corners)


def test_wrong_corner_count_is_refused():
    pattern, corners = z_fold(150)
    with pytest.raises(ValueError, match="expected corner positions of shape"):
        penetration(pattern, corners[:, :-1])
