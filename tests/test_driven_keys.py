"""Driven keys: the listed creases held, the rest solved so the key closes; fold percentages.

The Petal fold's reference table (shared/reference/test-folds.md) is rebuilt here from its
formulas, and the driven scene must resolve to it to 1e-6 degrees."""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import origami_anim as oa
from conftest import KEYFRAMES
from origami_anim.cli import main
from origami_anim.errors import SceneError
from origami_anim.io.scene_file import load_scene
from origami_anim.model import generators
from origami_anim.model.closure import GAP_TOLERANCE, ClosureError, close_key
from origami_anim.model.keyframes import KeyClosureError, resolve_keyframes, resolved_scene
from origami_anim.model.scene import KeyframeSpec, Scene
from origami_anim.solvers.kinematic import KinematicState, kinematic_step

DRIVEN = KEYFRAMES / "petal_fold_driven.yaml"
FULL = KEYFRAMES / "petal_fold.yaml"
MIURA = KEYFRAMES / "miura_percent.yaml"
BIRD = KEYFRAMES / "bird_base_driven.yaml"

# Petal fold creases by role (vertices: 0 c1, 1 c2, 2 c3, 3 c4, 4 C, 5 M1, ..., 9 K1, ..., 12 K4)
MIDLINES_C_K = ("4-9", "4-10", "4-11", "4-12")
UPPER_MIDLINES = ("5-9", "8-12")  # K1-M1, K4-M4
LOWER_MIDLINES = ("6-10", "7-11")  # K2-M2, K3-M3
DIAGONALS_FOLDED = ("1-4", "3-4")  # C-c2, C-c4
KITE = ("0-9", "0-12", "1-9", "3-12")  # c1-K1, c1-K4, c2-K1, c4-K4
HINGE = "9-12"
BACK_FLAP = ("10-11", "2-10", "2-11", "1-10", "3-11")


def petal_reference(hinge_degrees: float) -> dict:
    """Every crease of the Petal fold with the hinge at `hinge_degrees`, from test-folds.md."""
    rho_h = np.radians(hinge_degrees)
    kite = -np.degrees(2 * np.arctan(np.sin(np.pi / 8) * np.tan(rho_h / 2)))
    table = {c: -180.0 for c in MIDLINES_C_K + LOWER_MIDLINES}
    table.update({c: 180.0 for c in DIAGONALS_FOLDED})
    table.update({c: -(180.0 - hinge_degrees) for c in UPPER_MIDLINES})
    table.update({c: kite for c in KITE})
    table.update({c: 0.0 for c in BACK_FLAP})
    table[HINGE] = float(hinge_degrees)
    return table


def degrees(key) -> dict:
    return key.degrees


def assert_angles(key, expected: dict, tolerance=1e-6):
    got = degrees(key)
    assert set(got) == set(expected)
    worst = max(abs(got[c] - expected[c]) for c in expected)
    assert worst <= tolerance, {c: (got[c], expected[c]) for c in expected if abs(got[c] - expected[c]) > tolerance}


@pytest.fixture(scope="module")
def driven():
    return load_scene(DRIVEN)


@pytest.fixture(scope="module")
def driven_keys(driven):
    return resolve_keyframes(driven)


# ------------------------------------------------------------------ the Petal fold
def test_the_reference_table_is_what_the_fully_written_scene_says():
    keys = resolve_keyframes(load_scene(FULL))
    for key, hinge in zip(keys, (0, 90, 180)):
        assert_angles(key, petal_reference(hinge), 1e-9)


def test_the_driven_petal_fold_resolves_to_the_reference_table(driven_keys):
    assert petal_reference(90)["0-9"] == pytest.approx(-41.882040944487684, abs=1e-12)
    for key, hinge in zip(driven_keys, (0, 90, 180)):
        assert_angles(key, petal_reference(hinge))
        assert key.gap <= GAP_TOLERANCE


def test_the_driven_keys_name_only_the_hinge(driven):
    assert [dict(k.fold_angles) for k in driven.keyframes] == [{}, {HINGE: 90.0}, {HINGE: 180.0}]
    assert driven.keyframes[0].fold == 1.0 and all(k.driven for k in driven.keyframes)


def test_the_driven_keys_equal_the_written_ones_and_place_the_faces_alike(driven_keys):
    for mine, written in zip(driven_keys, resolve_keyframes(load_scene(FULL))):
        assert np.degrees(np.abs(mine.angles - written.angles)).max() <= 1e-6
        assert np.abs(mine.poses.pos - written.poses.pos).max() <= 1e-9
        assert np.abs(np.abs((mine.poses.rot * written.poses.rot).sum(-1)) - 1).max() <= 1e-12


