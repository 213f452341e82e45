"""Captions, gap readouts and the crease legend drawn over rendered frames (PIL)."""
from __future__ import annotations

import contextlib

from functools import lru_cache
from pathlib import Path

import numpy as np

from origami_anim.model.pattern import CreasePattern

from origami_anim.render.style import Style, _srgb


@lru_cache(maxsize=16)
def _font(size: int, bold: bool = False):
    from importlib.util import find_spec

    from PIL import ImageFont

    spec = find_spec("pyrender")  # finds pyrender's bundled Open Sans without importing it (no GL)
    if spec and spec.submodule_search_locations:
        path = Path(spec.submodule_search_locations[0], "fonts", f"OpenSans-{'Bold' if bold else 'Regular'}.ttf")
        with contextlib.suppress(OSError):
            return ImageFont.truetype(str(path), size)
    return ImageFont.load_default(size=size)


LINE_SPACING = 1.25


@lru_cache(maxsize=1)
def _measure():
    """A drawing context only for measuring text."""
    from PIL import Image, ImageDraw

    return ImageDraw.Draw(Image.new("RGB", (1, 1)))


def _rgb255(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(round(255 * v)) for v in _srgb(hex_colour))


def _text_box(measure, lines, font, x, y, from_bottom=False):
    """Box (x, y, w, h) and padding of a text block with its top left (or bottom left) at x, y."""
    size = font.size
    pad = max(2, size // 3)
    w = int(max(measure.textlength(line, font=font) for line in lines)) + 2 * pad
    h = int(size * (1 + LINE_SPACING * (len(lines) - 1))) + 2 * pad
    return (x, y - h if from_bottom else y, w, h), pad


def _blend_panel(image: np.ndarray, box, style: Style) -> None:
    """A translucent light panel behind text, blended in place (Pillow has no alpha on RGB)."""
    x, y, w, h = (int(v) for v in box)
    region = image[max(y, 0):max(y + h, 0), max(x, 0):max(x + w, 0)]
    region[:] = (0.22 * region + 0.78 * 255 * _srgb(style.panel)).astype(np.uint8)


def _sizes(h: int) -> tuple[int, int, int]:
    """Margin, caption font size and readout font size for a frame `h` pixels high."""
    return max(4, h // 40), max(10, round(h * 0.042)), max(9, round(h * 0.03))


def _block_height(size: int, lines: int) -> int:
    return int(size * (1 + LINE_SPACING * (lines - 1))) + 2 * max(2, size // 3)


def reserved(h: int, caption: bool = True, banner: bool = False, readout_lines: int = 0, legend_rows: int = 0) -> tuple[float, float]:
    """Shares of a frame's height that `_annotate` covers at the top and at the bottom (the camera
    keeps the fold clear of them)."""
    margin, big, small = _sizes(h)
    top = margin + (_block_height(big, 1) + margin // 2 if banner else 0) + (_block_height(big, 1) if caption else 0)
    readouts = margin + _block_height(small, readout_lines) if readout_lines else 0
    legend = margin + 1.3 * small * legend_rows + small // 3 if legend_rows else 0
    return top / h, max(readouts, legend) / h


def _annotate(frame: np.ndarray, halves: list[dict], style: Style, legend: list[tuple[str, str, str]] | None,
              banner: str = "", edges=None) -> np.ndarray:
    """Each half's caption (top left) and readout lines (bottom left), a divider, and a legend;
    `banner` centred above the captions; `edges` (per half: left, right, bottom, top flags) marks
    in red the sides of a half the fold leaves the view through."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    half_w = w // len(halves)
    margin, big_size, small_size = _sizes(h)
    big, small = _font(big_size, True), _font(small_size)
    measure = _measure()
    blocks = []  # (box, pad, lines, font)
    caption_y = margin
    if banner:
        box, pad = _text_box(measure, [banner], big, 0, margin)
        box = ((w - box[2]) // 2, *box[1:])
        blocks.append((box, pad, [banner], big))
        caption_y += box[3] + margin // 2
    for k, half in enumerate(halves):
        x = k * half_w + margin
        if half.get("caption"):
            blocks.append((*_text_box(measure, [half["caption"]], big, x, caption_y), [half["caption"]], big))
        if half.get("lines"):
            blocks.append((*_text_box(measure, half["lines"], small, x, h - margin, from_bottom=True), half["lines"], small))
    image = frame.copy()
    if len(halves) > 1:
        image[:, half_w - 1:half_w + 1] = (0.4 * 255 + 0.6 * 255 * _srgb(style.boundary)).astype(np.uint8)
    if edges is not None:
        _mark_edges(image, edges, half_w, max(3, h // 120))
    for box, *_ in blocks:
        _blend_panel(image, box, style)
    if legend:
        layout = _legend_layout(measure, legend, small, margin, w, h)
        pad = small.size // 3
        _blend_panel(image, (layout[0] - pad, layout[1] - pad, layout[2] + 2 * pad, layout[3] * len(legend) + 2 * pad), style)
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    for (x, y, _, _), pad, lines, font in blocks:
        for i, line in enumerate(lines):
            draw.text((x + pad, y + pad + i * LINE_SPACING * font.size), line, font=font, fill=_rgb255(style.text), anchor="la")
    if legend:
        _draw_legend(draw, legend, small, layout, style)
    return np.asarray(pil)


CLIP_MARK = (200, 40, 30)


def _mark_edges(image: np.ndarray, edges, half_w: int, thick: int) -> None:
    """A red band along each side of a half that the fold leaves the view through."""
    for k, sides in enumerate(edges):
        if sides is None:
            continue
        x0, x1 = k * half_w, (k + 1) * half_w
        left, right, bottom, top = sides
        for flag, region in ((left, np.s_[:, x0:x0 + thick]), (right, np.s_[:, x1 - thick - 1:x1 - 1]),
                             (bottom, np.s_[-thick:, x0:x1]), (top, np.s_[:thick, x0:x1])):
            if flag:
                image[region] = CLIP_MARK


def _title_card(size: tuple[int, int], title: tuple[str, ...], style: Style) -> np.ndarray:
    """A plain card: the heading large and centred, the lines under it."""
    from PIL import Image, ImageDraw

    w, h = size
    heading, lines = title[0], list(title[1:])
    big, small = _font(max(14, round(h * 0.07)), True), _font(max(10, round(h * 0.034)))
    pil = Image.new("RGB", (w, h), _rgb255(style.background))
    draw = ImageDraw.Draw(pil)
    block = big.size * 1.6 + LINE_SPACING * small.size * len(lines)
    y = (h - block) / 2
    draw.text((w / 2, y), heading, font=big, fill=_rgb255(style.text), anchor="ma")
    y += big.size * 1.6
    for line in lines:
        draw.text((w / 2, y), line, font=small, fill=_rgb255(style.text), anchor="ma")
        y += LINE_SPACING * small.size
    return np.asarray(pil)


def _legend_layout(measure, entries, font, margin, w, h):
    """Top-left corner, width and row height of the legend in the bottom right corner."""
    size = font.size
    row, key = 1.3 * size, 1.6 * size
    width = key + 0.4 * size + max(measure.textlength(label, font=font) for _, _, label in entries)
    return w - margin - width, h - margin - row * len(entries), width, row


def _draw_legend(draw, entries, font, layout, style):
    """Entries (kind, colour, label), one a row; kind is 'swatch' (paper) or 'line' (crease)."""
    x, y, _, row = layout
    size = font.size
    key = 1.6 * size
    for k, (kind, colour, label) in enumerate(entries):
        top = y + k * row
        if kind == "swatch":
            draw.rectangle([x, top + 0.25 * size, x + key, top + 1.1 * size], fill=_rgb255(colour), outline=_rgb255(style.boundary))
        else:
            draw.line([x, top + 0.7 * size, x + key, top + 0.7 * size], fill=_rgb255(colour), width=max(2, round(size / 6)))
        draw.text((x + key + 0.4 * size, top), label, font=font, fill=_rgb255(style.text), anchor="la")


def _legend(pattern: CreasePattern, style: Style) -> list[tuple[str, str, str]]:
    entries = [("swatch", style.front, "top side"), ("swatch", style.back, "underside")]
    present = set(pattern.crease_assignment)
    entries += [("line", style.mountain, "mountain")] if "M" in present else []
    entries += [("line", style.valley, "valley")] if "V" in present else []
    return entries


# ------------------------------------------------------------------------------ checks
def _check_texts(texts, n: int, name: str) -> list[list[str]] | None:
    """None, one string for every frame, or one string per frame -> per-frame lists of lines."""
    if texts is None:
        return None
    if isinstance(texts, str):
        texts = [texts] * n
    texts = list(texts)
    if len(texts) != n:
        raise ValueError(f"{name}: expected one string per frame ({n}), got {len(texts)}")
    return [str(t).splitlines() for t in texts]


def _check_overlay(overlay, n: int) -> tuple[list | None, list | None]:
    if overlay is None:
        return None, None
    if isinstance(overlay, str) or len(overlay) != 2:
        raise ValueError("overlay: expected a pair (raw lines, corrected lines), each one string per frame")
    return _check_texts(overlay[0], n, "overlay[0]"), _check_texts(overlay[1], n, "overlay[1]")


def metric_lines(metrics) -> list[str]:
    """The readout under each frame: its worst gap and what passes paper through paper."""
    return [f"gap {g:.2e}  penetrations {int(p)}" for g, p in zip(metrics.gap_max, metrics.penetrations)]


def measured_overlay(pattern, raw_corners, corrected_corners) -> tuple[list[str], list[str]]:
    """(raw lines, corrected lines) measured from the corners: the default captions."""
    from origami_anim.metrics.measure import measure

    return metric_lines(measure(pattern, raw_corners)), metric_lines(measure(pattern, corrected_corners))
