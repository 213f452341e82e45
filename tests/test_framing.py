"""Framing and the video's options: each pane framed on the corrected fold, centred and clear of
the text, one camera for both panes, raw clipped with a marker; one pane, title card, key
captions, a frame range, a soft ground shadow; a camera inside the fold refused."""
import numpy as np
import pytest

from conftest import KEYFRAMES
from origami_anim.cli import main
from origami_anim.model.kinematics import forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.render import Camera, CameraError, Extras, Style, render_comparison, render_frames
from origami_anim.render.camera import PAD, _view, _window
from origami_anim.render.overlay import reserved

PLAIN = Style(background="#ffffff", panel="#ffffff")


def valley(n=8, degrees=120.0):
    pattern = CreasePattern(np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]),
                            [(0, 1, 4, 5), (1, 2, 3, 4)], {(1, 4): "V"})
    angles = np.zeros((n, pattern.n_creases))
    angles[:, 0] = np.radians(np.linspace(0.0, degrees, n))
    return pattern, forward(pattern, angles, root=0).corners(pattern)


def flying(pattern, corners, far=3.0):
    """Raw frames whose moving face flies off by `far` sheet units: what the camera must not follow."""
    raw = corners.copy()
    raw[:, pattern.face_of_corner == 1] += np.array([far, 0.0, far])[None, None] * np.linspace(0, 1, len(corners))[:, None, None]
    return raw


def image_extent(view, points, width, height):
    """(u, v) of the points in the view's first frame, as tangents (right, up)."""
    rot, eye = view.poses[0, :3, :3], view.poses[0, :3, 3]
    local = (points.reshape(-1, 3) - eye) @ rot
    return local[:, 0] / -local[:, 2], local[:, 1] / -local[:, 2]


@pytest.mark.parametrize("azimuth, elevation", [(-60, 40), (30, 15), (0, 89)])
def test_the_framed_sequence_fills_the_clear_window_centred(azimuth, elevation):
    pattern, corners = valley()
    raw = flying(pattern, corners)
    clear = (0.15, 0.2)
    view = _view(Camera(azimuth=azimuth, elevation=elevation), [raw, corners], 640, 720, frame_on=1, clear=clear)
    u_lo, u_hi, v_lo, v_hi = _window(view.yfov, 640 / 720, clear)
    u, v = image_extent(view, corners, 640, 720)
    assert u.min() >= u_lo - 1e-6 and u.max() <= u_hi + 1e-6 and v.min() >= v_lo - 1e-6 and v.max() <= v_hi + 1e-6
    assert np.isclose(u.min() + u.max(), u_lo + u_hi, atol=1e-6) and np.isclose(v.min() + v.max(), v_lo + v_hi, atol=1e-6)
    assert np.isclose(u.max() - u.min(), u_hi - u_lo, rtol=1e-4) or np.isclose(v.max() - v.min(), v_hi - v_lo, rtol=1e-4)
    ru, rv = image_extent(view, raw, 640, 720)
    assert ru.max() > u_hi  # the flying raw face is let out of the view, not followed


