"""Smooth in time (issue 8), on every shipped scene: no corrected frame moves any corner by more than
2x the largest raw step of its segment (so a key is approached by blending, never by a jump), and
the corrected frames stand still while a key is held."""
import numpy as np
import pytest

from conftest import shipped_scenes
from origami_anim.interpolation import frame_schedule
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.smoothness import STEP_LIMIT, corner_steps, step_ratio
from origami_anim.pipeline import run

SLOW = {"bird_base_driven", "petal_fold_driven", "petal_fold_paper", "petal_fold_contact"}
"""Scenes whose run takes more than a few seconds here."""


def scenes():
    return [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
            for p in shipped_scenes()]


@pytest.mark.parametrize("path", scenes())
def test_no_corrected_frame_pops_and_held_keys_stand_still(path):
    result = run(load_scene(path))
    raw, corrected = result.raw_corners(), result.corrected_corners()
    ratio = step_ratio(raw, corrected, result.key_frames)
    assert ratio.max() <= STEP_LIMIT, f"frame {int(np.argmax(ratio))} moves {ratio.max():.2f}x its segment's raw step"
    at_key = frame_schedule(result.scene).at_key[:len(raw)]
    held = at_key[1:] & at_key[:-1]  # a frame that repeats the key before it
    assert (corner_steps(corrected)[1:][held] == 0).all()


def test_a_jump_to_a_key_is_caught():
    """The check can fail: a corrected sequence that snaps to a key in its last frame breaks the rule."""
    t = np.linspace(0, 1, 11)
    raw = np.zeros((11, 1, 3))
    raw[:, 0, 0] = t
    drifted = raw.copy()
    drifted[1:-1, 0, 1] = 0.3  # carried off the raw path, back at the key in one step
    assert step_ratio(raw, drifted, np.array([0, 10])).max() > STEP_LIMIT
    assert step_ratio(raw, raw, np.array([0, 10])).max() == pytest.approx(1.0)


@pytest.mark.slow
def test_held_out_bird_base_back_petal_alone_does_not_pop_under_the_kinematic_solver():
    from dataclasses import replace

    from conftest import KEYFRAMES

    scene = load_scene(KEYFRAMES / "bird_base_driven.yaml")
    keys = list(scene.keyframes)
    for k, angle in ((1, 90.0), (2, 180.0)):  # the back petal folds, the front flap stays on the base
        keys[k] = replace(keys[k], fold_angles={"10-11": angle})
    scene = replace(scene, keyframes=tuple(keys), animation=replace(scene.animation, interpolation="linear"))
    result = run(scene)
    ratio = step_ratio(result.raw_corners(), result.corrected_corners(), result.key_frames)
    assert ratio.max() <= STEP_LIMIT
