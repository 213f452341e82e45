"""Output formats and writers (mp4 through imageio-ffmpeg, gif), the frame-rate schedule and progress."""
from __future__ import annotations

import math
import sys

from pathlib import Path

import numpy as np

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
class _GifWriter:
    def __init__(self, path: Path, fps: float):
        import imageio.v3 as iio

        self._file = iio.imopen(path, "w", plugin="pillow", extension=".gif")
        self._duration = int(round(1000.0 / fps))

    def append_data(self, frame: np.ndarray) -> None:
        self._file.write(frame, duration=self._duration, loop=0)

    def close(self) -> None:
        self._file.close()


class _Mp4Writer:
    """H.264 in yuv420p (what players expect; needs even sizes) through imageio-ffmpeg's ffmpeg."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        import imageio_ffmpeg

        # Straight to imageio-ffmpeg: imageio itself refuses a path whose suffix is not a video's.
        self._frames = imageio_ffmpeg.write_frames(
            str(path), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
            ffmpeg_log_level="error", output_params=["-crf", "18", "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"])
        self._frames.send(None)

    def append_data(self, frame: np.ndarray) -> None:
        self._frames.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        self._frames.close()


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
