"""Gravity in units of the sheet: `sag` is the gap it opens where springs hold a face, its pull
fades out toward each key (the carry weights) so keys are met as written, and a run it leaves
worse than raw says so (stderr and report)."""
import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import KEYFRAMES, valley_scene
from origami_anim.cli import main
from origami_anim.effects.gravity import DEFAULT_SAG, sag_acceleration
from origami_anim.io.scene_file import load_scene
from origami_anim.model.scene import Effect
from origami_anim.pipeline import run


@pytest.mark.parametrize("sag", [0.01, 0.05])
def test_sag_is_the_gap_gravity_opens_pulling_a_held_face_off_its_hinge(sag):
    """The right half pulled straight away from its hinge (+x) while the left half is pinned: at rest
    the hinge is open by `sag` of the sheet's size times the share of gravity the frame feels (its
    carry weight: 0 on the keys, (n + 1 - j) / (n + 2 - j) on in-between j of n)."""
    scene = valley_scene(0.0, inbetweens=3, solver="semi-implicit", dt=0.5, iterations=400, carry=False)
    pull = Effect("gravity", {"sag": sag, "direction": (1.0, 0.0, 0.0)})
    result = run(replace(scene, effects=(pull, Effect("pin", {"faces": (0,)}))))
    gaps = result.corrected_metrics.gap_max
    share = np.array([0.0, 3 / 4, 2 / 3, 1 / 2, 0.0])
    assert gaps == pytest.approx(share * sag * scene.pattern.sheet_size, rel=0.02, abs=1e-12)


def test_sag_acceleration_scales_with_stiffness_and_sheet(valley_pattern):
    g = sag_acceleration(valley_pattern, 0.01, 1.0)
    assert g == pytest.approx(0.01 * valley_pattern.sheet_size * 2 / (2 * 0.5))  # two shared corners, half the mass
    assert sag_acceleration(valley_pattern, 0.01, 4.0) == pytest.approx(4 * g)


@pytest.mark.parametrize("solver", ["explicit", "semi-implicit"])
def test_gravity_leaves_keys_as_written_and_the_default_the_gap_as_the_bare_solver(solver):
    scene = valley_scene(90, inbetweens=30, solver=solver)
    bare = run(scene)
    held = run(replace(scene, effects=(Effect("gravity", {}), Effect("pin", {"faces": (0,)}))))
    keys = held.key_frames
    assert np.abs(held.corrected_corners()[keys] - held.raw_corners()[keys]).max() <= 1e-9
    assert held.corrected_metrics.gap_max.max() < bare.corrected_metrics.gap_max.max() + DEFAULT_SAG * 1.5
    # the older units, as the issue measured them: 9.81 sheet units per s^2 at k = 1 tears the hinge
    old = run(replace(scene, effects=(Effect("gravity", {"acceleration": 9.81}), Effect("pin", {"faces": (0,)}))))
    assert old.corrected_metrics.gap_max.max() > 2 * old.raw_metrics.gap_max.max()
    assert np.abs(old.corrected_corners()[keys] - old.raw_corners()[keys]).max() <= 1e-9  # even so, keys as written


def test_shipped_gravity_scene_droops_and_says_it_left_the_gap_worse(tmp_path, capsys):
    path = KEYFRAMES / "valley_gravity.yaml"
    result = run(load_scene(path))
    flap = ~np.isin(result.scene.pattern.face_of_corner, [0])
    droop = (result.corrected_corners() - result.raw_corners())[:, flap, 2]
    assert droop.min() < -0.1  # the flap trails below its written path
    assert np.abs(droop[result.key_frames]).max() <= 1e-9  # and meets both keys as written
    assert main(["report", str(path), "--json", "-o", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if "larger gap than the raw interpolation" in line]
    assert len(lines) == 1 and "with effects gravity, pin" in lines[0]
    worse = json.loads(out)["worse_than_raw"]
    assert worse["count"] > 0 and worse["effects"] == ["gravity", "pin"]
