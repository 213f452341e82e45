"""Rendering: videos, stills, two-sided paper, layer order, atomic output and clear errors."""
from __future__ import annotations

import subprocess
import sys

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from origami_anim import render
from origami_anim.render import comparison, gl
from origami_anim.model.kinematics import forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.render import Camera, RenderError, Style, render_comparison, render_frames, render_still

pytestmark = pytest.mark.render

N_FRAMES = 10
# Pure colours, so each side of the paper can be told apart by hue under any shading.
RED_BLUE = Style(front="#ff0000", back="#0000ff", mountain="#202020", valley="#202020", boundary="#202020",
                 unassigned="#202020", background="#ffffff")


def valley_fold(degrees: float = 90.0, n: int = N_FRAMES):
    pattern = CreasePattern(np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]),
                            [(0, 1, 4, 5), (1, 2, 3, 4)], {(1, 4): "V"})
    angles = np.zeros((n, pattern.n_creases))
    angles[:, pattern.crease_index["1-4"]] = np.radians(np.linspace(0.0, degrees, n))
    return pattern, forward(pattern, angles, root=0).corners(pattern)


def perturbed(pattern, corners):
    """The moving face shifted rigidly, more and more: a stand-in for raw interpolation's gap."""
    raw = corners.copy()
    shift = np.array([0.1, 0.05, 0.2]) * np.linspace(0, 1, len(corners))[:, None]
    raw[:, pattern.face_of_corner == 1] += shift[:, None, :]
    return raw


def partial_files(directory):
    return sorted(p.name for p in directory.iterdir() if ".partial-" in p.name)