def test_the_same_animation_as_the_written_scene(driven):
    short = lambda s: replace(s, animation=replace(s.animation, inbetweens=12))  # noqa: E731
    mine, written = oa.run(short(driven)), oa.run(short(load_scene(FULL)))
    assert np.abs(mine.raw_corners() - written.raw_corners()).max() <= 1e-9
    assert np.abs(mine.corrected_corners() - written.corrected_corners()).max() <= 1e-8
    assert mine.corrected_metrics.gap_max.max() <= 1e-8


@pytest.mark.parametrize("hinge", [30.0, 135.0])
def test_any_hinge_angle_gives_the_mechanism_of_the_reference(driven, hinge):
    keys = driven.keyframes[:1] + (KeyframeSpec(name="lifted", fold_angles={HINGE: hinge}, root=3, solve="rest"),)
    assert_angles(resolve_keyframes(replace(driven, keyframes=keys))[1], petal_reference(hinge))


def test_folding_back_continues_the_same_branch(driven):
    """Lift to 120, lower to 40: each key is the reference at its hinge angle, no crease flips side."""
    keys = driven.keyframes[:1] + tuple(KeyframeSpec(name=f"{h}", fold_angles={HINGE: h}, root=3, solve="rest")
                                        for h in (120.0, 40.0, 160.0))
    resolved = resolve_keyframes(replace(driven, keyframes=keys))
    for key, hinge in zip(resolved[1:], (120.0, 40.0, 160.0)):
        assert_angles(key, petal_reference(hinge))


def test_a_partial_key_without_solve_keeps_the_old_meaning_and_its_gap_shows(driven):
    keys = tuple(replace(k, solve="none") for k in driven.keyframes)
    keys = (replace(keys[0], fold=None, fold_except={}, fold_angles=petal_reference(0)),) + keys[1:]
    resolved = resolve_keyframes(replace(driven, keyframes=keys))
    assert degrees(resolved[1])["0-9"] == 0.0  # kept from the key before
    assert resolved[1].gap > 0.01  # and the key does not close: --show-keys says so


# ------------------------------------------------------------------ the bird base
def mirrored(crease: str) -> str:
    """The crease (x, y) -> (1 - x, 1 - y) maps `crease` to, on the Petal fold's vertices."""
    image = {0: 2, 1: 3, 2: 0, 3: 1, 4: 4, 5: 7, 6: 8, 7: 5, 8: 6, 9: 11, 10: 12, 11: 9, 12: 10}
    i, j = sorted(image[int(v)] for v in crease.split("-"))
    return f"{i}-{j}"


def bird_reference(hinge_degrees: float) -> dict:
    """Both flaps petal-folded: the front flap's table and its mirror image on the back flap."""
    front = petal_reference(hinge_degrees)
    table = dict(front)
    table.update({mirrored(c): front[c] for c in KITE + UPPER_MIDLINES + (HINGE,)})
    return table


def test_the_bird_base_is_both_petal_folds_and_its_keys_close():
    scene = load_scene(BIRD)
    assert [dict(k.fold_angles) for k in scene.keyframes][1:] == [{HINGE: 90.0, "10-11": 90.0},
                                                                  {HINGE: 180.0, "10-11": 180.0}]
    for key, hinge in zip(resolve_keyframes(scene), (0, 90, 180)):
        assert_angles(key, bird_reference(hinge))
        assert key.gap <= GAP_TOLERANCE


def test_origami_simulators_bird_base_folds_to_its_targets():
    """birdBase.svg's pattern (kite points at 3/14, no hinges): M and V creases to 180, the
    diagonals (drawn at half opacity) to 90; the fold to 100% from flat closes on those targets."""
    a = 3 / 14
    vertices = [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5],
                [0.5, a], [1 - a, 0.5], [0.5, 1 - a], [a, 0.5]]
    faces, assignments = [], {}
    for s in range(4):  # the triangle corner s, corner s + 1, centre: its edge midpoint 5 + s, kite point 9 + s
        c0, c1, m, k = s, (s + 1) % 4, 5 + s, 9 + s
        faces += [[c0, m, k], [m, c1, k], [c1, 4, k], [4, c0, k]]
        assignments.update({(m, k): "V", (c0, k): "M", (c1, k): "M", (4, k): "M", (c0, 4): "V"})
    pattern = oa.CreasePattern(vertices, faces, {tuple(sorted(e)): v for e, v in assignments.items()})
    diagonals = {f"{c}-4": 0.5 for c in range(4)}
    keys = (KeyframeSpec(name="flat", flat=True), KeyframeSpec(name="folded", fold=1.0, fold_except=diagonals, root=3))
    key = resolve_keyframes(Scene("bird base (Origami Simulator)", pattern, keys))[1]
    assert key.gap <= GAP_TOLERANCE
    for name, value in key.degrees.items():
        assert value == pytest.approx(90.0 if name in diagonals else 180.0 * np.sign(value), abs=1e-6)


