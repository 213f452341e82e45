"""Smooth in time (issue 8), on every shipped scene: no corrected frame moves any corner by more than
2x the largest raw step of its segment (so a key is approached by blending, never by a jump), and
the corrected frames stand still while a key is held."""
import numpy as np
import pytest

from conftest import shipped_scenes
from origami_anim.interpolation import frame_schedule
from origami_anim.io.key_checks import key_moves
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.smoothness import STEP_LIMIT, corner_steps, step_ratio
from origami_anim.pipeline import run

SLOW = {"bird_base_driven", "petal_fold_driven", "petal_fold_paper", "petal_fold_contact"}
"""Scenes whose run takes more than a few seconds here."""


KEY_MOVING = {"contact", "gravity"}
"""Effects that move keys, by design: contact's thickness (layers T apart), gravity's sag (README:
the default leaves keys met to 1e-4; valley_gravity.yaml's sag 0.05 moves its folded key 0.006)."""


def scenes():
    return [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
            for p in shipped_scenes()]


@pytest.mark.parametrize("path", scenes())
def test_no_corrected_frame_pops_held_keys_stand_still_and_keys_are_met(path):
    result = run(load_scene(path))
    raw, corrected = result.raw_corners(), result.corrected_corners()
    ratio = step_ratio(raw, corrected, result.key_frames)
    assert ratio.max() <= STEP_LIMIT, f"frame {int(np.argmax(ratio))} moves {ratio.max():.2f}x its segment's raw step"
    at_key = frame_schedule(result.scene).at_key[:len(raw)]
    held = at_key[1:] & at_key[:-1]  # a frame that repeats the key before it
    assert (corner_steps(corrected)[1:][held] == 0).all()
    degrees, distances = key_moves(result)
    effects = set(result.correction.effects)
    if not effects & KEY_MOVING:  # keys are the animator's: met as written
        assert distances.max() <= 1e-9 * result.scene.pattern.sheet_size and degrees.max() <= 1e-6
    elif "contact" in effects:  # thickness moves the folded keys (reported), never the first (the sequence starts from it)
        assert distances[0] <= 1e-9 * result.scene.pattern.sheet_size and (distances[1:] > 0).all()


def test_segments_end_at_each_key_and_a_held_key_is_a_segment_of_its_own():
    from origami_anim.correction import _segments

    weights = np.array([0.0, 0.5, 0.2, 0.0, 0.0, 0.7, 0.0, 0.4])
    assert [(s.start, s.stop) for s in _segments(weights)] == [(0, 1), (1, 4), (4, 5), (5, 7), (7, 8)]


def test_a_contact_run_rewinds_to_its_mark_and_its_clock_keeps_running():
    """What a segment corrected again starts from: the last corrected sheet as it was at the mark."""
    from origami_anim.effects.contact import Contact, ContactRun
    from origami_anim.effects.contact_barrier import ClosedContactRun
    from origami_anim.model import generators

    pattern = generators.miura_ori(2, 2)
    flat = generators.folded_poses(pattern, generators.miura_fold_angles(pattern, np.radians([0.0, 20.0, 40.0])))
    frames = flat.corners(pattern)
    for run_ in (ContactRun(Contact(pattern, 0.01)), ClosedContactRun(Contact(pattern, 0.01), 5)):
        run_.finish(run_.begin(frames[0]))
        mark = run_.mark()
        kept = run_.previous
        run_.finish(run_.begin(frames[1]))
        assert not np.array_equal(run_.previous, kept)
        seconds = run_.seconds
        run_.rewind(mark)
        assert run_.previous is kept and run_.seconds == seconds
        if isinstance(run_, ClosedContactRun):
            assert run_.closing.previous is mark["closing"]["previous"]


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


def test_the_report_says_how_far_each_key_moved_where_an_effect_moved_it():
    from conftest import KEYFRAMES
    from origami_anim.report import report_dict, summary_table

    moved = run(load_scene(KEYFRAMES / "valley_gravity.yaml"))  # gravity's sag moves the keys (by design)
    degrees, distances = key_moves(moved)
    assert distances.min() > 1e-3
    table = summary_table(moved)
    assert "keys moved: worst crease (degrees)" in table
    assert "keys moved: worst corner " + " ".join(f"{d:.2g}" for d in distances) in " ".join(table.split())
    keys = report_dict(moved)["keys"]
    assert [k["moved_distance"] for k in keys] == pytest.approx(distances)
    assert [k["moved_degrees"] for k in keys] == pytest.approx(degrees)
    met = run(load_scene(KEYFRAMES / "valley_90.yaml"))
    assert "keys moved" not in summary_table(met)
    assert max(k["moved_distance"] for k in report_dict(met)["keys"]) <= 1e-9


def test_a_segment_carried_backward_meets_its_key_as_written():
    """The second way a popping segment is carried (without contact): from its key back toward the
    previous one; on a scene that does not pop it lands where the forward carry does."""
    from conftest import KEYFRAMES
    from origami_anim.correction import _carry_backward, _segments, prepared_solver
    from origami_anim.interpolation import schedule

    scene = load_scene(KEYFRAMES / "valley_90.yaml").with_correction(solver="kinematic")
    forward = run(scene)
    pattern, raw = scene.pattern, forward.raw
    plan = schedule(scene, forward.keys)
    solver = prepared_solver(pattern, raw, plan, scene.correction)
    out, iterations = solver.new_output(raw), np.zeros(raw.n_frames, dtype=int)
    segment = _segments(plan.carry_weights)[1]
    _carry_backward(solver, pattern, raw, plan.carry_weights, scene.correction, segment, out, iterations)
    backward = solver.carried_corners(pattern, out, segment)
    raw_corners = raw.corners(pattern)
    assert np.abs(backward[-1] - raw_corners[segment.stop - 1]).max() <= 1e-9  # the key it starts from
    assert (iterations[segment] == scene.correction.iterations).all()
    assert np.abs(backward - forward.corrected_corners()[segment]).max() <= 1e-6
