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


def fail_json_writes(monkeypatch, error: BaseException):
    """The report's JSON is written piece by piece (json.dump): a part of it, then `error`."""

    def part_then_fail(data, out, *args, **kwargs):
        out.write(json.dumps(data, *args, **kwargs)[:200])
        raise error

    monkeypatch.setattr(json, "dump", part_then_fail)


def inject(monkeypatch, target: str, error: BaseException):
    if target == "png":
        fail_png_writes(monkeypatch, error)
    elif target == "json":
        fail_json_writes(monkeypatch, error)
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

    def __getattr__(self, name):
        return getattr(self.real, name)


def fail_video_writes(monkeypatch, error: BaseException, good: int = 2) -> list:
    """Every way the renderer may write frames (imageio.v2, imageio.v3 for gif, the pipe into
    ffmpeg for mp4) fails after `good` frames; the wrappers made are listed in the returned list."""
    import imageio.v2
    import imageio.v3

    from origami_anim.render import video

    made = []
    real_get_writer, real_imopen, real_append = imageio.v2.get_writer, imageio.v3.imopen, video._Mp4Writer.append_data

    def get_writer(*args, **kwargs):
        made.append(FailingWriter(real_get_writer(*args, **kwargs), good, error))
        return made[-1]

    def imopen(*args, **kwargs):
        made.append(FailingWriter(real_imopen(*args, **kwargs), good, error))
        return made[-1]

    def append_to_ffmpeg(self, frame):  # frames already sent are in ffmpeg's file when this fails
        if not made or made[-1].real is not self:
            made.append(FailingWriter(self, good, error))
        made[-1]._maybe_fail()
        real_append(self, frame)

    monkeypatch.setattr(imageio.v2, "get_writer", get_writer)
    monkeypatch.setattr(imageio.v3, "imopen", imopen)
    monkeypatch.setattr(video._Mp4Writer, "append_data", append_to_ffmpeg)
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


@pytest.fixture
def interactive_signals():
    """SIGINT, SIGTERM and SIGHUP as an interactive shell leaves them. A process started in the
    background by a non-interactive shell (`make test &`, some CI runners) inherits SIGINT ignored,
    and the CLI then rightly leaves the signals to its caller (as under nohup), so the in-process
    signal tests set the dispositions they are about and put the inherited ones back."""
    inherited = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    yield
    for s, handler in inherited.items():
        signal.signal(s, handler if handler is not None else signal.SIG_DFL)


@pytest.mark.parametrize("surfaces_as", ["ctypes", "broken pipe"])
def test_cli_reports_an_interrupt_that_surfaces_as_another_error(monkeypatch, capsys, tmp_path, surfaces_as,
                                                                 interactive_signals):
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


