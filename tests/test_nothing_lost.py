"""Nothing lost (issue 4, section 3): interrupted or out-of-disk writes keep the previous outputs and
leave no partial files; the same input gives the same report; the report says how it was made.

Failures are injected where they really happen: in the write of the bytes (Path.write_text,
matplotlib's savefig, imageio's frame writers), after some of the bytes are already on disk.
"""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

import origami_anim
from conftest import KEYFRAMES, ROOT, valley_scene
from origami_anim import cli, report, run
from origami_anim.io import atomic
from origami_anim.model.scene import AnimationSettings, Correction, Effect

PETAL = KEYFRAMES / "petal_fold.yaml"


def enospc(path="") -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


def partial_files(directory: Path) -> list[str]:
    return sorted(p.name for p in Path(directory).rglob("*") if ".partial-" in p.name or p.name.startswith(".tmp"))


def snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(Path(directory).iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def small_run():
    return run(valley_scene(90, inbetweens=4, solver="projection"))


@pytest.fixture(scope="module")
def other_run():
    """A different run: every one of its report files differs from small_run's."""
    return run(valley_scene(60, inbetweens=6, solver="projection"))


@pytest.fixture(scope="module")
def old_report_files(tmp_path_factory, small_run):
    directory = tmp_path_factory.mktemp("report")
    paths = report.write_report(small_run, directory, "fold")
    assert len(paths) == 3 and all(p.exists() for p in paths)
    return snapshot(directory)


@pytest.fixture
def old_report(tmp_path, old_report_files):
    """A directory holding a complete earlier report, and its bytes."""
    for name, data in old_report_files.items():
        (tmp_path / name).write_bytes(data)
    return tmp_path, snapshot(tmp_path)


# ------------------------------------------------------------------- failing in the write itself
def fail_text_writes(monkeypatch, suffix: str, error: BaseException):
    """Path.write_text of files ending in `suffix` writes half its text, then raises `error`."""
    real = Path.write_text

    def half_then_fail(self, data, *args, **kwargs):
        if self.name.endswith(suffix):
            real(self, data[: len(data) // 2], *args, **kwargs)
            raise error
        return real(self, data, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", half_then_fail)


def fail_png_writes(monkeypatch, error: BaseException):
    """matplotlib's savefig writes a few bytes of the PNG, then raises `error`."""
    import matplotlib.figure

    def some_bytes_then_fail(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"\x89PNG\r\n\x1a\n partial")
        raise error

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", some_bytes_then_fail)


def inject(monkeypatch, target: str, error: BaseException):
    if target == "png":
        fail_png_writes(monkeypatch, error)
    else:
        fail_text_writes(monkeypatch, f".{target}", error)


@pytest.mark.parametrize("target", ["csv", "json", "png"])
@pytest.mark.parametrize("error", [enospc(), KeyboardInterrupt()], ids=["ENOSPC", "SIGINT"])
def test_report_write_failure_keeps_old_files_and_leaves_no_partial(monkeypatch, old_report, other_run, target, error):
    """Whichever of the three files fails, all three earlier ones stay: no half-old, half-new report."""
    directory, before = old_report
    inject(monkeypatch, target, error)
    with pytest.raises(type(error)):
        report.write_report(other_run, directory, "fold")
    assert partial_files(directory) == []
    assert snapshot(directory) == before  # every earlier file byte for byte


def test_report_rewrite_replaces_every_file(old_report, other_run):
    directory, before = old_report
    report.write_report(other_run, directory, "fold")
    after = snapshot(directory)
    assert after.keys() == before.keys() and all(after[k] != before[k] for k in before)
    assert partial_files(directory) == []


@pytest.mark.parametrize("error", [enospc(), KeyboardInterrupt()], ids=["ENOSPC", "SIGINT"])
def test_atomic_path_keeps_the_old_file_on_any_failure(tmp_path, error):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old and complete")
    with pytest.raises(type(error)):
        with atomic.atomic_path(target) as tmp:
            tmp.write_bytes(b"new but hal")
            raise error
    assert target.read_bytes() == b"old and complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_atomic_path_replaces_only_when_complete(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with atomic.atomic_path(target) as tmp:
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"  # not yet
    assert target.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


# ----------------------------------------------------------------------------------- the video
class FailingWriter:
    """Wraps a real imageio frame writer: writes `good` frames, then raises on the next one."""

    def __init__(self, real, good: int, error: BaseException):
        self.real, self.good, self.error, self.count = real, good, error, 0

    def _maybe_fail(self):
        self.count += 1
        if self.count > self.good:
            raise self.error

    def append_data(self, frame, *args, **kwargs):  # imageio.v2 get_writer
        self._maybe_fail()
        return self.real.append_data(frame, *args, **kwargs)

    def write(self, frame, *args, **kwargs):  # imageio.v3 imopen (gif)
        self._maybe_fail()
        return self.real.write(frame, *args, **kwargs)

    def frames(self):
        """The same for imageio-ffmpeg's write_frames generator (mp4): a generator around it."""
        self.real.send(None)
        try:
            while True:
                frame = yield
                self._maybe_fail()
                self.real.send(frame)
        finally:
            self.real.close()

    def __getattr__(self, name):
        return getattr(self.real, name)


def fail_video_writes(monkeypatch, error: BaseException, good: int = 2) -> list:
    """Every way the renderer may write frames (imageio.v2, imageio.v3, imageio-ffmpeg) fails
    after `good` frames; the wrappers made are listed in the returned list."""
    import imageio.v2
    import imageio.v3
    import imageio_ffmpeg

    made = []
    real_get_writer, real_imopen, real_write_frames = imageio.v2.get_writer, imageio.v3.imopen, imageio_ffmpeg.write_frames

    def get_writer(*args, **kwargs):
        made.append(FailingWriter(real_get_writer(*args, **kwargs), good, error))
        return made[-1]

    def imopen(*args, **kwargs):
        made.append(FailingWriter(real_imopen(*args, **kwargs), good, error))
        return made[-1]

    def write_frames(*args, **kwargs):
        made.append(FailingWriter(real_write_frames(*args, **kwargs), good, error))
        return made[-1].frames()

    monkeypatch.setattr(imageio.v2, "get_writer", get_writer)
    monkeypatch.setattr(imageio.v3, "imopen", imopen)
    monkeypatch.setattr(imageio_ffmpeg, "write_frames", write_frames)
    return made


def render_small(small_run, path, **kwargs):
    from origami_anim.render import render_comparison

    return render_comparison(small_run.scene.pattern, small_run.raw_corners(), small_run.corrected_corners(), path,
                             quality="l", progress=False, **kwargs)


@pytest.fixture(scope="module")
def old_videos(tmp_path_factory, small_run):
    directory = tmp_path_factory.mktemp("videos")
    return {fmt: render_small(small_run, directory / f"fold.{fmt}").path.read_bytes() for fmt in ("mp4", "gif")}


@pytest.mark.render
@pytest.mark.parametrize("fmt", ["mp4", "gif"])
@pytest.mark.parametrize("error", [enospc(), KeyboardInterrupt()], ids=["ENOSPC", "SIGINT"])
def test_video_write_failure_keeps_the_old_video(monkeypatch, tmp_path, small_run, old_videos, fmt, error):
    video = tmp_path / f"fold.{fmt}"
    video.write_bytes(old_videos[fmt])
    before = video.read_bytes()
    made = fail_video_writes(monkeypatch, error)
    with pytest.raises(type(error)):
        render_small(small_run, video)
    assert made and made[0].count > made[0].good  # the failure happened mid-video, frames written before it
    assert video.read_bytes() == before
    assert partial_files(tmp_path) == []


# ------------------------------------------------------------------------------------- the CLI
def copy_scene(tmp_path: Path, source: Path = PETAL) -> Path:
    target = tmp_path / source.name
    target.write_text(source.read_text())
    return target


@pytest.mark.parametrize("target", ["csv", "json", "png"])
def test_cli_report_out_of_disk_is_one_clear_line(monkeypatch, capsys, tmp_path, target):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out = tmp_path / "out"
    assert cli.main(["report", str(scene), "-o", str(out)]) == 0
    before = snapshot(out)
    capsys.readouterr()
    inject(monkeypatch, target, enospc())
    code = cli.main(["report", str(scene), "-o", str(out)])
    err = capsys.readouterr().err
    assert code != 0 and code != 1
    assert "No space left on device" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert snapshot(out) == before and partial_files(out) == []


def test_cli_report_interrupted_exits_130_without_traceback(monkeypatch, capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out = tmp_path / "out"
    assert cli.main(["report", str(scene), "-o", str(out)]) == 0
    before = snapshot(out)
    capsys.readouterr()
    inject(monkeypatch, "json", KeyboardInterrupt())
    assert cli.main(["report", str(scene), "-o", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    assert snapshot(out) == before and partial_files(out) == []


@pytest.mark.parametrize("surfaces_as", ["ctypes", "broken pipe"])
def test_cli_reports_an_interrupt_that_surfaces_as_another_error(monkeypatch, capsys, tmp_path, surfaces_as):
    """Ctrl-C inside a ctypes call (OpenGL) comes out as ctypes.ArgumentError; ffmpeg stopped by the
    same Ctrl-C breaks its pipe (an OSError). Either is still an interrupt: 130, one line, no traceback."""
    import ctypes

    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")

    def interrupted_write(*args, **kwargs):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            if surfaces_as == "ctypes":
                raise ctypes.ArgumentError("argument 2: KeyboardInterrupt: ") from None
            raise BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE)) from None
        raise AssertionError("SIGINT did not interrupt")

    monkeypatch.setattr(report, "write_report", interrupted_write)
    assert cli.main(["report", str(scene), "-o", str(tmp_path / "out")]) == 130
    err = capsys.readouterr().err
    assert err.startswith("interrupted") and "Traceback" not in err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler given back


@pytest.mark.render
def test_cli_render_out_of_disk_keeps_the_old_video(monkeypatch, capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    video = tmp_path / "out" / "valley.mp4"
    video.parent.mkdir()
    video.write_bytes(b"an earlier, complete video")
    fail_video_writes(monkeypatch, enospc())
    code = cli.main(["render", str(scene), "-q", "l", "-o", str(video)])
    err = capsys.readouterr().err
    assert code not in (0, 1) and "No space left on device" in err and "Traceback" not in err
    assert video.read_bytes() == b"an earlier, complete video"
    assert partial_files(video.parent) == []


def cli_command(*args) -> list[str]:
    return [sys.executable, "-m", "origami_anim", *map(str, args)]


def interrupt_a_real_render(directory: Path, whole_group: bool):
    """Start `origami-anim render` in its own process over an earlier video, SIGINT it once frames
    are being written; its return code and stderr."""
    video = directory / "petal.mp4"
    video.write_bytes(b"an earlier, complete video")
    proc = subprocess.Popen(cli_command("render", PETAL, "-q", "l", "-o", video), cwd=directory, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        seen = []
        for line in proc.stderr:  # progress lines: frames are being encoded into the partial file
            seen.append(line)
            if "frames (" in line:
                break
        assert partial_files(directory), f"no partial video while rendering: {''.join(seen)}"
        if whole_group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("whole_group", [False, True], ids=["kill-INT", "ctrl-C"])
def test_sigint_during_a_real_render_keeps_the_old_video(tmp_path, whole_group):
    """A real `origami-anim render` in its own process, interrupted once frames are being written:
    by SIGINT to it alone, or to its whole process group (ffmpeg too) as Ctrl-C does.

    Rarely (seen twice in about 100 runs, under load) the render ran to its end instead, without a
    word: the KeyboardInterrupt was lost, most likely cleared by some library's C code. Then every
    output must be whole and new, and the interrupt is tried again; only one that never takes fails."""
    for attempt in range(3):
        directory = tmp_path / f"attempt{attempt}"
        directory.mkdir()
        code, err = interrupt_a_real_render(directory, whole_group)
        assert partial_files(directory) == [] and "Traceback" not in err, err
        if code == 0:  # the interrupt was lost: the render finished, whole
            assert (directory / "petal.mp4").read_bytes()[4:8] == b"ftyp" and (directory / "petal.json").exists()
            continue
        assert code == 130, err
        assert err.strip().splitlines()[-1].startswith("interrupted")
        assert (directory / "petal.mp4").read_bytes() == b"an earlier, complete video"
        assert not (directory / "petal.json").exists()  # the report is written after the video: not reached
        return
    pytest.fail("SIGINT never interrupted the render in 3 attempts")


# ---------------------------------------------------------------------------------- determinism
def without_timing(data: dict) -> dict:
    return {k: v for k, v in data.items() if k != "timing"}


@pytest.mark.slow
def test_same_input_same_report_in_separate_processes(tmp_path):
    """Two processes per solver (different hash seeds), same scene and settings: the JSON reports
    agree in everything but `timing`, and the per-frame CSVs byte for byte."""
    procs = []
    for solver in ("explicit", "projection"):
        for seed in ("1", "2"):
            out = tmp_path / f"{solver}{seed}"
            env = dict(os.environ, PYTHONHASHSEED=seed)
            command = cli_command("report", PETAL, "--solver", solver, "--json", "-o", out)
            procs.append((solver, out, subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                                        stderr=subprocess.PIPE, text=True)))
    reports = {}
    for solver, out, proc in procs:
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr
        printed = json.loads(stdout)
        written = json.loads((out / "petal_fold.json").read_text())
        assert without_timing(printed) == without_timing(written)
        assert printed["settings"]["correction"]["solver"] == solver
        reports.setdefault(solver, []).append((printed, (out / "petal_fold.csv").read_bytes()))
    for (a, csv_a), (b, csv_b) in reports.values():
        assert "timing" in a and without_timing(a) == without_timing(b)
        assert csv_a == csv_b


def gravity_scene():
    scene = valley_scene(90, inbetweens=3, solver="explicit", carry=False, iterations=4)
    effect = Effect("gravity", {"acceleration": 2.5, "direction": (0.0, 0.0, -1.0), "vector": (0.0, 0.0, -2.5)})
    return replace(scene, effects=(effect,))


def test_report_records_version_settings_and_effects():
    scene = gravity_scene()
    data = report.report_dict(run(scene))
    assert data["tool"] == {"name": "origami-anim", "version": origami_anim.__version__}
    from importlib.metadata import version

    assert version("origami-anim") == origami_anim.__version__
    assert data["settings"]["correction"] == json.loads(json.dumps(scene.correction.as_dict()))
    assert data["settings"]["animation"] == asdict(scene.animation)
    assert [e["kind"] for e in data["effects"]] == ["gravity"]
    assert data["effects"][0]["acceleration"] == 2.5  # with what it ran, not just its name
    json.dumps(data)  # all plain JSON


def test_effects_that_did_not_run_are_not_reported():
    scene = replace(gravity_scene(), correction=Correction.from_flat(model="none"))
    assert report.report_dict(run(scene))["effects"] == []


def test_report_settings_reproduce_its_numbers():
    """Settings as the report records them, put back on the scene, give the same figures."""
    scene = gravity_scene()
    first = report.report_dict(run(scene))
    settings = first["settings"]
    effects = tuple(Effect(e["kind"], {k: v for k, v in e.items() if k != "kind"}) for e in first["effects"])
    rebuilt = replace(scene, animation=AnimationSettings(**settings["animation"]),
                      correction=Correction.from_flat(**settings["correction"]), effects=effects)
    second = report.report_dict(run(rebuilt))
    assert without_timing(first) == without_timing(second)
    assert np.asarray(first["sequences"]["corrected"]["gap_max"]).max() > 0  # gravity opened the hinge
