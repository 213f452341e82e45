"""The command line as a person meets it: exit codes, one-line errors, nothing half-written."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import KEYFRAMES
from origami_anim.cli import main

BAD = sorted(p for p in (Path(__file__).parent / "bad_inputs").iterdir() if p.suffix in (".yaml", ".fold"))


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "origami_anim", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_every_bad_file_exits_2_with_located_lines_and_writes_nothing(path, tmp_path, capsys):
    code = main(["report", str(path), "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and all(line.startswith(str(path.parent)) or line.startswith(str(path)) for line in lines)
    assert list(tmp_path.iterdir()) == []


def test_a_real_process_prints_no_traceback(tmp_path):
    bad = next(p for p in BAD if p.name == "duplicate_key.yaml")
    result = run_cli("render", bad, "-o", tmp_path / "out.mp4")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[0].startswith(f"{bad}:9:")
    assert list(tmp_path.iterdir()) == []


def test_validate_all_shipped_scenes(capsys):
    scenes = sorted(KEYFRAMES.glob("*.yaml"))
    assert main(["validate", *map(str, scenes)]) == 0
    out = capsys.readouterr().out
    assert out.count(": valid:") == len(scenes)


def test_validate_mixed_files_reports_the_bad_and_exits_2(capsys):
    good = KEYFRAMES / "valley_90.yaml"
    bad = BAD[0]
    assert main(["validate", str(good), str(bad)]) == 2
    captured = capsys.readouterr()
    assert "valid" in captured.out and str(bad) in captured.err


def test_report_json_has_the_promised_fields(tmp_path, capsys):
    assert main(["report", str(KEYFRAMES / "valley_90.yaml"), "--json", "-o", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frames"] == 32
    for name in ("raw", "corrected"):
        seq = data["sequences"][name]
        for field in ("gap_max", "gap_rms", "penetrating_pairs", "penetration_depth"):
            assert len(seq[field]) == 32
    assert data["timing"]["correct_ms_per_frame"] >= 0
    assert data["tool"]["version"] and data["settings"]["correction"]["solver"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["valley_90.csv", "valley_90.json", "valley_90_report.png"]


def test_report_table_names_raw_and_corrected(tmp_path, capsys):
    assert main(["report", str(KEYFRAMES / "petal_fold.yaml"), "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "worst gap" in out and "corrected" in out and "frames with penetrations" in out


def test_overrides_reach_the_report(tmp_path, capsys):
    args = ["report", str(KEYFRAMES / "valley_90.yaml"), "--json", "-o", str(tmp_path), "--iterations", "3", "--no-carry"]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["settings"]["correction"]["iterations"] == 3 and data["settings"]["correction"]["carry"] is False
    assert set(data["iterations"]) == {3}


def test_unstable_step_refused_is_a_settings_error(tmp_path, capsys):
    scene = tmp_path / "refuse.yaml"
    text = (KEYFRAMES / "petal_fold_paper.yaml").read_text()
    assert "stability: substep" in text
    scene.write_text(text.replace("stability: substep", "stability: refuse"))
    out_dir = tmp_path / "out"
    assert main(["report", str(scene), "-o", str(out_dir)]) == 2
    err = capsys.readouterr().err
    assert "stability bound" in err and "Traceback" not in err
    assert not out_dir.exists()


@pytest.mark.slow
@pytest.mark.render
def test_render_end_to_end_writes_a_side_by_side_video(tmp_path, capsys):
    import imageio.v3 as iio
    import numpy as np

    out = tmp_path / "valley.mp4"
    assert main(["render", str(KEYFRAMES / "convergence_a.yaml"), "-q", "l", "-o", str(out), "--elevation", "25"]) == 0
    frames = np.stack(list(iio.imiter(out)))
    # 62 frames made at 30 fps, shown at the l preset's 15 fps: every other frame and the last
    assert len(frames) == 32
    assert frames.std(axis=(1, 2, 3)).min() > 5  # no blank frame
    half = frames.shape[2] // 2
    left, right = frames[:, :, :half].astype(int), frames[:, :, half:2 * half].astype(int)
    assert np.abs(left[16] - right[16]).mean() > 1  # mid-way the raw hinge is open, the corrected one closed
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["valley.csv", "valley.json", "valley.mp4", "valley_report.png"]


def test_every_shipped_scene_has_closed_keyframes():
    from origami_anim import load_scene, resolve_keyframes
    from origami_anim.metrics.gaps import gap_stats

    for path in sorted(KEYFRAMES.glob("*.yaml")):
        scene = load_scene(path)
        for key in resolve_keyframes(scene):
            gap_max, _ = gap_stats(scene.pattern, key.poses.corners(scene.pattern))
            assert gap_max[0] < 1e-12, f"{path.name}: key {key.spec.name!r} has a gap of {gap_max[0]:.3g}"


# ------------------------------------------------------------ issue 9: one range everywhere
@pytest.mark.parametrize("args, needle", [
    (["report", "{scene}", "--iterations", "1000000000"], "--iterations: must be 0..100000"),
    (["report", "{scene}", "--iterations", "-1"], "--iterations: must be 0..100000"),
    (["bench", "{scene}", "--repeats", "0"], "--repeats: must be 1 or more"),
    (["bench", "{scene}", "--repeats", "-3"], "--repeats: must be 1 or more"),
    (["bench", "{scene}", "--iterations", "0,1,1000000"], "each count must be 0..100000"),
    (["render", "{scene}", "--distance", "1e300"], "--distance: must be a positive number"),
    (["render", "{scene}", "--distance", "-1"], "--distance: must be a positive number"),
    (["render", "{scene}", "--still", "999"], "--still: frame 999 is out of range"),
    (["render", "{scene}", "--still", "-999"], "--still: frame -999 is out of range"),
    (["render", "{scene}", "--format", "gif", "-o", "{out}/v.mp4"], "would write GIF into a file named .mp4"),
    (["render", "{scene}", "--format", "mp4", "-o", "{out}/v.GIF"], "would write MP4 into a file named .gif"),
    (["render", "{scene}", "-o", "{out}/v.avi"], "'avi' is not a video format"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_out_of_range_settings_are_one_line_before_anything_runs(tmp_path, capsys, args, needle):
    scene = KEYFRAMES / "valley_90.yaml"
    code = main([a.format(scene=scene, out=tmp_path) for a in args] + ([] if "-o" in args else ["-o", str(tmp_path / "x")]))
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_iterations_override_accepts_the_schemas_range(tmp_path, capsys):
    from origami_anim.cli import apply_overrides, build_parser
    from origami_anim.io.scene_file import MAX_ITERATIONS, load_scene

    args = build_parser().parse_args(["report", str(KEYFRAMES / "valley_90.yaml"), "--iterations", str(MAX_ITERATIONS)])
    assert apply_overrides(load_scene(args.file), args).correction.iterations == MAX_ITERATIONS


@pytest.mark.parametrize("output, fmt", [("out.MP4", "mp4"), ("out.Gif", "gif"), ("out", "mp4"), (None, "mp4")])
def test_video_suffixes_are_read_in_any_case(output, fmt):
    from origami_anim.cli import build_parser, video_format

    args = build_parser().parse_args(["render", "s.yaml"] + (["-o", output] if output else []))
    assert video_format(args) == fmt


@pytest.mark.parametrize("still, frame", [(0, 0), (-1, 31), (31, 31), (-32, 0)])
def test_still_counts_from_the_end_as_the_api_does(still, frame):
    """`--still -1` was frame 0 on the CLI but the last frame in the API: it is the last in both."""
    from origami_anim.cli import build_parser, still_frame

    args = build_parser().parse_args(["render", "s.yaml", "--still", str(still)])
    assert still_frame(args, 32) == frame


# ---------------------------------------------------- issue 9: no NaN with exit 0, strict JSON
def test_a_non_finite_metric_is_exit_3_and_writes_nothing(tmp_path, capsys, monkeypatch):
    import numpy as np

    from origami_anim.metrics import measure

    real = measure.followed_angles  # what measuring follows the fold angles along the frames with

    def nan_angles(*args):
        degrees, through, depth = real(*args)
        return degrees * np.nan, through, depth

    monkeypatch.setattr(measure, "followed_angles", nan_angles)
    code = main(["report", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 3 and "numerical trouble" in err and "fold angles is NaN" in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_report_json_is_strict(tmp_path):
    done = run_cli("report", KEYFRAMES / "valley_90.yaml", "--json", "-o", tmp_path)
    assert done.returncode == 0
    json.loads(done.stdout, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    json.loads((tmp_path / "valley_90.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))


# ------------------------------------------------- issue 9, 11b: a correction worse than raw
WORSE = """origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation: {inbetweens: 20}
correction: {solver: explicit, stiffness: 50, damping: 0, dt: 0.01, iterations: 200, carry: true}
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
  - fold_angles: {"1-4": 170}
