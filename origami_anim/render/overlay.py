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


def _annotate(frame: np.ndarray, halves: list[dict], style: Style, legend: list[tuple[str, str, str]] | None) -> np.ndarray:
    """Each half's caption (top left) and readout lines (bottom left), a divider, and a legend."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    half_w = w // len(halves)
    margin = max(4, h // 40)
    big, small = _font(max(10, round(h * 0.042)), True), _font(max(9, round(h * 0.03)))
    measure = _measure()
    blocks = []  # (box, pad, lines, font)
    for k, half in enumerate(halves):
        x = k * half_w + margin
        if half.get("caption"):
            blocks.append((*_text_box(measure, [half["caption"]], big, x, margin), [half["caption"]], big))
        if half.get("lines"):
            blocks.append((*_text_box(measure, half["lines"], small, x, h - margin, from_bottom=True), half["lines"], small))
    image = frame.copy()
    for box, *_ in blocks:
        _blend_panel(image, box, style)
    if legend:
        layout = _legend_layout(measure, legend, small, margin, w, h)
        pad = small.size // 3
        _blend_panel(image, (layout[0] - pad, layout[1] - pad, layout[2] + 2 * pad, layout[3] * len(legend) + 2 * pad), style)
    if len(halves) > 1:
        image[:, half_w - 1:half_w + 1] = (0.4 * 255 + 0.6 * 255 * _srgb(style.boundary)).astype(np.uint8)
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    for (x, y, _, _), pad, lines, font in blocks:
        for i, line in enumerate(lines):
            draw.text((x + pad, y + pad + i * LINE_SPACING * font.size), line, font=font, fill=_rgb255(style.text), anchor="la")
    if legend:
        _draw_legend(draw, legend, small, layout, style)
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
