"""three.js' GLTFLoader in headless Chromium draws a frame of the exported GLB as origami-anim does.

Same camera (the project's own view of that frame) and the same lights (ambient, headlight and key
light, Lambert), so the only differences left are the line drawing (GL lines against the
renderer's bands), antialiasing and sRGB against a 2.2 gamma. Measured: a mean absolute difference
of 1.3 (of 255) for the frame shown, against 10 or more for another frame.
"""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import origami_anim as oa
from origami_anim.export.gltf import export_gltf
from origami_anim.model.generators import miura_scene

from clients import need_chromium, three_frame

pytestmark = pytest.mark.render

MEAN_DIFFERENCE_BOUND = 4.0
"""Mean absolute difference per channel (0..255) below which three.js drew the frame we drew."""
W, H = 480, 360


def _view_params(frame_corners: np.ndarray, time: float) -> dict:
    from origami_anim.render import Camera
    from origami_anim.render.camera import _view
    from origami_anim.render.gl import AMBIENT, HEADLIGHT, KEY_FROM, KEYLIGHT
    from origami_anim.render.style import Style

    view = _view(Camera(), [frame_corners], W, H)
    pose = view.poses[0]

    def y_up(v):  # the GLB's root node turns the z-up world y-up: (x, y, z) -> (x, z, -y)
        return [float(v[0]), float(v[2]), float(-v[1])]

    return dict(width=W, height=H, time=time, animation="corrected", fov=float(np.degrees(view.yfov)),
                near=view.znear, far=view.zfar, eye=y_up(pose[:3, 3]), target=y_up(pose[:3, 3] - pose[:3, 2]),
                up=y_up(pose[:3, 1]), background=Style().background, ambient=AMBIENT,
                lights=[[y_up(pose[:3, 2]), HEADLIGHT], [y_up(pose[:3, :3] @ KEY_FROM), KEYLIGHT]])


def test_threejs_draws_the_frame_origami_anim_draws(tmp_path):
    need_chromium()
    from origami_anim.render import Camera, render_frames

    scene = miura_scene(3, 3)
    run = oa.run(scene)
    corners = run.corrected_corners()
    k, other = 60, 100
    glb = export_gltf(run, tmp_path / "miura.glb")
    loaded = three_frame(glb, _view_params(corners[k:k + 1], k / scene.animation.fps), tmp_path / "three.png")
    assert loaded["meshes"] == 2 * scene.pattern.n_faces  # top and underside of every face (lines are not meshes)
    assert loaded["duration"] == pytest.approx((scene.n_frames - 1) / scene.animation.fps, abs=1e-6)
    theirs = np.asarray(Image.open(tmp_path / "three.png").convert("RGB")).astype(int)
    ours = render_frames(scene.pattern, corners[k:k + 1], Camera(), W, H)[0].astype(int)
    elsewhere = render_frames(scene.pattern, corners[other:other + 1], Camera(), W, H)[0].astype(int)
    assert np.abs(theirs - ours).mean() < MEAN_DIFFERENCE_BOUND
    assert np.abs(theirs - elsewhere).mean() > 2 * MEAN_DIFFERENCE_BOUND  # the bound tells frames apart