"""


def test_an_undamped_correction_that_opens_the_hinge_says_so(tmp_path, capsys):
    scene = tmp_path / "worse.yaml"
    scene.write_text(WORSE)
    code = main(["report", str(scene), "-o", str(tmp_path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0
    worse = json.loads(out)["worse_than_raw"]
    assert worse["count"] >= 1 and worse["worst_ratio"] > 1.5
    assert worse == json.loads((tmp_path / "worse.json").read_text())["worse_than_raw"]
    assert f"left {worse['count']} of 43 frames with a larger gap than the raw" in err
    assert f"frame {worse['worst_frame']}" in err


@pytest.mark.parametrize("solver", ["projection", "kinematic", pytest.param("explicit", marks=pytest.mark.slow),
                                    pytest.param("semi-implicit", marks=pytest.mark.slow)])
def test_every_solver_reports_its_frames_worse_than_raw(tmp_path, capsys, solver):
    from origami_anim.io.scene_file import load_scene
    from origami_anim.pipeline import run
    from origami_anim.report import worse_than_raw

    scene = tmp_path / "worse.yaml"
    settings = "stiffness: 50, damping: 0, dt: 0.01, " if solver in ("explicit", "semi-implicit") else ""
    scene.write_text(WORSE.replace("{solver: explicit, stiffness: 50, damping: 0, dt: 0.01, ",
                                   f"{{solver: {solver}, {settings}"))
    result = run(load_scene(scene))
    expected = worse_than_raw(result)
    assert expected["count"] == int((result.corrected_metrics.gap_max > result.raw_metrics.gap_max
                                     + expected["tolerance"]).sum())
    code = main(["report", str(scene), "-o", str(tmp_path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and json.loads(out)["worse_than_raw"]["count"] == expected["count"]
    assert ("larger gap than the raw" in err) == (expected["count"] > 0)


# -------------------------------------------------------- issue 9: messages that point the right way
def test_a_closed_stdout_pipe_ends_quietly_after_writing_everything(tmp_path):
    """`origami-anim report ... --json | head -c 10`: the reader goes away; all files are written,
    the exit is the command's own (0), and nothing is said about it."""
    proc = subprocess.Popen([sys.executable, "-m", "origami_anim", "report", str(KEYFRAMES / "valley_90.yaml"), "--json",
                             "-o", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "Exception ignored" not in err and "cannot write" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["valley_90.csv", "valley_90.json", "valley_90_report.png"]


def test_validate_into_a_closed_pipe_keeps_its_exit_code(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("origami-anim: 2\n")
    shell = (f"{sys.executable} -m origami_anim validate {KEYFRAMES / 'valley_90.yaml'} {KEYFRAMES / 'petal_fold.yaml'} "
             f"{bad} | head -c 1 > /dev/null; exit ${{PIPESTATUS[0]}}")
    done = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr and "unsupported format version" in done.stderr


def test_experiment_errors_name_what_failed(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = main(["experiment", "convergence", "-o", str(blocker / "out")])
    err = capsys.readouterr().err
    assert code == 2 and not err.startswith(":") and f"{blocker} is a file, not a folder" in err, err


# ----------------------------------------------------- issue 9: keyframes that cannot be folded
WATERBOMB = """origami-anim: 1
name: Waterbomb, unfoldable keys
pattern:
  vertices: [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5], [0.5, 0.5]]
  faces: [[8, 0, 4], [8, 4, 1], [8, 1, 5], [8, 5, 2], [8, 2, 6], [8, 6, 3], [8, 3, 7], [8, 7, 0]]
  assignments: {"0-8": V, "1-8": V, "2-8": V, "3-8": V, "4-8": M, "5-8": M, "6-8": M, "7-8": M}
animation: {inbetweens: 6}
correction: {solver: kinematic, iterations: 50}
keyframes:
  - pose: flat
  - name: all at 90
    fold_angles: {"0-8": 90, "1-8": 90, "2-8": 90, "3-8": 90, "4-8": -90, "5-8": -90, "6-8": -90, "7-8": -90}
"""


def test_validate_gives_each_keys_closure_gap_and_warns_on_an_unfoldable_key(tmp_path, capsys):
    scene = tmp_path / "waterbomb.yaml"
    scene.write_text(WATERBOMB)
    assert main(["validate", str(scene)]) == 0  # warnings do not change the exit code
    out, err = capsys.readouterr()
    assert "key closure gaps 0, 0.7" in out
    (warning,) = err.strip().splitlines()
    assert warning.startswith(f"{scene}:11:5: keyframes[1]: warning: key 1 ('all at 90') cannot be folded rigidly")


def test_validate_warns_when_an_angle_contradicts_the_assignment(tmp_path, capsys):
    scene = tmp_path / "valley.yaml"
    scene.write_text((KEYFRAMES / "valley_90.yaml").read_text().replace('fold_angles: {"1-4": 90}',
                                                                        'fold_angles: {"4-1": -90}'))
    assert main(["validate", str(scene)]) == 0
    out, err = capsys.readouterr()
    assert "key closure gaps 0, " in out
    (warning,) = err.strip().splitlines()
    assert ": keyframes[1].fold_angles.4-1: warning: -90 folds crease 1-4 as a mountain (negative), but the pattern " \
           "assigns it V" in warning
    assert LINE.match(warning), warning


LINE = __import__("re").compile(r"^[^\n:]+:\d+:\d+: [^:]+: warning: .+$")


def test_a_foldable_scene_gets_no_warning(capsys):
    assert main(["validate", str(KEYFRAMES / "valley_90.yaml"), str(KEYFRAMES / "petal_fold.yaml")]) == 0
    assert capsys.readouterr().err == ""


def test_report_says_per_crease_when_the_correction_moved_a_key(tmp_path, capsys):
    from origami_anim.io.key_checks import KEY_ANGLE_TOLERANCE

    scene = tmp_path / "waterbomb.yaml"
    scene.write_text(WATERBOMB)
    assert main(["report", str(scene), "-o", str(tmp_path), "--json"]) == 0
    out, err = capsys.readouterr()
    keys = json.loads(out)["keys"]
    assert [k["frame"] for k in keys] == [0, 7] and keys[0]["closure_gap"] == 0 and keys[1]["closure_gap"] > 0.5
    moved = keys[1]["moved_creases"]
    assert moved and all(abs(m["corrected"] - m["written"]) > KEY_ANGLE_TOLERANCE for m in moved)
    assert "note: key 1 ('all at 90') (frame 7): the corrected pose differs from the written one" in err
    assert f"{moved[0]['crease']} written {moved[0]['written']:g}, corrected {moved[0]['corrected']:.1f}" in err
    assert "cannot be folded rigidly" in err


def test_report_of_a_key_kept_as_written_has_no_note(tmp_path, capsys):
    assert main(["report", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert all(not k["moved_creases"] and not k["assignment_conflicts"] for k in json.loads(out)["keys"])
    assert "note:" not in err and "warning:" not in err


def test_a_gif_too_large_to_hold_is_refused_with_the_estimate(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ORIGAMI_ANIM_MEMORY_MB", "50")  # valley_90 at m: 32 frames x 2.8 MB = 88 MB
    code = main(["render", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path / "v.gif")])
    err = capsys.readouterr().err
    assert code == 2 and "held in memory until it is written" in err and "ORIGAMI_ANIM_MEMORY_MB=" in err, err
    assert list(tmp_path.iterdir()) == []
