"""A scene built in Python is checked as the scene-file loader checks a file (issue 10's "API in
step with files"): `oa.validate(scene)` and `oa.run(scene)` raise one SceneError listing every problem."""
from __future__ import annotations

import pytest

import origami_anim as oa
from origami_anim.errors import SceneError
from origami_anim.model.generators import grid_scene, miura_scene

from conftest import shipped_scenes, valley_scene


def _bad_scene():
    pattern = oa.CreasePattern([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]],
                               [[0, 1, 4, 5], [1, 4, 3, 2]], {(0, 2): "V"})  # second face clockwise
    keys = (oa.KeyframeSpec(flat=True), oa.KeyframeSpec(fold_angles={"1-3": 90, "one-four": 10}, root=5))
    return oa.Scene("bad", pattern, keys)


def test_validate_lists_every_problem_of_a_scene_built_in_code():
    with pytest.raises(SceneError) as e:
        oa.validate(_bad_scene())
    fields = [p.field for p in e.value.problems]
    assert fields == ["pattern.faces[1]", "pattern.assignments[0-2]", "keyframes[1].fold_angles[1-3]",
                      "keyframes[1].fold_angles[one-four]", "keyframes[1].root"]
    text = str(e.value)
    assert "clockwise" in text and "not a side of any face" in text and "is not a crease" in text
    assert all(line.startswith("<scene bad>: ") for line in text.splitlines())


def test_run_refuses_the_scene_instead_of_failing_deep_inside():
    with pytest.raises(SceneError, match="1-3 is not a crease"):
        oa.run(_bad_scene())


@pytest.mark.parametrize("scene", [*map(oa.load_scene, shipped_scenes()), valley_scene(), miura_scene(3, 2),
                                   grid_scene(2, 2)], ids=lambda s: s.name)
def test_sound_scenes_validate(scene):
    assert oa.validate(scene) is scene


def test_validate_includes_what_the_solver_refuses():
    from origami_anim.model.scene import Effect

    scene = valley_scene().with_correction(solver="projection")
    gravity = Effect("gravity", {"acceleration": 9.81, "direction": (0.0, 0.0, -1.0), "vector": (0.0, 0.0, -9.81)})
    from dataclasses import replace

    with pytest.raises(SceneError, match="gravity"):
        oa.validate(replace(scene, effects=(gravity,)))