def test_the_fold_keeps_clear_of_captions_and_readouts_in_pixels():
    pattern, corners = valley()
    raw = flying(pattern, corners)
    from origami_anim.render.comparison import _Comparison
    from origami_anim.render.quality import QUALITY

    q = QUALITY["l"]
    overlay = (["gap 1"] * len(corners), ["gap 0"] * len(corners))
    with _Comparison(pattern, raw, corners, q, Camera(), ("raw", "corrected"), overlay, PLAIN,
                     Extras(banners=tuple("key" for _ in corners))) as comparison:
        right = np.stack([comparison.painter.render(1, i) for i in range(len(corners))])
        clipped = comparison.clipped
        top, bottom = reserved(q.height, caption=True, banner=True, readout_lines=3, legend_rows=4)
        paper = (right.min(axis=-1) < 250).any(axis=0)
        rows, cols = np.flatnonzero(paper.any(axis=1)), np.flatnonzero(paper.any(axis=0))
        assert rows[0] >= top * q.height and rows[-1] <= (1 - bottom) * q.height
        width = q.width // 2
        assert abs((cols[0] + cols[-1]) / 2 - width / 2) < 0.02 * width  # centred across the pane
        assert cols[0] >= 0.5 * PAD * width and cols[-1] <= width - 0.5 * PAD * width
        assert clipped[0].any() and not clipped[1].any()  # raw leaves the view, corrected never
        frame = comparison.frame(len(corners) - 1)
    left_edge = frame[:, : q.width // 2]
    red = (left_edge[..., 0] > 180) & (left_edge[..., 1] < 80) & (left_edge[..., 2] < 80)
    assert red[:, -8:].mean() > 0.5 or red[:, :8].mean() > 0.5 or red[:8].mean() > 0.5 or red[-8:].mean() > 0.5


def test_both_panes_share_one_camera():
    pattern, corners = valley()
    from origami_anim.render.comparison import _Comparison
    from origami_anim.render.quality import QUALITY

    with _Comparison(pattern, corners, corners, QUALITY["l"], Camera(), ("", ""), None, PLAIN) as comparison:
        a, b = comparison.painter.render(0, 5), comparison.painter.render(1, 5)
    assert np.array_equal(a, b)


def test_a_camera_inside_the_fold_is_refused_in_one_line(tmp_path, capsys):
    pattern, corners = valley()
    with pytest.raises(CameraError, match="inside the fold"):
        render_frames(pattern, corners[:2], Camera(distance=0.1), 64, 48)
    code = main(["render", str(KEYFRAMES / "valley_90.yaml"), "--distance", "0.1", "-q", "l", "-o", str(tmp_path / "v.mp4")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "distance 0.1 puts the camera inside the fold" in err and "\n" not in err
    assert not list(tmp_path.iterdir())


def test_the_shadow_darkens_only_the_background_under_the_fold():
    pattern, corners = valley(4, 90.0)
    from origami_anim.render.comparison import _Comparison
    from origami_anim.render.quality import QUALITY

    frames = {}
    for shadow in (False, True):
        with _Comparison(pattern, corners, corners, QUALITY["l"], Camera(), ("", ""), None, PLAIN,
                         Extras(shadow=shadow)) as comparison:
            frames[shadow] = comparison.painter.render(1, 3).astype(int)
    plain, shaded = frames[False], frames[True]
    background = (plain == 255).all(axis=-1)
    same = (shaded == plain).all(axis=-1)
    assert same[~background].mean() > 0.97  # the paper is drawn as before (but its antialiased rim)
    darker = (shaded < plain - 10).all(axis=-1) & background
    assert darker.mean() > 0.01 and (shaded <= plain).all()


def read_video(path):
    import imageio.v3 as iio

    return iio.imread(path, index=None)


def test_one_pane_a_title_card_a_frame_range_and_key_captions_from_the_cli(tmp_path, capsys):
    out = tmp_path / "v.mp4"
    code = main(["render", str(KEYFRAMES / "valley_90.yaml"), "-q", "l", "--only", "corrected", "--title",
                 "--frames", "10:20", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    frames = read_video(out)
    assert frames.shape[1:] == (540, 960, 3)
    from origami_anim.render.video import _frame_schedule

    card_frames = round(1.5 * 15)
    assert len(frames) == card_frames + len(_frame_schedule(11, 30, 15)[0])  # frames 10 to 20, thinned to 15 fps
    card, first = frames[card_frames // 2], frames[card_frames]
    assert card.std() > 2 and np.abs(card.astype(int) - first).mean() > 3  # a card, then the fold
    assert np.abs(first[:, 478:482].astype(int) - first[:, 470:474]).mean() < 8  # no divider: one pane


def test_a_frame_range_outside_the_scene_is_refused(tmp_path, capsys):
    code = main(["render", str(KEYFRAMES / "valley_90.yaml"), "-q", "l", "--frames", "20:99", "-o", str(tmp_path / "v.mp4")])
    assert code == 2 and "--frames: 20:99" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_every_frame_is_captioned_with_its_keys():
    from origami_anim.interpolate import frame_captions
    from origami_anim.io.scene_file import load_scene

    scene = load_scene(KEYFRAMES / "petal_fold.yaml")
    captions = frame_captions(scene)
    assert len(captions) == scene.n_frames
    assert captions[0] == "preliminary base" and captions[-1] == "petal folded"
    assert "preliminary base to flap half lifted" in captions and "flap half lifted to petal folded" in captions


def test_a_large_pattern_is_framed_from_its_frames_boxes_and_still_fits():
    from origami_anim.render import camera as cam

    pattern, corners = valley(8)
    raw = flying(pattern, corners)
    exact = _view(Camera(), [raw, corners], 640, 360, frame_on=1)
    old, cam.EXACT_FIT_POINTS = cam.EXACT_FIT_POINTS, 4
    try:
        boxed = _view(Camera(), [raw, corners], 640, 360, frame_on=1)
    finally:
        cam.EXACT_FIT_POINTS = old
    u_lo, u_hi, v_lo, v_hi = _window(boxed.yfov, 640 / 360, (0.0, 0.0))
    u, v = image_extent(boxed, corners, 640, 360)
    assert u.min() >= u_lo - 1e-9 and u.max() <= u_hi + 1e-9 and v.min() >= v_lo - 1e-9 and v.max() <= v_hi + 1e-9
    distance = lambda view: np.linalg.norm(view.poses[0, :3, 3] - corners.reshape(-1, 3).mean(axis=0))  # noqa: E731
    assert distance(exact) <= distance(boxed) < 1.5 * distance(exact)  # a little looser, never tighter