EXAMPLES = next((p / "shared" / "examples" for p in KEYFRAMES.parents if (p / "shared" / "examples").is_dir()), None)


@pytest.mark.skipif(EXAMPLES is None, reason="shared/examples not present")
def test_an_svg_pattern_folds_by_percentage_to_its_opacities(tmp_path):
    """birdBase.svg itself: `fold: 1` takes the SVG's targets (the diagonals' opacity 0.5: 90)."""
    (tmp_path / "birdBase.svg").write_text((EXAMPLES / "origami-simulator" / "birdBase.svg").read_text())
    (tmp_path / "scene.yaml").write_text("origami-anim: 1\npattern: {svg: birdBase.svg}\nkeyframes:\n"
                                         "  - {pose: flat}\n  - {fold: 0.5}\n  - {fold: 1}\n")
    scene = load_scene(tmp_path / "scene.yaml")
    keys = resolve_keyframes(scene)
    targets = np.radians([scene.keyframes[2].fold_targets[n] for n in scene.pattern.crease_names])
    assert sorted(set(np.abs(np.degrees(targets)).round(6))) == [90.0, 180.0]
    assert all(k.gap <= GAP_TOLERANCE for k in keys)
    assert np.abs(keys[2].angles - targets).max() <= np.radians(1e-6)


# ------------------------------------------------------------------ resolved scene, CLI
def test_resolved_scene_writes_every_key_in_full_and_resolves_the_same(driven, driven_keys):
    frozen = resolved_scene(driven)
    assert not any(k.driven for k in frozen.keyframes)
    for spec, key in zip(frozen.keyframes, driven_keys):
        assert set(spec.fold_angles) == set(driven.pattern.crease_names)
        assert spec.name == key.spec.name and spec.root == key.root
    for a, b in zip(resolve_keyframes(frozen), driven_keys):
        assert np.abs(a.angles - b.angles).max() <= 1e-14  # through degrees and back
        assert np.abs(a.poses.pos - b.poses.pos).max() <= 1e-12


def test_save_scene_freezes_the_resolved_keys(tmp_path, driven_keys, capsys):
    out = tmp_path / "frozen.yaml"
    assert main(["export", str(DRIVEN), "--save-scene", str(out)]) == 0
    frozen = load_scene(out)
    assert not any(k.driven for k in frozen.keyframes)
    assert all(len(k.fold_angles) == 20 for k in frozen.keyframes)
    for a, b in zip(resolve_keyframes(frozen), driven_keys):
        assert np.abs(a.angles - b.angles).max() <= 1e-14