def hue_fractions(image: np.ndarray) -> tuple[float, float]:
    """Fractions of the image that are red-dominant and blue-dominant."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    red = (r > b + 40) & (r > g + 40)
    blue = (b > r + 40) & (b > g + 40)
    return red.mean(), blue.mean()


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    directory = tmp_path_factory.mktemp("video")
    pattern, corners = valley_fold()
    raw = perturbed(pattern, corners)
    overlay = ([f"gap max {g:.4f}" for g in np.linspace(0, 0.1, N_FRAMES)], ["gap max 0.0000"] * N_FRAMES)
    result = render_comparison(pattern, raw, corners, directory / "valley.mp4", quality="l", overlay=overlay,
                               progress=False)
    with iio2.get_reader(result.path, format="FFMPEG") as reader:
        frames = np.stack([frame for frame in reader.iter_data()])
    return directory, result, frames


def test_video_has_every_frame_at_the_preset_size(video):
    directory, result, frames = video
    q = render.QUALITY["l"]
    assert result.frames == N_FRAMES and len(frames) == N_FRAMES
    assert frames.shape[1:] == (q.height, q.width, 3)
    assert result.fps == q.fps


def test_frames_are_not_blank(video):
    _, _, frames = video
    assert all(frame.std() > 10 for frame in frames)


def test_halves_differ_when_inputs_differ(video):
    _, _, frames = video
    h, w = frames.shape[1:3]
    body = frames[:, int(0.15 * h):int(0.8 * h)].astype(float)  # without captions and readouts
    left, right = body[:, :, 4:w // 2 - 4], body[:, :, w // 2 + 4:w - 4]  # without the divider
    assert np.abs(left[0] - right[0]).mean() < 0.5  # frame 0: no perturbation yet
    assert np.abs(left[-1] - right[-1]).mean() > 2.0  # ten times the compression noise


def test_no_partial_file_is_left(video):
    directory, result, _ = video
    assert partial_files(directory) == []
    assert [p.name for p in directory.iterdir()] == [result.path.name]


def test_front_and_back_colours_both_appear_when_folded():
    pattern, corners = valley_fold(90.0)
    flat, folded = render_frames(pattern, corners[[0, -1]], Camera(), 320, 240, style=RED_BLUE)
    red, blue = hue_fractions(flat)
    assert red > 0.05 and blue == 0.0  # seen from above, a flat sheet shows only its top side
    red, blue = hue_fractions(folded)
    assert red > 0.03 and blue > 0.03


def test_flat_folded_flap_lies_on_top_without_depth_fighting():
    pattern, corners = valley_fold(180.0)  # the right half ends exactly on the left half
    top_view = Camera(elevation=90.0)
    image = render_frames(pattern, corners[-1:], top_view, 240, 240, style=RED_BLUE)[0]
    red, blue = hue_fractions(image)
    assert blue > 0.1
    assert red < 0.002 * blue  # the flap's underside covers the base: no speckles of the layer below


def test_flat_fold_side_comes_from_the_assignment_else_from_the_frames_before():
    pattern, corners = valley_fold(180.0)
    top_view = Camera(elevation=90.0)
    for assignment, flap_on_top in (("M", False), ("U", True)):  # U: the frames before folded valley-wise
        assigned = CreasePattern(pattern.vertices, pattern.faces, {(1, 4): assignment})
        image = render_frames(assigned, corners, top_view, 120, 120, style=RED_BLUE)[-1]
        red, blue = hue_fractions(image)
        assert (blue > 10 * red) == flap_on_top, assignment


def test_gif_is_thinned_to_the_preset_rate_keeping_duration(tmp_path):
    pattern, corners = valley_fold()
    result = render_comparison(pattern, corners, corners, tmp_path / "valley.gif", quality="l", fps=30,
                               progress=False)
    assert result.fps == 15 and result.frames == 6  # frames 0, 2, 4, 6, 8 and the last
    assert len(iio.imread(result.path, index=None)) == 6
    assert partial_files(tmp_path) == []


def test_still_writes_one_png(tmp_path):
    pattern, corners = valley_fold()
    path = render_still(pattern, perturbed(pattern, corners), corners, tmp_path / "still.png", quality="l")
    image = iio.imread(path)
    assert image.shape == (540, 960, 3) and image.std() > 10
    assert partial_files(tmp_path) == []


def test_nan_is_refused_before_rendering_and_keeps_the_old_file(tmp_path, monkeypatch):
    pattern, corners = valley_fold()
    out = tmp_path / "valley.mp4"
    out.write_bytes(b"previous video")
    bad = corners.copy()
    bad[3, 2, 1] = np.nan
    monkeypatch.setattr(gl, "_Renderer", None)  # any attempt to render would fail differently
    with pytest.raises(ValueError, match=r"raw_corners: frame 3 has NaN"):
        render_comparison(pattern, bad, corners, out, quality="l", progress=False)
    assert out.read_bytes() == b"previous video"
    assert partial_files(tmp_path) == []


def test_interrupt_mid_video_keeps_the_old_file_and_leaves_no_partial(tmp_path, monkeypatch):
    pattern, corners = valley_fold()
    out = tmp_path / "valley.mp4"
    out.write_bytes(b"previous video")
    original, calls = comparison._Comparison.frame, []

    def frame_then_interrupt(self, i):
        calls.append(i)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return original(self, i)

    monkeypatch.setattr(comparison._Comparison, "frame", frame_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        render_comparison(pattern, corners, corners, out, quality="l", progress=False)
    assert out.read_bytes() == b"previous video"
    assert partial_files(tmp_path) == []


def test_missing_egl_is_one_clear_line_and_writes_nothing(tmp_path, monkeypatch):
    import moderngl

    def no_egl(*args, **kwargs):
        raise RuntimeError("eglInitialize failed:\n  EGL_NOT_INITIALIZED")

    monkeypatch.setattr(moderngl, "create_context", no_egl)
    monkeypatch.setattr(gl, "_CONTEXTS", {})  # this process's context, if it drew before, is not used
    pattern, corners = valley_fold()
    with pytest.raises(RenderError) as error:
        render_comparison(pattern, corners, corners, tmp_path / "v.mp4", quality="l", progress=False)
    message = str(error.value)
    assert "\n" not in message and "libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri" in message
    assert "EGL_NOT_INITIALIZED" in message
    assert list(tmp_path.iterdir()) == []


def test_progress_is_plain_lines_off_a_terminal(tmp_path, capsys):
    pattern, corners = valley_fold()
    render_comparison(pattern, corners, corners, tmp_path / "v.gif", quality="l", progress=True)
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[-1] == "render v.gif: 10/10 frames (100%)"
    assert 5 <= len(lines) <= 11


def test_bad_arguments_are_named():
    pattern, corners = valley_fold()
    with pytest.raises(ValueError, match="quality: unknown preset 'x'"):
        render_comparison(pattern, corners, corners, "v.mp4", quality="x")
    with pytest.raises(ValueError, match="format: cannot tell"):
        render_comparison(pattern, corners, corners, "v.avi")
    with pytest.raises(ValueError, match="corrected_corners: 9 frames"):
        render_comparison(pattern, corners, corners[:9], "v.mp4")
    with pytest.raises(ValueError, match=r"overlay\[1\]: expected one string per frame"):
        render_comparison(pattern, corners, corners, "v.mp4", overlay=(["a"] * N_FRAMES, ["b"]))
    with pytest.raises(ValueError, match="camera: elevation"):
        Camera(elevation=100)


def test_quality_table_drives_the_help():
    assert set(render.QUALITY) == {"l", "m", "h"}
    text = render.quality_help()
    for q in render.QUALITY.values():
        assert q.width % 4 == 0 and q.height % 2 == 0
        assert q.describe() in text


def test_importing_the_package_needs_no_opengl():
    code = "import sys, origami_anim, origami_anim.render; assert 'moderngl' not in sys.modules and 'glcontext' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_camera_orbit_and_distance():
    pattern, corners = valley_fold(90.0)
    still = np.repeat(corners[-1:], 2, axis=0)
    fixed = render_frames(pattern, still, Camera(), 160, 120, style=RED_BLUE)
    turned = render_frames(pattern, still, Camera(orbit=90.0), 160, 120, style=RED_BLUE)
    assert np.array_equal(fixed[0], fixed[1])
    # the orbit starts where the fixed camera stands (framed about the box's centre for every view)
    sides = lambda image: np.array([(image[..., 0] > image[..., 2] + 60).mean(), (image[..., 2] > image[..., 0] + 60).mean()])  # noqa: E731
    assert np.allclose(sides(turned[0]) / sides(turned[0]).sum(), sides(fixed[0]) / sides(fixed[0]).sum(), atol=0.1)
    assert np.abs(turned[1].astype(int) - turned[0]).mean() > 5
    far = render_frames(pattern, still[:1], Camera(distance=20.0), 160, 120, style=RED_BLUE)[0]
    paper = lambda image: (image.min(axis=-1) < 200).mean()  # noqa: E731  (background is white)
    assert paper(far) < 0.3 * paper(fixed[0])


def test_fold_angles_from_corners_match_the_kinematics():
    from origami_anim.model.kinematics import fold_angles_from_corners

    pattern, corners = valley_fold(170.0)
    measured = fold_angles_from_corners(pattern, corners)[:, pattern.crease_index["1-4"]]
    assert np.allclose(measured, np.radians(np.linspace(0, 170, N_FRAMES)), atol=1e-9)


class _Recorded(Exception):
    pass


def test_captions_show_gap_and_penetration_by_default_as_the_cli_does(tmp_path, monkeypatch):
    pattern, corners = valley_fold(n=3)
    seen = []

    def record(pattern, raw, corrected, quality, camera, captions, overlay, *rest):
        seen.append(overlay)
        raise _Recorded  # what the video would caption is all this test needs

    monkeypatch.setattr(comparison, "_Comparison", record)
    for overlay in ("metrics", None):
        with pytest.raises(_Recorded):
            render_comparison(pattern, corners, corners, tmp_path / "v.gif", quality="l", progress=False,
                              **({} if overlay == "metrics" else {"overlay": None}))
    raw_lines, corrected_lines = seen[0]
    assert len(raw_lines) == 3 and raw_lines[0].startswith("gap ") and "penetrations 0" in corrected_lines[-1]
    assert seen[1] is None
    assert not (tmp_path / "v.gif").exists()


def test_help_shows_the_real_signature():
    import inspect

    import origami_anim as oa
    assert "raw_corners" in str(inspect.signature(oa.render_comparison))
    assert oa.render_comparison.__doc__.startswith("Write a video")


def _petal_corrected_corners(petal_scene):
    from origami_anim.pipeline import run

    corners = run(petal_scene, with_metrics=False).corrected_corners()
    return petal_scene.pattern, corners[::max(1, len(corners) // 12)]  # a dozen frames, the flat end included


def _miura_corners():
    from origami_anim.model import generators as gen

    pattern = gen.miura_ori(6, 5)
    angles = gen.miura_fold_angles(pattern, np.linspace(0.0, 0.97 * np.pi, 8))
    return pattern, gen.folded_poses(pattern, angles).corners(pattern)


@pytest.mark.parametrize("case, some_frames_unfolded", [("petal fold, corrected", False), ("miura-ori", True)])
def test_layer_offsets_factorised_once_match_the_block_diagonal_system(case, some_frames_unfolded, petal_scene):
    from origami_anim.model.kinematics import assignment_signs, face_normals, fold_angles_from_corners, fold_sides
    from origami_anim.render.paper_mesh import LAYER_OFFSET, layer_offsets
    from layer_offsets_reference import block_diagonal_layer_offsets

    pattern, corners = _petal_corrected_corners(petal_scene) if case.startswith("petal") else _miura_corners()
    lift = LAYER_OFFSET * pattern.sheet_size
    normals = face_normals(pattern, corners)
    angles = fold_angles_from_corners(pattern, corners, normals=normals)
    sides = fold_sides(angles, assignment_signs(pattern))
    offsets = layer_offsets(pattern, normals, angles, sides, lift)
    expected = block_diagonal_layer_offsets(pattern, normals, angles, sides, lift)
    stacked = np.abs(expected).max(axis=(1, 2)) > 0.1 * lift
    assert stacked.any() and stacked.all() != some_frames_unfolded  # the Miura-ori starts flat: nothing to stack
    np.testing.assert_allclose(offsets, expected, rtol=0, atol=1e-9 * pattern.sheet_size)


def test_a_held_key_is_drawn_once_and_shows_what_drawing_it_again_would(monkeypatch):
    """Frames that draw exactly what the frame before drew (a key held, the camera still) get the
    pane drawn for the first of them; any change (here the camera orbiting) draws anew."""
    pattern, corners = valley_fold(90.0, n=8)
    held = np.concatenate([corners[:3], np.repeat(corners[3:4], 4, axis=0), corners[3:4] * 0.5])  # 3 to 6 held
    drawn = []
    original = gl._Renderer.render
    monkeypatch.setattr(gl._Renderer, "render", lambda self, *a, **k: drawn.append(1) or original(self, *a, **k))
    for camera, draws in ((Camera(), 5), (Camera(orbit=90.0), 8)):
        drawn.clear()
        with gl._Painter(pattern, [held], camera, 160, 120, 2.0, RED_BLUE, shadow=True) as painter:
            panes = [painter.render(0, i) for i in range(len(held))]
            assert len(drawn) == draws, camera
            assert not panes[5].flags.writeable  # the kept pane is the caller's to copy, not to change
            painter._last.clear()  # drawn anew: the same picture
            assert np.array_equal(painter.render(0, 5), panes[5])
        assert np.array_equal(panes[3], panes[6]) != bool(camera.orbit)


def test_the_supersampled_target_fits_each_box_and_the_last_few_are_kept():
    """The paper is drawn into a target the size of its box on screen (rounded up to 32 pixels, at
    most the pane), not the pane's nor the largest box's so far; the last KEPT_TARGETS sizes are
    kept for the boxes that come back (the two panes alternate), the least recently used let go."""
    pattern, corners = valley_fold(90.0, n=2)
    view = gl._view(Camera(), [corners], 320, 240, None, (0.0, 0.0))
    renderer = gl._Renderer(320, 240, view, Style())
    try:
        first = renderer._samples_for(100, 50)
        assert first[0].size == (256, 128)
        assert renderer._samples_for(97, 40) is first  # the same size once rounded: the same target
        smaller = renderer._samples_for(60, 40)
        assert smaller[0].size == (128, 128)  # a smaller box gets a smaller target, not the larger one
        assert renderer._samples_for(100, 50) is first  # still kept
        assert renderer._samples_for(400, 300)[0].size == (640, 480)  # never beyond the pane
        for k in range(gl.KEPT_TARGETS):  # new sizes push out the least recently used
            renderer._samples_for(10 + 32 * k, 10)
        assert len(renderer._samples) == gl.KEPT_TARGETS and renderer._samples_for(100, 50) is not first
    finally:
        renderer.close()