def signals_as_from_a_terminal() -> None:
    """A child's SIGINT, SIGTERM and SIGHUP at their defaults (`preexec_fn`): started from a
    background job, the tests would otherwise hand it SIGINT ignored (see interactive_signals)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def interrupt_a_real_render(directory: Path, whole_group: bool, signum: int = signal.SIGINT):
    """Start `origami-anim render` in its own process over an earlier video, send it `signum` (to
    its whole process group, as a terminal, timeout, systemd or a container stop do, or to it
    alone) once frames are being written; its return code and stderr."""
    video = directory / "petal.mp4"
    video.write_bytes(b"an earlier, complete video")
    proc = subprocess.Popen(cli_command("render", PETAL, "-q", "l", "-o", video), cwd=directory, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=signals_as_from_a_terminal)
    try:
        seen = []
        for line in proc.stderr:  # progress lines: frames are being encoded into the partial file
            seen.append(line)
            if "frames (" in line:
                break
        assert partial_files(directory), f"no partial video while rendering: {''.join(seen)}"
        if whole_group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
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


# ------------------------------------------------ issue 9: outputs that are inputs, devices, folders
def scene_beside_fold(tmp_path: Path, fold_name: str = "pattern.fold") -> Path:
    """A scene in tmp_path whose pattern is a FOLD file named `fold_name` beside it."""
    fold = Path(__file__).parent / "data" / "valley.fold"
    (tmp_path / fold_name).write_text(fold.read_text())
    scene = tmp_path / "s.yaml"
    scene.write_text(f"origami-anim: 1\npattern: {{fold: {fold_name}}}\nanimation: {{inbetweens: 2}}\n"
                     "keyframes:\n  - pose: flat\n  - pose: folded\n")
    return scene




def run_cli(capsys, *args) -> tuple[int, str]:
    code = cli.main([str(a) for a in args])
    return code, capsys.readouterr().err


def assert_refused(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err


@pytest.mark.parametrize("command", [
    ["render", "{scene}", "--format", "mp4", "-o", "{scene}"],  # the scene replaced by the video
    ["render", "{scene}", "--format", "gif", "-o", "{scene}"],
    ["report", "{json_scene}", "-o", "{dir}"],  # s.json (valid YAML) replaced by the report's JSON
    ["render", "{json_scene}", "-o", "{dir}/s.mp4"],  # ... by the report written beside the video
    ["bench", "{json_scene}", "-o", "{dir}", "--repeats", "1"],  # bench_s.json is another name: see below
], ids=["render-over-scene-mp4", "render-over-scene-gif", "report-over-json-scene", "render-report-over-json-scene",
        "bench-beside-json-scene"])
def test_an_output_that_is_the_scene_is_refused_and_the_scene_kept(capsys, tmp_path, command):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    json_scene = tmp_path / "s.json"
    json_scene.write_text(scene.read_text())
    (tmp_path / "bench_s.json").symlink_to(json_scene)  # bench's JSON would go through this link onto the scene
    before = snapshot(tmp_path)
    code, err = run_cli(capsys, *(a.format(scene=scene, json_scene=json_scene, dir=tmp_path) for a in command))
    assert_refused(code, err, "is an input of the run")
    assert snapshot(tmp_path) == before and partial_files(tmp_path) == []


@pytest.mark.parametrize("how", ["same-path", "symlink", "hardlink", "dot-path"])
def test_an_output_that_resolves_to_an_input_is_refused(capsys, tmp_path, how):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out = {"same-path": scene, "symlink": tmp_path / "link.mp4", "hardlink": tmp_path / "hard.mp4",
           "dot-path": tmp_path / "sub" / ".." / scene.name}[how]
    if how == "symlink":
        out.symlink_to(scene)
    elif how == "hardlink":
        os.link(scene, out)
    elif how == "dot-path":
        (tmp_path / "sub").mkdir()
    before = scene.read_bytes()
    code, err = run_cli(capsys, "render", scene, "--format", "mp4", "-o", out)
    assert_refused(code, err, "is an input of the run")
    assert scene.read_bytes() == before


@pytest.mark.parametrize("command", [["render", "{scene}", "--format", "mp4", "-o", "{fold}"],
                                     ["report", "{scene}", "-o", "{dir}"]], ids=["render-onto-fold", "report-json-onto-fold"])
def test_an_output_that_is_the_scenes_fold_file_is_refused(capsys, tmp_path, command):
    scene = scene_beside_fold(tmp_path, "s.json")  # the FOLD file is named as the report's JSON would be
    fold = tmp_path / "s.json"
    before = snapshot(tmp_path)
    code, err = run_cli(capsys, *(a.format(scene=scene, fold=fold, dir=tmp_path) for a in command))
    assert_refused(code, err, "is an input of the run", "s.json")
    assert snapshot(tmp_path) == before


def device_copy(tmp_path: Path) -> Path:
    """A character device like /dev/null, made with mknod (root only); a FIFO otherwise."""
    node = tmp_path / "null"
    try:
        os.mknod(node, 0o666 | __import__("stat").S_IFCHR, os.makedev(1, 3))
    except (PermissionError, OSError):
        os.mkfifo(node)
    return node


@pytest.mark.parametrize("kind", ["device", "fifo", "link-to-device", "folder"])
@pytest.mark.parametrize("command", ["render", "report-csv", "api"])
def test_an_output_that_is_not_a_regular_file_is_never_replaced(capsys, tmp_path, kind, command):
    import stat

    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / ("v.mp4" if command == "render" else f"{scene.stem}.csv")
    if kind == "device":
        made = device_copy(tmp_path)
        os.rename(made, target)
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "link-to-device":
        target.symlink_to(device_copy(tmp_path))
    else:
        target.mkdir()
    mode = os.lstat(target).st_mode
    if command == "api":
        with pytest.raises(atomic.OutputError, match="not a regular file"):
            with atomic.atomic_path(target) as tmp:
                tmp.write_text("x")
    else:
        args = ["render", scene, "-q", "l", "-o", target] if command == "render" else ["report", scene, "-o", out_dir]
        code, err = run_cli(capsys, *args)
        assert_refused(code, err, "not a regular file")
    assert os.lstat(target).st_mode == mode and stat.S_IFMT(mode) != stat.S_IFREG
    assert partial_files(out_dir) == [] and sorted(p.name for p in out_dir.iterdir()) == [target.name]


def test_the_real_dev_null_is_refused_before_anything_runs(capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    code, err = run_cli(capsys, "render", scene, "--format", "mp4", "-o", "/dev/null")
    assert_refused(code, err, "/dev/null", "character device")
    assert not any(Path("/dev").glob("null.*")) and not any(Path("/dev").glob("*.partial-*"))


@pytest.mark.parametrize("where", ["file-as-folder", "file-deeper"])
def test_an_output_under_a_file_names_that_file(capsys, tmp_path, where):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out = scene / "out.mp4" if where == "file-as-folder" else scene / "a" / "b" / "out.mp4"
    code, err = run_cli(capsys, "render", scene, "-o", out)
    assert_refused(code, err, f"{scene} is a file, not a folder")


def test_report_out_dir_that_is_a_file_is_refused(capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    not_a_dir = tmp_path / "renders"
    not_a_dir.write_text("a file, not a folder")
    code, err = run_cli(capsys, "report", scene, "-o", not_a_dir)
    assert_refused(code, err, "is a file, not a folder")
    assert not_a_dir.read_text() == "a file, not a folder"


# -------------------------------------------------------- issue 9: the encoder fails, the disk fills
def fake_ffmpeg(tmp_path: Path, encode: str) -> Path:
    """An ffmpeg whose encoding does `encode` (shell), and which probes with the real ffmpeg."""
    import imageio_ffmpeg

    script = tmp_path / "fake-ffmpeg"
    real = imageio_ffmpeg.get_ffmpeg_exe()
    script.write_text(f"""#!/bin/sh