def test_validate_show_keys_prints_every_crease_per_key(capsys):
    assert main(["validate", "--show-keys", str(DRIVEN)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["crease", "preliminary", "base", "flap", "half", "lifted", "petal", "folded"]
    rows = {line.split()[0]: line.split()[1:] for line in lines[2:]}
    assert rows["0-9"] == ["0", "-41.882040944", "-180"]
    assert rows[HINGE] == ["0", "90*", "180*"]  # * marks what the key lists
    assert rows["5-9"] == ["-180", "-90", "0"]
    assert len(rows) == 20 + 1 and all(float(g) <= GAP_TOLERANCE for g in rows["gap"])


# ------------------------------------------------------------------ Miura-ori by percentage
def test_a_miura_ori_folded_by_percentage_lands_on_its_rigid_motion():
    scene = load_scene(MIURA)
    assert [k.fold for k in scene.keyframes] == [0.0, 0.5, 1.0] and not any(k.fold_angles for k in scene.keyframes)
    pattern = scene.pattern
    straight = np.abs(generators._crease_directions(pattern)[:, 1]) < 1e-12
    keys = resolve_keyframes(scene)
    for key in keys:
        assert key.gap <= GAP_TOLERANCE
        zigzag = np.abs(key.angles[~straight])
        assert np.ptp(zigzag) <= 1e-9
        assert np.abs(key.angles - generators.miura_fold_angles(pattern, zigzag[0])).max() <= 1e-9
    assert np.abs(keys[0].angles).max() == 0.0
    assert np.abs(np.abs(keys[2].angles) - np.pi).max() <= 1e-9
    # half of every target does not close; the key is solved off it, between the two halves' 90
    half = np.degrees(np.abs(keys[1].angles))
    assert half[~straight][0] > 90 > half[straight][0]


def test_fold_exceptions_hold_back_the_creases_they_name():
    pattern = generators.miura_ori(3, 2)
    straight = [n for n, s in zip(pattern.crease_names, np.abs(generators._crease_directions(pattern)[:, 1]) < 1e-12) if s]
    keys = (KeyframeSpec(name="flat", flat=True),
            KeyframeSpec(name="zigzag only", fold=0.5, fold_except=dict.fromkeys(straight, 0.0)))
    key = resolve_keyframes(Scene("m", pattern, keys))[1]
    # a Miura-ori is one mechanism: straight creases at 0 force the zigzag ones flat too
    assert key.gap <= GAP_TOLERANCE and np.abs(key.angles).max() <= 1e-6


def test_fold_targets_from_a_fold_file(tmp_path):
    """A FOLD file's edges_foldAngle is the target: 0.5 of a 120-degree valley is 60, not 90."""
    (tmp_path / "diagonal.fold").write_text(json.dumps({
        "file_spec": 1.1, "frame_classes": ["creasePattern"], "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [3, 1]], "edges_assignment": ["B", "B", "B", "B", "V"],
        "edges_foldAngle": [0, 0, 0, 0, 120], "faces_vertices": [[0, 1, 3], [1, 2, 3]]}))
    (tmp_path / "scene.yaml").write_text("origami-anim: 1\npattern: {fold: diagonal.fold}\nkeyframes:\n"
                                         "  - {pose: flat}\n  - {fold: 0.5}\n  - {fold: 1}\n")
    scene = load_scene(tmp_path / "scene.yaml")
    assert scene.keyframes[1].fold_targets == {"1-3": 120.0}
    assert [k.degrees["1-3"] for k in resolve_keyframes(scene)] == pytest.approx([0.0, 60.0, 120.0], abs=1e-9)
    # written with the pattern inline, the key keeps its targets: `fold: {amount, targets}`
    again = load_scene(scene.to_yaml(tmp_path / "written.yaml"))
    assert again.keyframes == scene.keyframes
    assert "targets: {1-3: 120.0}" in (tmp_path / "written.yaml").read_text()


# ------------------------------------------------------------------ refusals
def write_variant(tmp_path, old: str, new: str) -> Path:
    text = DRIVEN.read_text()
    assert old in text
    path = tmp_path / "variant.yaml"
    path.write_text(text.replace(old, new))
    return path


def test_listed_angles_that_cannot_close_are_one_located_line_naming_the_crease(tmp_path, capsys):
    path = write_variant(tmp_path, 'fold_angles: {"9-12": 90}', 'fold_angles: {"9-12": 90, "0-9": -10}')
    assert main(["validate", str(path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    line_no = next(n for n, text in enumerate(path.read_text().splitlines(), 1) if '"0-9": -10' in text)
    assert line.startswith(f"{path}:{line_no}:")
    assert "keyframes[1].fold_angles.0-9" in line and "smallest gap reached is" in line
    assert "conflicts most: 0-9" in line


def test_a_held_angle_against_its_assignment_is_refused(tmp_path, capsys):
    path = write_variant(tmp_path, 'fold_angles: {"9-12": 90}', 'fold_angles: {"9-12": -40}')
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "crease 9-12 is assigned valley" in err and "-40" in err


def test_a_run_refuses_a_driven_key_that_cannot_close(driven):
    keys = driven.keyframes[:1] + (KeyframeSpec(name="bad", fold_angles={HINGE: 90, "0-9": -10}, root=3, solve="rest"),)
    with pytest.raises(KeyClosureError, match=r"keyframes\[1\] \(bad\): no closed key") as e:
        oa.run(replace(driven, keyframes=keys))
    assert e.value.exit_code == 2 and e.value.error.crease == "0-9"


def test_held_creases_all_round_a_vertex_must_agree(driven):
    """Every crease round C listed: one of them is outside any spanning tree, decided by the others."""
    ring = {"1-4": 180.0, "3-4": 180.0, "4-9": -180.0, "4-10": -180.0, "4-11": -180.0, "4-12": -180.0}
    keys = (KeyframeSpec(name="all round C", fold_angles=ring, root=3, solve="rest"),)
    (key,) = resolve_keyframes(replace(driven, keyframes=keys))
    assert key.gap <= GAP_TOLERANCE
    assert all(abs(key.degrees[c] - v) <= 1e-6 for c, v in ring.items())
    keys = (KeyframeSpec(name="off", fold_angles={**ring, "4-12": -150.0}, root=3, solve="rest"),)
    with pytest.raises(KeyClosureError, match=r"keyframes\[0\] \(off\)"):
        resolve_keyframes(replace(driven, keyframes=keys))


@pytest.mark.parametrize("old, new, message", [
    ("fold: {amount: 1, except: {petal: 0}}", "fold: 1.5", "less than or equal to 1"),
    ("except: {petal: 0}", "except: {petals: 0}", "neither a crease name 'i-j' nor a crease group"),
    ("except: {petal: 0}", 'except: {"0-4": 0}', "0-4 is not a crease"),
    ('petal: ["0-9",', 'petal: ["0-99",', "0-99 is not a crease"),
    ("    fold: {amount: 1, except: {petal: 0}}", "    fold: 1\n    pose: flat", "cannot also give pose: flat"),
    ("solve: rest", "solve: everything", "solve"),
])
def test_bad_driven_key_fields_are_located(tmp_path, old, new, message):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert message in str(e.value)
    assert all(p.line is not None for p in e.value.problems)


def test_the_scene_wide_default_leaves_a_flat_key_alone(tmp_path):
    path = write_variant(tmp_path, "  - name: preliminary base\n    root: 3\n    fold: {amount: 1, except: {petal: 0}}",
                         "  - {name: flat, pose: flat}\n  - name: preliminary base\n    root: 3\n"
                         "    fold: {amount: 1, except: {petal: 0}}")
    scene = load_scene(path)
    assert [k.driven for k in scene.keyframes] == [False, True, True, True]
    assert_angles(resolve_keyframes(scene)[1], petal_reference(0))


def test_the_scene_wide_default_and_a_key_that_opts_out(tmp_path):
    path = write_variant(tmp_path, '    fold_angles: {"9-12": 180}', '    fold_angles: {"9-12": 180}\n    solve: none')
    scene = load_scene(path)
    assert [k.solve for k in scene.keyframes] == ["rest", "rest", "none"]
    last = resolve_keyframes(scene)[2]
    assert degrees(last)["0-9"] == pytest.approx(petal_reference(90)["0-9"], abs=1e-9)  # kept, not solved


# ------------------------------------------------------------------ the solve itself
def test_fixed_tree_angles_do_not_move_and_the_rest_close(petal_scene):
    keys = resolve_keyframes(petal_scene)
    pattern = petal_scene.pattern
    start = keys[1].angles.copy()
    hinge = pattern.crease_index[HINGE]
    start[hinge] = np.radians(100)
    state = KinematicState(pattern, oa.forward(pattern, start[None], 3), root=3)
    state.angles = start[None].copy()
    tree = state.tree.crease[state.tree.order[1:]]
    fixed = tree == hinge
    for _ in range(40):
        kinematic_step(state, fixed=fixed)
    assert state.angles[0, hinge] == np.radians(100)
    assert np.degrees(state.angles[0, pattern.crease_index["0-9"]]) == pytest.approx(petal_reference(100)["0-9"], abs=1e-6)


def test_close_key_with_nothing_held_keeps_a_closed_key(petal_scene):
    keys = resolve_keyframes(petal_scene)
    held = np.zeros(petal_scene.pattern.n_creases, bool)
    closure = close_key(petal_scene.pattern, keys[1].angles, keys[1].angles, held, root=3)
    assert np.array_equal(closure.angles, keys[1].angles) or np.abs(closure.angles - keys[1].angles).max() <= 1e-12


def test_closure_error_carries_gap_and_crease(petal_scene):
    keys = resolve_keyframes(petal_scene)
    pattern = petal_scene.pattern
    goal = keys[0].angles.copy()
    held = np.zeros(pattern.n_creases, bool)
    for name, value in ((HINGE, 90.0), ("0-9", -10.0)):
        goal[pattern.crease_index[name]], held[pattern.crease_index[name]] = np.radians(value), True
    with pytest.raises(ClosureError) as e:
        close_key(pattern, keys[0].angles, goal, held, root=3)
    assert e.value.gap > GAP_TOLERANCE and e.value.crease == "0-9"
