"""Rendering: frames of a fold as shaded paper; raw and corrected side by side to mp4, gif or png.

moderngl (OpenGL through EGL, headless) is imported only inside the functions that render, so
importing origami_anim never needs GL; where no EGL context can be made, `RenderError` says so
in one line and names the system packages.

How the paper is drawn:
- Two-sided: each face is one mesh side per side of the sheet, with back-face culling: the top
  side (the face's local +z) in the front colour, the underside (reversed winding, negated normal)
  in the back colour. Culling shows exactly one of them, so they never fight.
- Creases and the sheet's outline are bands cut from the faces themselves along their edges (each
  face of a crease draws half the line). They are coplanar with their face and part of its
  tessellation, so upper layers hide them and they never fight with their own face.
- A flat fold puts zero-thickness layers in one plane, where they would fight in the depth
  buffer. Each face is moved by a tiny offset so that across every crease folded (nearly) flat,
  one face sits just on the side of the other it is folded onto; every other crease keeps its
  faces together (a least-squares fit over all creases, see `layer_offsets`). On which side an
  exactly flat fold lies is not in the geometry: it is the crease's assignment (M or V), else the
  side of the nearest frame where the fold is not flat, else valley. So flat folds render in
  the intended layer order only if the pattern carries assignments.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

from pathlib import Path

import numpy as np

from origami_anim.io.atomic import atomic_path

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import checked_corners
from origami_anim.render.camera import Camera
from origami_anim.render.frames import CornerSource
from origami_anim.render.gl import _Painter
from origami_anim.render.overlay import measured_overlay, _Annotator, _check_overlay, _check_texts, _legend, _title_card, reserved
from origami_anim.render.style import Style
from origami_anim.render.video import _Progress, _frame_schedule, _open_writer, _resolve_format, _resolve_quality
from origami_anim.render.quality import DEFAULT_QUALITY, Quality
from origami_anim.render import workers as _workers

CAPTIONS = ("raw interpolation", "spring-hinge corrected")


@dataclass(frozen=True)
class RenderResult:
    path: Path
    frames: int  # frames written
    fps: float
    width: int
    height: int
    seconds: float  # wall time of rendering and encoding

    @property
    def ms_per_frame(self) -> float:
        return 1000.0 * self.seconds / max(self.frames, 1)


# ------------------------------------------------------------------------------ public API
def render_frames(pattern: CreasePattern, corners, camera: Camera | None = None, width: int = 640, height: int = 480,
                  captions=None, style: Style | None = None, line_px: float = 2.0) -> np.ndarray:
    """Render every frame of one sequence of corner positions (N, C, 3): (N, height, width, 3) uint8.

    `captions`: None, one string for all frames or one per frame, drawn at the top left.
    """
    corners = checked_corners(pattern, corners, "corners")
    texts = _check_texts(captions, len(corners), "captions")
    style = style or Style()
    out = np.empty((len(corners), height, width, 3), dtype=np.uint8)
    annotator = _Annotator((width, height), 1, style, None)
    with _Painter(pattern, [corners], camera or Camera(), width, height, line_px, style, frame_on=0,
                  clear=reserved(height, caption=bool(texts), readout_lines=0)) as painter:
        for i in range(len(corners)):
            out[i] = painter.render(0, i)
            if texts and texts[i]:
                annotator.annotate(out[i], [{"caption": " ".join(texts[i])}])
    return out


PANES = {"both": (0, 1), "raw": (0,), "corrected": (1,)}
"""Which sequences a video shows, left to right: 0 raw, 1 corrected (`only`)."""


@dataclass(frozen=True)
class Extras:
    """What a video may add around the panes.

    `only`: "raw" or "corrected" for one pane the video's full width (default both). `banners`:
    one string per frame, centred above the captions (e.g. the segment's key names). `title`:
    (heading, lines...) shown on a card for `title_seconds` before the first frame. `first_frame`
    and `total_frames`: the numbering of the readouts when a range of a longer sequence is shown.
    `shadow`: a soft ground shadow under the fold.
    """

    only: str | None = None
    banners: tuple[str, ...] | None = None
    title: tuple[str, ...] | None = None
    title_seconds: float = 1.5
    first_frame: int = 0
    total_frames: int | None = None
    shadow: bool = False
    layers: object = None  # paper_mesh.Layers: sequences whose layers lie apart (contact), stated orders

    def panes(self) -> tuple[int, ...]:
        try:
            return PANES[self.only or "both"]
        except KeyError:
            raise ValueError(f"only: {self.only!r} is not one of raw, corrected") from None


class _Comparison:
    """Frames of the video: raw on the left, corrected on the right (or one of them), one camera
    fitted to the corrected sequence for both, clear of the text."""

    def __init__(self, pattern, raw, corrected, quality: Quality, camera, captions, overlay, style, extras: Extras | None = None):
        raw, corrected = _comparison_inputs(pattern, raw, corrected)  # corners or poses, as sources
        self.n = len(raw)
        self.style = style
        self.extras = extras = extras or Extras()
        self.panes = extras.panes()
        self.captions = tuple(captions) if captions is not None else ("", "")
        if len(self.captions) != 2:
            raise ValueError("captions: expected a pair (left caption, right caption)")
        self.overlay = _check_overlay(overlay, self.n)
        self.banners = [" ".join(b) for b in _check_texts(extras.banners, self.n, "banners")] if extras.banners else None
        self.legend = _legend(pattern, style)
        self.size = (quality.width, quality.height)
        readout_lines = 2 + max((len(o[0]) for o in self.overlay if o), default=0)
        clear = reserved(quality.height, caption=any(self.captions[k] for k in self.panes), banner=bool(self.banners),
                         readout_lines=readout_lines, legend_rows=len(self.legend))
        self.painter = _Painter(pattern, [raw, corrected], camera or Camera(), quality.width // len(self.panes),
                                quality.height, quality.line_px, style, frame_on=1, clear=clear, shadow=extras.shadow,
                                layers=extras.layers)
        self.clipped = {k: self.painter.leaves_view(k) for k in self.panes}
        self.annotator = _Annotator(self.size, len(self.panes), style, self.legend)

    def frame(self, i: int) -> np.ndarray:
        image = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        pane_w = self.size[0] // len(self.panes)
        for slot, k in enumerate(self.panes):
            image[:, slot * pane_w:(slot + 1) * pane_w] = self.painter.render(k, i)
        total = self.extras.total_frames or self.n
        info, edges = [], []
        for k in self.panes:
            out = self.clipped[k][i]
            lines = [f"frame {self.extras.first_frame + i} / {total - 1}"] + (self.overlay[k][i] if self.overlay[k] else [])
            info.append({"caption": self.captions[k], "lines": lines + (["red edge: part of the fold is out of view"] if out.any() else [])})
            edges.append(out if out.any() else None)
        banner = self.banners[i] if self.banners else ""
        return self.annotator.annotate(image, info, banner=banner, edges=edges)

    def title_frames(self, fps: float) -> tuple[np.ndarray, int]:
        """The title card and how many frames it is shown for (none without a title)."""
        if not self.extras.title:
            return None, 0
        return _title_card(self.size, self.extras.title, self.style), max(1, round(self.extras.title_seconds * fps))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.painter.__exit__(*exc)


def _comparison_inputs(pattern, raw_corners, corrected_corners):
    """Both sequences as `frames.CornerSource`s: corners (N, C, 3), or a run's poses (`Poses`),
    whose corners are made a few frames at a time as they are drawn."""
    raw = CornerSource.of(pattern, raw_corners, "raw_corners")
    corrected = CornerSource.of(pattern, corrected_corners, "corrected_corners")
    if len(raw) != len(corrected):
        raise ValueError(f"corrected_corners: {len(corrected)} frames, but raw_corners has {len(raw)} (they are shown side by side)")
    return raw, corrected


def render_comparison(pattern: CreasePattern, raw_corners, corrected_corners, out_path, quality=DEFAULT_QUALITY,
                      camera: Camera | None = None, fps: float | None = None, overlay="metrics", progress: bool = True,
                      format: str | None = None, captions=CAPTIONS, style: Style | None = None,
                      extras: Extras | None = None, workers: int | None = None) -> RenderResult:
    """Write a video: the raw sequence on the left, the corrected one on the right.

    `raw_corners`, `corrected_corners`: corner positions (N, C, 3) each, or `Poses` (a run's
    rigid poses, `Run.raw`, `Run.corrected`): from poses each frame's corners are made as it is
    drawn, so a long sequence of a large pattern is never held as corners.

    `quality`: a key of QUALITY or a Quality. `fps`: the rate the sequences were made at (the
    scene's animation fps); above the preset's rate they are thinned to it, keeping the duration;
    None plays every frame at the preset's rate. `overlay`: (raw lines, corrected lines), one
    string per frame each (may hold newlines), shown under the frame number; "metrics" (the default)
    measures each frame's worst gap and penetrations, as the CLI shows them; None shows none. `format`: mp4 or gif,
    else from the suffix of out_path. The file appears only when complete; a failure or an
    interrupt leaves any earlier file at out_path as it was. `extras`: one pane, banners, a title
    card, a shadow (see `Extras`). `workers`: processes that render the frames (default every
    core; 1 renders in this process; see `workers.frames_in_order`).
    """
    out_path = Path(out_path)
    fmt = _resolve_format(out_path, format)
    q = _resolve_quality(quality)
    raw, corrected = _comparison_inputs(pattern, raw_corners, corrected_corners)
    if isinstance(overlay, str) and overlay == "metrics":
        overlay = measured_overlay(pattern, raw.all(), corrected.all())
    picks, out_fps = _frame_schedule(len(raw), fps, q.fps)
    start = time.perf_counter()
    comparison = _Comparison(pattern, raw, corrected, q, camera, captions, overlay, style or Style(), extras)
    del raw, corrected, raw_corners, corrected_corners  # the comparison holds what it draws (see _Painter)
    with comparison:
        card, card_frames = comparison.title_frames(out_fps)
        with _workers.frames_in_order(comparison, picks, workers or _workers.default_workers()) as frames, \
                atomic_path(out_path) as tmp, _naming(out_path, tmp):
            writer = _open_writer(tmp, fmt, (q.width, q.height), out_fps)
            bar = _Progress(len(picks), progress, f"render {out_path.name}")
            try:
                for _ in range(card_frames):
                    writer.append_data(card)
                for frame in frames:
                    writer.append_data(frame)
                    bar.update()
            except BaseException:
                writer.abort()  # stops the encoder and closes every file: nothing left for the GC to flush
                raise
            finally:
                bar.close()
            writer.close()
    return RenderResult(out_path, card_frames + len(picks), out_fps, q.width, q.height, time.perf_counter() - start)


@contextlib.contextmanager
def _naming(out_path: Path, tmp: Path):
    """An OSError while writing names the video, not its temporary file (or nothing)."""
    try:
        yield
    except OSError as e:
        if not e.filename or str(e.filename) == str(tmp):
            e.filename = str(out_path)
        raise


def render_still(pattern: CreasePattern, raw_corners, corrected_corners, out_path, frame: int = -1,
                 quality=DEFAULT_QUALITY, camera: Camera | None = None, overlay=None, captions=CAPTIONS,
                 style: Style | None = None, extras: Extras | None = None) -> Path:
    """Write one frame of the comparison (default the last) as a PNG, e.g. for the README."""
    from PIL import Image

    out_path = Path(out_path)
    q = _resolve_quality(quality)
    raw, corrected = _comparison_inputs(pattern, raw_corners, corrected_corners)
    if not -len(raw) <= frame < len(raw):
        raise ValueError(f"frame: {frame} is out of range for {len(raw)} frames")
    with _Comparison(pattern, raw, corrected, q, camera, captions, overlay, style or Style(), extras) as comparison:
        image = comparison.frame(frame % len(raw))
        with atomic_path(out_path) as tmp:
            Image.fromarray(image).save(tmp, format="PNG")
    return out_path