for last; do :; done
case " $* " in
  *" rawvideo "*) {encode} ;;
  *) exec {real} "$@" ;;
esac
""")
    script.chmod(0o755)
    return script


@pytest.mark.render
@pytest.mark.parametrize("encoder", [
    "cat > /dev/null; exit 1",  # fails without writing anything
    "cat > /dev/null; : > \"$last\"; exit 1",  # leaves a 0-byte file and fails
    "cat > /dev/null; printf 'not a video' > \"$last\"; exit 0",  # says it succeeded: the probe finds no video
    "head -c 100 > /dev/null; exit 0",  # stops reading early: a broken pipe
], ids=["exit-1", "empty-file-exit-1", "garbage-exit-0", "stops-early"])
def test_a_failing_encoder_keeps_the_old_video(monkeypatch, tmp_path, small_run, old_videos, encoder):
    from origami_anim.render.video import EncoderError

    video = tmp_path / "out" / "fold.mp4"
    video.parent.mkdir()
    video.write_bytes(old_videos["mp4"])
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(fake_ffmpeg(tmp_path, encoder)))
    with pytest.raises(EncoderError) as caught:
        render_small(small_run, video)
    assert caught.value.filename == str(video)
    assert video.read_bytes() == old_videos["mp4"] and partial_files(video.parent) == []


@pytest.mark.render
def test_cli_failing_encoder_exits_4_and_keeps_every_output(monkeypatch, capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    video = tmp_path / "valley.mp4"
    video.write_bytes(b"an earlier, complete video")
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(fake_ffmpeg(tmp_path, "cat > /dev/null; exit 1")))
    code, err = run_cli(capsys, "render", scene, "-q", "l", "-o", video)
    assert code == 4 and "ffmpeg failed (exit status 1)" in err and "Traceback" not in err, err
    assert video.read_bytes() == b"an earlier, complete video" and not (tmp_path / "valley.json").exists()


@pytest.mark.render
def test_a_missing_ffmpeg_is_named(monkeypatch, capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-such-ffmpeg"))
    code, err = run_cli(capsys, "render", scene, "-q", "l", "-o", tmp_path / "v.mp4")
    assert code == 4 and "cannot run ffmpeg" in err and "in /" not in err and "Traceback" not in err, err
    assert partial_files(tmp_path) == [] and not (tmp_path / "v.mp4").exists()


def limited_file_size(limit: int):
    """For a child process: files it (and ffmpeg) writes stop at `limit` bytes, as on a full disk."""
    import resource

    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("fmt", ["mp4", "gif"])
def test_a_full_disk_mid_video_keeps_the_old_video_and_prints_no_traceback(tmp_path, fmt):
    """The disk fills while the video is written (a file-size limit: writes fail past 20 KB, the
    old video's bytes are kept): exit 4, one line, the old video and no partial file."""
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    video = tmp_path / f"valley.{fmt}"
    video.write_bytes(b"an earlier, complete video")
    done = subprocess.run(cli_command("render", scene, "-q", "l", "-o", video), cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, preexec_fn=limited_file_size(20_000))
    err = [line for line in done.stderr.splitlines() if "frames (" not in line]
    assert done.returncode == 4, done.stderr
    assert len(err) == 1 and "cannot write" in err[0] and str(video) in err[0], done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert video.read_bytes() == b"an earlier, complete video" and partial_files(tmp_path) == []


# ------------------------------------------------------------- issue 9: SIGTERM, SIGHUP, SIGKILL
@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_during_a_real_render_keep_the_old_video(tmp_path, signum):
    for attempt in range(3):
        directory = tmp_path / f"attempt{attempt}"
        directory.mkdir()
        code, err = interrupt_a_real_render(directory, whole_group=True, signum=signum)
        assert partial_files(directory) == [] and "Traceback" not in err, err
        if code == 0:  # the signal was lost in some library's C code: the render finished, whole
            continue
        assert code == 128 + signum, err
        assert err.strip().splitlines()[-1].startswith(f"stopped by {signal.Signals(signum).name}")
        assert (directory / "petal.mp4").read_bytes() == b"an earlier, complete video"
        assert not (directory / "petal.json").exists()
        return
    pytest.fail("the signal never stopped the render in 3 attempts")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_cli_stopped_by_a_signal_in_process_keeps_the_report(monkeypatch, capsys, tmp_path, signum,
                                                             interactive_signals):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    out = tmp_path / "out"
    assert cli.main(["report", str(scene), "-o", str(out)]) == 0
    before = snapshot(out)
    real = Path.write_text

    def stopped_mid_write(self, data, *args, **kwargs):
        real(self, data[: len(data) // 2], *args, **kwargs)
        signal.raise_signal(signum)
        raise AssertionError("the signal did not stop the run")

    monkeypatch.setattr(Path, "write_text", stopped_mid_write)
    code, err = run_cli(capsys, "report", scene, "-o", out)
    assert code == 128 + signum and err.startswith(f"stopped by {signal.Signals(signum).name}") and "Traceback" not in err
    assert snapshot(out) == before and partial_files(out) == []
    assert signal.getsignal(signum) is signal.SIG_DFL  # handler given back


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_later_run_removes_the_partials_a_killed_run_left(tmp_path, small_run):
    report.write_report(small_run, tmp_path, "fold")
    prefix = atomic._partial_prefix(tmp_path / "fold.json")
    stale = tmp_path / f"{prefix}{dead_pid()}-abcdefgh.json"  # left by a process killed with SIGKILL
    stale.write_text("half a report")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f"{prefix}{sleeper.pid}-abcdefgh.json"  # another run writing the same file now
        live.write_text("being written")
        other = tmp_path / f"{atomic._partial_prefix(tmp_path / 'other.json')}{dead_pid()}-abcdefgh.json"
        other.write_text("another output's partial: not ours to remove")
        report.write_report(small_run, tmp_path, "fold")
        assert not stale.exists() and live.exists() and other.exists()
    finally:
        sleeper.kill()
        sleeper.wait()


@pytest.mark.slow
@pytest.mark.render
def test_a_sigkilled_render_leaves_a_partial_that_the_next_run_removes(tmp_path):
    video = tmp_path / "petal.mp4"
    proc = subprocess.Popen(cli_command("render", PETAL, "-q", "l", "-o", video), cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=signals_as_from_a_terminal)
    for line in proc.stderr:
        if "frames (" in line:
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert partial_files(tmp_path), "SIGKILL left nothing to clean up"
    done = subprocess.run(cli_command("render", KEYFRAMES / "valley_90.yaml", "-q", "l", "-o", video), cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert partial_files(tmp_path) == []


# ---------------------------------------------------------------- issue 9: names near the limit
@pytest.mark.parametrize("length", [240, 251])
def test_an_output_name_near_the_file_system_limit_is_written(tmp_path, small_run, length):
    stem = "n" * (length - len(".json"))
    path = atomic.write_text(tmp_path / f"{stem}.json", "{}")
    assert path.read_text() == "{}" and partial_files(tmp_path) == []


def test_a_report_name_near_the_limit_is_written(tmp_path, small_run):
    stem = "r" * (255 - len("_report.png"))  # the longest of the three names is exactly 255 bytes
    paths = report.write_report(small_run, tmp_path, stem)
    assert all(p.exists() for p in paths) and partial_files(tmp_path) == []


def test_an_output_name_over_the_limit_is_one_line_before_anything_runs(capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    code, err = run_cli(capsys, "render", scene, "-o", tmp_path / ("v" * 250 + ".mp4"))  # its report names: too long
    assert_refused(code, err, "bytes long", "shorter name")


def test_write_report_in_the_api_never_writes_over_its_scene(tmp_path):
    from origami_anim.io.scene_file import load_scene

    scene_path = tmp_path / "s.json"
    scene_path.write_text((KEYFRAMES / "valley_90.yaml").read_text())
    before = scene_path.read_bytes()
    with pytest.raises(atomic.OutputError, match="is an input of the run"):
        report.write_report(run(load_scene(scene_path)), tmp_path, "s")
    assert scene_path.read_bytes() == before and partial_files(tmp_path) == []


@pytest.mark.skipif(not Path("/proc/1").is_dir(), reason="needs /proc (a folder where no file can be made)")
def test_a_folder_that_refuses_files_is_named_with_the_output_not_the_temporary(capsys, tmp_path):
    scene = copy_scene(tmp_path, KEYFRAMES / "valley_90.yaml")
    code, err = run_cli(capsys, "report", scene, "-o", "/proc/1")
    assert code == 4 and err.startswith(f"/proc/1/{scene.stem}.csv: cannot write") and ".partial-" not in err, err


@pytest.mark.parametrize("args", [["--save-scene", "{scene}"], ["-o", "{fold}"]], ids=["save-scene-over-scene", "fold-over-fold"])
def test_export_never_writes_over_an_input(capsys, tmp_path, args):
    scene = scene_beside_fold(tmp_path, "pattern.fold")
    before = snapshot(tmp_path)
    code, err = run_cli(capsys, "export", scene, *(a.format(scene=scene, fold=tmp_path / "pattern.fold") for a in args))
    assert_refused(code, err, "is an input of the run")
    assert snapshot(tmp_path) == before
