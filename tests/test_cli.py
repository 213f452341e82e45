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
