"""Output formats and writers (mp4 through imageio-ffmpeg, gif), the frame-rate schedule and progress."""
from __future__ import annotations

import contextlib
import errno
import math
import re
import subprocess
import sys
import tempfile

from pathlib import Path

import numpy as np

from origami_anim.errors import RenderError
from origami_anim.render.quality import Quality, get_quality

FORMATS = ("mp4", "gif")



def _resolve_format(out_path: Path, fmt: str | None) -> str:
    if fmt is None:
        fmt = out_path.suffix.lstrip(".").lower()
        if fmt not in FORMATS:
            raise ValueError(f"format: cannot tell the format from {str(out_path)!r} (name it .mp4 or .gif, or pass format)")
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise ValueError(f"format: {fmt!r} is not one of {', '.join(FORMATS)}")
    return fmt


def _resolve_quality(quality) -> Quality:
    q = quality if isinstance(quality, Quality) else get_quality(str(quality))
    if q.width % 4 or q.height % 2:
        raise ValueError(f"quality: frame size {q.width}x{q.height} must have a width divisible by 4 and an even height (yuv420p video of two equal halves)")
    return q


def _frame_schedule(n: int, source_fps: float | None, max_fps: float) -> tuple[np.ndarray, float]:
    """Which frames to show and at what rate: thinned to max_fps, keeping the duration."""
    if source_fps is None or source_fps <= max_fps:
        return np.arange(n), float(source_fps or max_fps)
    if not (math.isfinite(source_fps) and source_fps > 0):
        raise ValueError(f"fps: must be a positive number, got {source_fps}")
    picks = np.unique(np.round(np.arange(0, n, source_fps / max_fps)).astype(int).clip(0, n - 1))
    if picks[-1] != n - 1:  # always end on the last keyframe
        picks = np.append(picks, n - 1)
    return picks, float(max_fps)


# ------------------------------------------------------------------------------ output
class EncoderError(OSError):
    """The video could not be written whole (the encoder failed, or the file it left is not the video)."""


