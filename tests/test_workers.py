"""The renderer (moderngl, 2x2 supersampled, overlay laid once) against the previous one, and
`render --workers`: frames rendered by processes, encoded in order, nothing lost on a failure."""
from __future__ import annotations

import os
import signal

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from conftest import KEYFRAMES, ROOT
from origami_anim import cli, run
from origami_anim.render import comparison, render_comparison, RenderError
from origami_anim.render.quality import QUALITY
from origami_anim.render.workers import CHUNK

pytestmark = pytest.mark.render

REFERENCE = ROOT / "tests" / "data" / "previous_renderer"
CAPTIONS = ("raw interpolation", "spring-hinge corrected")
PREVIOUS_TOLERANCE = 2e-3
"""Mean absolute difference (share of full scale) allowed against the previous renderer's frames:
measured 6.3e-4 to 7.9e-4 (edges: 2x2 supersampling against 4x MSAA; text and shadow within a level)."""


@pytest.fixture(scope="module")
def petal(petal_scene):
    return run(petal_scene)


def mean_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b).mean() / 255)


def test_frames_match_the_previous_renderer(petal):
    """tests/data/previous_renderer holds frames of the Petal fold comparison at preset l drawn by
    the renderer before this one (pyrender, 4x MSAA; `benchmarks/render_speed.py --write-reference`)."""
    from origami_anim.render import Camera, Extras, Style
    from origami_anim.render.overlay import measured_overlay

    raw, corrected = petal.raw_corners(), petal.corrected_corners()
    overlay = measured_overlay(petal.scene.pattern, raw, corrected)
    with comparison._Comparison(petal.scene.pattern, raw, corrected, QUALITY["l"], Camera(), CAPTIONS, overlay,
                                Style(), Extras(shadow=True)) as video:
        for path in sorted(REFERENCE.glob("petal_l_*.png")):
            frame = video.frame(int(path.stem.rsplit("_", 1)[1]))
            previous = iio.imread(path)
            assert frame.shape == previous.shape
            assert mean_difference(frame, previous) < PREVIOUS_TOLERANCE, path.name
            assert np.abs(frame.astype(int) - previous).max(axis=-1).__gt__(16).mean() < 0.01  # only edges differ


def small_video(petal, path, workers, frames=slice(0, 3 * CHUNK + 2), **kwargs):
    """The first frames of the Petal fold (three and a half chunks) at preset l."""
    return render_comparison(petal.scene.pattern, petal.raw_corners()[frames], petal.corrected_corners()[frames], path,
                             quality="l", overlay=None, progress=False, workers=workers, **kwargs)


def decoded(path) -> np.ndarray:
    with iio2.get_reader(path, format="FFMPEG") as reader:
        return np.stack(list(reader.iter_data()))


def test_two_workers_write_the_same_video_as_one(petal, tmp_path):
    one = small_video(petal, tmp_path / "one.mp4", workers=1)
    two = small_video(petal, tmp_path / "two.mp4", workers=2)
    assert one.frames == two.frames == 3 * CHUNK + 2
    assert np.array_equal(decoded(one.path), decoded(two.path))  # same frames, in the same order
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.mp4", "two.mp4"]


def test_two_workers_keep_the_order_in_a_gif(petal, tmp_path):
    one = small_video(petal, tmp_path / "one.gif", workers=1)
    two = small_video(petal, tmp_path / "two.gif", workers=2)
    assert np.array_equal(iio.imread(one.path, index=None), iio.imread(two.path, index=None))


class DiesInAWorker(comparison._Comparison):
    """A comparison whose frame `at` fails inside a worker process (not in the one that made it):
    `how` is 'killed' (SIGKILL, as the OOM killer does) or 'raises'. It travels to the worker
    with the comparison, whether the worker is forked or started by the fork server."""

    how, at = "killed", CHUNK + 1

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.parent, self.how, self.at = os.getpid(), type(self).how, type(self).at  # pickled to a fork server's worker

    def frame(self, i: int):
        if os.getpid() != self.parent and i == self.at:
            if self.how == "killed":
                os.kill(os.getpid(), signal.SIGKILL)
            raise ValueError(f"frame {i}: failed in the worker")
        return super().frame(i)


@pytest.fixture
def old_video(tmp_path):
    video = tmp_path / "petal.mp4"
    video.write_bytes(b"an earlier, complete video")
    return video


def leftovers(directory) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name != "petal.mp4")


@pytest.mark.parametrize("how", ["killed", "raises"])
def test_a_failing_worker_leaves_the_old_video(petal, old_video, monkeypatch, how):
    monkeypatch.setattr(DiesInAWorker, "how", how)
    monkeypatch.setattr(comparison, "_Comparison", DiesInAWorker)
    if how == "killed":
        with pytest.raises(RenderError, match=r"render worker \(pid \d+\) was killed by SIGKILL.*nothing was written"):
            small_video(petal, old_video, workers=2)
    else:
        with pytest.raises(ValueError, match="frame 5: failed in the worker"):
            small_video(petal, old_video, workers=2)
    assert old_video.read_bytes() == b"an earlier, complete video"
    assert leftovers(old_video.parent) == []


def test_cli_killed_worker_is_one_line_and_keeps_the_old_video(monkeypatch, capsys, tmp_path, old_video):
    scene = tmp_path / "petal.yaml"
    scene.write_text((KEYFRAMES / "petal_fold.yaml").read_text())
    monkeypatch.setattr(comparison, "_Comparison", DiesInAWorker)
    monkeypatch.setattr(DiesInAWorker, "at", 6)  # preset l's 15 fps shows every other frame of the scene's 30
    code = cli.main(["render", str(scene), "-q", "l", "--frames", "0:20", "--workers", "2", "-o", str(old_video)])
    err = capsys.readouterr().err
    assert code == 4 and "Traceback" not in err
    problems = [line for line in err.strip().splitlines() if "frames (" not in line]  # less the progress lines
    assert len(problems) == 1 and problems[0].startswith("render: a render worker") and "killed by SIGKILL" in problems[0]
    assert old_video.read_bytes() == b"an earlier, complete video"
    assert leftovers(old_video.parent) == ["petal.yaml"]


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_cli_workers_must_be_a_positive_count(capsys, value):
    with pytest.raises(SystemExit) as stop:
        cli.build_parser().parse_args(["render", "x.yaml", "--workers", value])
    assert stop.value.code == 2
    assert "--workers: expected a number of processes, 1 or more" in capsys.readouterr().err
