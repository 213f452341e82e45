"""Layers in the renderer (issue 8): a flat-folded stack drawn by face-id colours through the real
offscreen renderer shows, at every pixel, the top layer of the stack's true order, at several
camera distances; with crease-based offsets, with a stated faceOrders order, and at the real
positions contact holds the layers at."""
import numpy as np
import pytest

from origami_anim.model.kinematics import face_normals, forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.render.camera import Camera, _view
from origami_anim.render.paper_mesh import Layers, _prepare, order_levels
from origami_anim.render.style import Style

pytestmark = pytest.mark.render

WIDTH, HEIGHT = 160, 120


def accordion():
    """A strip of three faces of widths 1, 0.8, 1.2, valley then mountain: folded flat, a
    three-layer stack where the middle layer covers part of the bottom and the top part of both."""
    vertices = [[0, 0], [1, 0], [1.8, 0], [3, 0], [3, 1], [1.8, 1], [1, 1], [0, 1]]
    faces = [[0, 1, 6, 7], [1, 2, 5, 6], [2, 3, 4, 5]]
    return CreasePattern(vertices, faces, {(1, 6): "V", (2, 5): "M"})


def folded(pattern, degrees):
    angles = np.zeros((1, pattern.n_creases))
    angles[0, pattern.crease_index["1-6"]] = np.radians(degrees)
    angles[0, pattern.crease_index["2-5"]] = -np.radians(degrees)
    return forward(pattern, angles, root=0).corners(pattern)


def true_levels(pattern):
    """The stack's order from the geometry itself: the faces' heights when folded to 175 degrees."""
    corners = folded(pattern, 175.0)[0]
    z = np.bincount(pattern.face_of_corner, corners[:, 2]) / pattern.face_sizes
    return np.argsort(np.argsort(z))  # 0 bottom .. 2 top, along +z


def face_orders(pattern, levels):
    """FOLD faceOrders triples for that order, each along g's normal as FOLD states them."""
    normals = face_normals(pattern, folded(pattern, 180.0))[0]
    out = []
    for f in range(pattern.n_faces):
        for g in range(f + 1, pattern.n_faces):
            above = np.sign(levels[f] - levels[g]) * np.sign(normals[g, 2])
            out.append([f, g, int(above)])
    return np.array(out)


def id_colours(pattern):
    face = np.arange(pattern.n_faces)
    return np.stack([40 + 80 * face, 255 - 80 * face, np.full_like(face, 128)], axis=1) / 255.0


def render_ids(renderer, pattern, corners, pose, faces):
    """The image of `faces` only, each in its id colour, unlit; and its coverage."""
    keep = np.isin(pattern.face_of_corner[pattern.triangles[:, 0]], faces)
    tris = pattern.triangles[keep]
    indices = np.concatenate([tris, tris[:, ::-1]])  # both sides (culling keeps one)
    colours = np.concatenate([id_colours(pattern)[pattern.face_of_corner], np.ones((pattern.n_corners, 1))], axis=1)
    image, covered = renderer.render(corners.astype(np.float32), colours.astype(np.float32), indices, pose,
                                     with_coverage=True)
    return image, covered


def interior(masks):
    """Pixels whose four neighbours agree with them in every mask (not on any face's edge)."""
    m = np.pad(masks, ((0, 0), (1, 1), (1, 1)), mode="edge")
    centre = m[:, 1:-1, 1:-1]
    same = [(m[:, 1 + dy:m.shape[1] - 1 + dy, 1 + dx:m.shape[2] - 1 + dx] == centre)
            for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1))]
    return np.logical_and.reduce(same).all(axis=0) & centre.any(axis=0)


def decode(pattern, image):
    palette = (id_colours(pattern) * 255).astype(int)
    d = np.abs(image[:, :, None, :].astype(int) - palette[None, None]).sum(axis=-1)
    return np.argmin(d, axis=-1)


@pytest.fixture(scope="module")
def gl():
    from origami_anim.render import gl as gl_module

    try:
        gl_module.check_rendering()
    except gl_module.RenderError as e:
        pytest.skip(f"no EGL context here: {e}")
    return gl_module


@pytest.mark.parametrize("how", ["crease offsets", "face orders", "real positions", "coplanar, drawn as is"])
@pytest.mark.parametrize("distance", [None, 12.0, 60.0])
def test_every_pixel_shows_the_top_layer_of_the_order(gl, how, distance):
    pattern = accordion()
    levels = true_levels(pattern)
    assert sorted(levels) == [0, 1, 2]
    corners = folded(pattern, 180.0)  # exactly flat: the layers are coplanar
    assert np.abs(corners[..., 2]).max() < 1e-12
    if how == "real positions":  # as contact leaves them: layers a thickness apart
        corners = corners + 0.005 * levels[pattern.face_of_corner][None, :, None] * np.array([0, 0, 1.0])
        layers = Layers(real=(True,))
    elif how == "coplanar, drawn as is":  # the check can fail: coplanar layers fight in the depth buffer
        layers = Layers(real=(True,))
    elif how == "face orders":
        layers = Layers(orders={0: face_orders(pattern, levels)})
    else:
        layers = None
    drawn = _prepare(pattern, [corners], layers)[0].frame(0)[0]
    fov = 30.0 if distance is None else float(np.degrees(2 * np.arctan(1.6 / distance)))  # the stack fills the view
    camera = Camera(azimuth=-70.0, elevation=55.0, distance=distance, fov=fov)
    view = _view(camera, [corners], WIDTH, HEIGHT)
    renderer = gl._Renderer(WIDTH, HEIGHT, view, Style(background="#000000"))
    try:
        pose = view.poses[0]
        image, covered = render_ids(renderer, pattern, drawn, pose, np.arange(pattern.n_faces))
        alone = np.stack([render_ids(renderer, pattern, drawn, pose, [f])[1] for f in range(pattern.n_faces)])
    finally:
        renderer.close()
    assert covered.mean() > 0.02  # the stack is in the picture
    expected = np.argmax(np.where(alone, levels[:, None, None], -1), axis=0)
    seen = decode(pattern, image)
    stacked = alone.sum(axis=0) >= 2  # where layers overlap
    assert stacked.sum() > 100
    inside = interior(alone) & interior(covered[None])  # edge pixels blend colours (antialiasing)
    wrong = inside & (seen != expected)
    pairs = sorted(set(zip(seen[wrong].tolist(), expected[wrong].tolist())))
    if how == "coplanar, drawn as is":
        assert wrong.sum() > 100
        return
    assert wrong.sum() == 0, f"{wrong.sum()} of {covered.sum()} pixels show a lower layer: (seen, top) {pairs}"


def test_order_levels_follow_the_triples_and_refuse_a_cycle():
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    assert order_levels(3, [[1, 0, 1], [2, 1, 1]], normals).tolist() == [0, 1, 2]
    flipped = normals * np.array([[1], [-1], [1]])  # face 1 upside down: its +1 is "below" along +z
    assert order_levels(3, [[1, 0, 1], [2, 1, -1]], flipped, reference=[0, 0, 1]).tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="cycle"):
        order_levels(3, [[1, 0, 1], [2, 1, 1], [0, 2, 1]], normals)