class _GifWriter:
    def __init__(self, path: Path, fps: float):
        import imageio.v3 as iio

        self._path = path
        self._file = iio.imopen(path, "w", plugin="pillow", extension=".gif")
        self._duration = int(round(1000.0 / fps))
        self.frames = 0

    def append_data(self, frame: np.ndarray) -> None:
        self._file.write(frame, duration=self._duration, loop=0)
        self.frames += 1

    def close(self) -> None:
        try:
            self._file.close()  # pillow writes the whole GIF here
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Drop the frames and close the file, whatever state the writer is in.

        imageio's pillow writer keeps its frames until close and tries again when it is collected:
        after a failed write (a full disk) that second try prints an "Exception ignored" traceback
        at exit. With nothing left to write and the file closed, there is nothing to try."""
        plugin = self._file
        for pending in (getattr(plugin, "images_to_write", None), getattr(plugin, "save_args", None)):
            with contextlib.suppress(Exception):
                pending.clear()
        request = getattr(plugin, "_request", None)
        handle = getattr(request, "_file", None)
        with contextlib.suppress(Exception):
            request.finish()
        for f in (handle, getattr(handle, "raw", None)):  # a buffered file whose flush failed stays open
            with contextlib.suppress(Exception):
                if f is not None and not f.closed:
                    f.close()


class _Mp4Writer:
    """H.264 in yuv420p (what players expect; needs even sizes) through imageio-ffmpeg's ffmpeg binary.

    ffmpeg runs as a child in its own process group (Ctrl-C reaches this process, which stops it).
    On close its exit status is checked and the file it wrote is read back (frame count): only a
    whole video counts as written, so a full disk or a failing encoder never replaces an old video.
    """

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        self._path, self._size = Path(path), size
        self._exe = ffmpeg_exe()
        self._log = tempfile.TemporaryFile()
        command = [self._exe, "-y", "-v", "error", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{size[0]}x{size[1]}",
                   "-pix_fmt", "rgb24", "-r", f"{fps:.6g}", "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p",
                   "-crf", "18", "-preset", "ultrafast", "-movflags", "+faststart", "-f", "mp4", str(self._path)]
        try:
            self._process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log,
                                             process_group=0)
        except OSError as e:
            self._log.close()
            raise RenderError(f"cannot run ffmpeg ({self._exe}): {e.strerror or e}; reinstall imageio-ffmpeg "
                              "(`pip install imageio-ffmpeg`) or set IMAGEIO_FFMPEG_EXE to an ffmpeg binary") from None
        self.frames = 0

    def append_data(self, frame: np.ndarray) -> None:
        try:
            self._process.stdin.write(memoryview(np.ascontiguousarray(frame, dtype=np.uint8)).cast("B"))  # no copy
        except BrokenPipeError:  # ffmpeg stopped early: say why, from its own words
            self._process.wait()
            raise self._failure("ffmpeg stopped while frames were being written") from None
        self.frames += 1

    def close(self) -> None:
        try:
            with contextlib.suppress(BrokenPipeError):
                self._process.stdin.close()
            code = self._process.wait()
            if code != 0:
                raise self._failure(f"ffmpeg failed (exit status {code})")
            self._check_written()
        finally:
            self._log.close()

    def abort(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
        with contextlib.suppress(Exception):
            self._process.stdin.close()
        with contextlib.suppress(Exception):
            self._process.wait()
        self._log.close()

    def _check_written(self) -> None:
        found = probe_frames(self._exe, self._path)
        if found != self.frames:
            written = "no video" if found is None else f"a video of {found} frames"
            raise self._failure(f"ffmpeg reported success, but the file holds {written}, not {self.frames} frames")

    def _failure(self, what: str) -> EncoderError:
        self._log.seek(0)
        said = [line.strip() for line in self._log.read().decode(errors="replace").splitlines() if line.strip()]
        error = EncoderError(errno.ENOSPC if any("No space left" in line for line in said) else errno.EIO,
                             f"{what}" + (f": {said[-1]}" if said else ""))
        return error


def ffmpeg_exe() -> str:
    import imageio_ffmpeg

    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        raise RenderError("ffmpeg was not found: reinstall imageio-ffmpeg (`pip install imageio-ffmpeg`), which "
                          "brings its own, or set IMAGEIO_FFMPEG_EXE to an ffmpeg binary") from None


_FRAME_COUNT = re.compile(rb"frame=\s*(\d+)")


def probe_frames(exe: str, path: Path) -> int | None:
    """How many video frames the file at `path` holds (read back by ffmpeg), None if it is no video."""
    try:
        done = subprocess.run([exe, "-nostdin", "-v", "error", "-stats", "-i", str(path), "-map", "0:v:0", "-c", "copy",
                               "-f", "null", "-"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, timeout=600, process_group=0)
    except (OSError, subprocess.TimeoutExpired):
        return None
    counts = _FRAME_COUNT.findall(done.stderr)
    if done.returncode != 0 or not counts:
        return None
    return int(counts[-1])


def _open_writer(path: Path, fmt: str, size: tuple[int, int], fps: float):
    return _GifWriter(path, fps) if fmt == "gif" else _Mp4Writer(path, size, fps)


class _Progress:
    """tqdm on a terminal; otherwise a plain line to stderr about every 10%."""

    def __init__(self, total: int, enabled: bool, label: str):
        self.total, self.enabled, self.label, self.done, self.reported = total, enabled, label, 0, 0
        self.bar = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="frame", file=sys.stderr, leave=False)

    def update(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update()
        elif self.enabled and (self.done * 10 // self.total > self.reported or self.done == self.total):
            self.reported = self.done * 10 // self.total
            print(f"{self.label}: {self.done}/{self.total} frames ({100 * self.done // self.total}%)", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
