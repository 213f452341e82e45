"""Holds and easing change when the in-betweens are shown, never where the faces go."""
from dataclasses import replace

import numpy as np
import pytest

from conftest import KEYFRAMES, valley_scene
from origami_anim import interpolate, resolve_keyframes
from origami_anim.correction import carry_weights
from origami_anim.interpolate import EASING, frame_schedule, key_frame_indices, segment_times
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.model.scene import EASINGS
from origami_anim.pipeline import run


def timed(scene, easing="linear", holds=(0.0, 0.0), fps=10):
    keys = tuple(replace(k, hold=h) for k, h in zip(scene.keyframes, holds))
    return replace(scene, keyframes=keys, animation=replace(scene.animation, easing=easing, fps=fps))


def fold_angle(scene):
    raw = interpolate(scene, resolve_keyframes(scene))
    return np.degrees(continuous_fold_angles(scene.pattern, raw.corners(scene.pattern))[:, 0])


def test_every_easing_runs_from_its_key_to_the_next_and_increases():
    assert set(EASING) == set(EASINGS)
    for easing in EASINGS:
        t = segment_times(9, easing)
        assert len(t) == 9 and 0 < t[0] and t[-1] < 1 and (np.diff(t) > 0).all()
    assert np.allclose(segment_times(9), np.arange(1, 10) / 10)
    # ease-in starts slow and ends fast, ease-out the other way round, ease-in-out slow at both keys
    assert segment_times(9, "ease-in")[0] < 0.1 and segment_times(9, "ease-out")[0] > 0.1
    first, last = np.diff(np.concatenate([[0], segment_times(9, "ease-in-out"), [1]]))[[0, -1]]
    assert first < 0.05 and last < 0.05


@pytest.mark.parametrize("method", ["linear", "slerp", "fold-angles"])
@pytest.mark.parametrize("easing", EASINGS)
def test_easing_moves_frames_along_the_same_path(method, easing):
    """The crease angle of an eased in-between is the angle the linear timing gives at its parameter."""
    base = valley_scene(90.0, inbetweens=9, interpolation=method)
    eased = timed(base, easing)
    t = frame_schedule(eased).t
    linear_dense = replace(base, animation=replace(base.animation, inbetweens=999))
    path = fold_angle(linear_dense)  # the path, sampled finely at t = i / 1000
    shown = fold_angle(eased)
    assert np.allclose(shown[1:-1], np.interp(t[1:-1], np.arange(1001) / 1000, path), atol=0.02)
    if method == "fold-angles":
        assert np.allclose(shown[1:-1], 90.0 * EASING[easing](np.arange(1, 10) / 10), atol=1e-9)


def test_holds_repeat_the_key_and_shift_the_frames_after_it():
    scene = timed(valley_scene(90.0, inbetweens=4), holds=(0.3, 0.5), fps=10)
    schedule = frame_schedule(scene)
    assert scene.n_frames == 2 + 3 + 5 + 4 == len(schedule.t)
    assert key_frame_indices(scene).tolist() == [0, 8]
    assert schedule.at_key.tolist() == [True] * 4 + [False] * 4 + [True] * 6
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    assert raw.n_frames == scene.n_frames
    for frames, key in ((range(0, 4), keys[0]), (range(8, 14), keys[1])):
        for f in frames:
            assert np.array_equal(raw.rot[f], key.poses.rot[0]) and np.array_equal(raw.pos[f], key.poses.pos[0])
    unheld = interpolate(replace(scene, keyframes=tuple(replace(k, hold=0.0) for k in scene.keyframes)), keys)
    assert np.array_equal(raw.rot[4:8], unheld.rot[1:5])  # the same in-betweens, later


def test_a_key_hold_overrides_the_scene_default():
    scene = valley_scene(90.0, inbetweens=2)
    scene = replace(scene, animation=replace(scene.animation, hold=0.2, fps=10),
                    keyframes=(scene.keyframes[0], replace(scene.keyframes[1], hold=0.0)))
    assert scene.key_holds().tolist() == [2, 0] and scene.n_frames == 6


def test_carry_restarts_at_every_held_frame_and_fades_to_the_next_key():
    scene = timed(valley_scene(90.0, inbetweens=6, carry=True), "ease-in-out", holds=(0.2, 0.2))
    w = carry_weights(scene)
    schedule = frame_schedule(scene)
    assert len(w) == scene.n_frames and (w[schedule.at_key] == 0).all()
    # what survives of a correction made at the key: (1 - t) on each in-between
    inside = ~schedule.at_key
    assert np.allclose(np.cumprod(np.where(inside, w, 1.0))[inside], 1.0 - schedule.t[inside])


def test_the_demo_holds_each_key_and_eases_with_figures_as_good(petal_scene):
    """keyframes/petal_fold.yaml pauses on its keys so a viewer sees them, at no cost in accuracy."""
    assert (petal_scene.key_holds() >= petal_scene.animation.fps // 2).all()
    assert petal_scene.segment_easing() == ("ease-in-out", "ease-out")
    result = run(petal_scene)
    schedule = frame_schedule(petal_scene)
    held = result.corrected_corners()[schedule.at_key]
    first = result.corrected_corners()[schedule.key_frames[schedule.segment[schedule.at_key]]]
    assert np.allclose(held, first, atol=1e-9)  # a held key stays still: the carry restarts on it
    assert result.corrected_metrics.gap_max.max() < 1e-8
    assert result.corrected_metrics.penetrations.max() == 0


def test_the_bench_times_the_path_at_even_steps_without_held_copies(petal_scene):
    from origami_anim.bench import evenly_timed

    even = evenly_timed(petal_scene)
    assert even.n_frames == 3 + 2 * 60 and set(even.segment_easing()) == {"linear"}
