"""Captions, gap readouts and the crease legend drawn over rendered frames (PIL)."""
from __future__ import annotations

import contextlib

from functools import lru_cache
from pathlib import Path

import numpy as np

from origami_anim.model.pattern import CreasePattern

from origami_anim.render.style import Style, _srgb


FONTS = Path(__file__).resolve().parent / "fonts"
"""Open Sans 1.10 (Apache License 2.0, fonts/LICENSE), as pyrender shipped it."""


@lru_cache(maxsize=16)
def _font(size: int, bold: bool = False):
    from PIL import ImageFont

    path = FONTS / f"OpenSans-{'Bold' if bold else 'Regular'}.ttf"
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
    w = int(max(_text_length(line, font) for line in lines)) + 2 * pad
    h = int(size * (1 + LINE_SPACING * (len(lines) - 1))) + 2 * pad
    return (x, y - h if from_bottom else y, w, h), pad


@lru_cache(maxsize=256)
def _text_length(line: str, font) -> float:
    """The advance of a line of text (kept: a frame's readouts share lines with the frame before
    and with the other pane's)."""
    return _measure().textlength(line, font=font)


@lru_cache(maxsize=8)
def _panel_table(panel: str) -> np.ndarray:
    """(3, 256) uint8: each channel's value under the translucent panel, for every value it covers."""
    under = np.arange(256.0)[None, :]
    return (0.22 * under + 0.78 * 255 * _srgb(panel)[:, None]).astype(np.uint8)


def _blend_panel(image: np.ndarray, box, style: Style) -> None:
    """A translucent light panel behind text, blended in place (Pillow has no alpha on RGB): looked
    up per channel, the same values as the float blend at a fifth of its cost."""
    x, y, w, h = (int(v) for v in box)
    region = image[max(y, 0):max(y + h, 0), max(x, 0):max(x + w, 0)]
    table = _panel_table(style.panel)
    for c in range(3):
        region[..., c] = table[c].take(region[..., c])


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
    in red the sides of a half the fold leaves the view through. (One frame: a video draws
    through one `_Annotator`, which keeps what does not change between frames.)"""
    h, w = frame.shape[:2]
    return _Annotator((w, h), len(halves), style, legend).annotate(frame.copy(), halves, banner, edges)


class _Annotator:
    """The text over a video's frames, for frames of one size and number of halves.

    What is the same from frame to frame (banner, captions, legend: their panels and text) is drawn
    once per distinct banner and captions, as a per-pixel affine layer `image * gain + offset`
    found by drawing it over black and over white (a translucent panel and antialiased text are
    both affine in what lies under them), and laid with integer numpy over the boxes it covers.
    Only the readouts, which change every frame, are drawn per frame, in their own boxes.
    """

    def __init__(self, size: tuple[int, int], halves: int, style: Style, legend: list[tuple[str, str, str]] | None):
        self.size, self.halves, self.style, self.legend = size, halves, style, legend
        w, h = size
        self.half_w = w // halves
        self.margin, big_size, small_size = _sizes(h)
        self.big, self.small = _font(big_size, True), _font(small_size)
        self._layers: dict[tuple, list] = {}

    def annotate(self, image: np.ndarray, halves: list[dict], banner: str = "", edges=None) -> np.ndarray:
        """`image` (h, w, 3) with its text, drawn in place."""
        w, h = self.size
        half_w = self.half_w
        if len(halves) > 1:
            image[:, half_w - 1:half_w + 1] = (0.4 * 255 + 0.6 * 255 * _srgb(self.style.boundary)).astype(np.uint8)
        if edges is not None:
            _mark_edges(image, edges, half_w, max(3, h // 120))
        captions = tuple(half.get("caption") or "" for half in halves)
        for region, gain, offset in self._static_layer(banner, captions):
            under = image[region].astype(np.uint32)
            image[region] = ((under * gain + offset) // 255).astype(np.uint8)
        measure = _measure()
        for k, half in enumerate(halves):
            if half.get("lines"):
                block = (*_text_box(measure, half["lines"], self.small, k * half_w + self.margin, h - self.margin,
                                    from_bottom=True), half["lines"], self.small)
                region = _clipped(block[0], w, h)
                if region is not None:
                    image[region] = _drawn(image[region], region, [block], self.style)
        return image

    def _static_layer(self, banner: str, captions: tuple[str, ...]) -> list:
        """[(region, gain, offset)]: gain and offset (uint32, x255) of the panels and text that
        do not change with the frame, per box they cover; kept per (banner, captions)."""
        key = (banner, captions)
        if key not in self._layers:
            if len(self._layers) >= 16:  # per-frame captions (render_frames) must not pile up
                self._layers.clear()
            self._layers[key] = self._draw_static(banner, captions)
        return self._layers[key]

    def _draw_static(self, banner: str, captions: tuple[str, ...]) -> list:
        w, h = self.size
        measure, big, margin = _measure(), self.big, self.margin
        items = []  # (blocks, legend or None, box): each drawn into its own box
        caption_y = margin
        if banner:
            box, pad = _text_box(measure, [banner], big, 0, margin)
            box = ((w - box[2]) // 2, *box[1:])
            items.append(([(box, pad, [banner], big)], None, box))
            caption_y += box[3] + margin // 2
        for k, caption in enumerate(captions):
            if caption:
                block = (*_text_box(measure, [caption], big, k * self.half_w + margin, caption_y), [caption], big)
                items.append(([block], None, block[0]))
        if self.legend:
            layout = _legend_layout(measure, self.legend, self.small, margin, w, h)
            pad = self.small.size // 3
            box = (layout[0] - pad, layout[1] - pad, layout[2] + 2 * pad, layout[3] * len(self.legend) + 2 * pad)
            items.append(([], (self.legend, self.small, layout), box))
        layers = []
        for blocks, legend, box in items:
            region = _clipped(box, w, h)
            if region is None:
                continue
            shape = (region[0].stop - region[0].start, region[1].stop - region[1].start, 3)
            black = _drawn(np.zeros(shape, np.uint8), region, blocks, self.style, legend).astype(np.uint32)
            white = _drawn(np.full(shape, 255, np.uint8), region, blocks, self.style, legend).astype(np.uint32)
            layers.append((region, white - black, 255 * black + 127))
        return layers


def _clipped(box, w: int, h: int):
    """The (rows, columns) slices of box (x, y, w, h) inside a w x h frame, None if it is outside."""
    x, y, bw, bh = (int(v) for v in box)
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + bw, w), min(y + bh, h)
    return (slice(y0, y1), slice(x0, x1)) if x1 > x0 and y1 > y0 else None


def _drawn(canvas: np.ndarray, region, blocks, style: Style, legend=None) -> np.ndarray:
    """`canvas` (the pixels of `region` of the frame) with the blocks' panels blended and their
    text drawn, and `legend` (entries, font, layout) if given; coordinates are the frame's."""
    from PIL import Image, ImageDraw

    oy, ox = region[0].start, region[1].start
    canvas = canvas.copy()
    for (x, y, bw, bh), *_ in blocks:
        _blend_panel(canvas, (x - ox, y - oy, bw, bh), style)
    if legend is not None:
        entries, font, (lx, ly, lw, row) = legend
        pad = font.size // 3
        _blend_panel(canvas, (lx - pad - ox, ly - pad - oy, lw + 2 * pad, row * len(entries) + 2 * pad), style)
    pil = Image.fromarray(canvas)
    draw = ImageDraw.Draw(pil)
    for (x, y, _, _), pad, lines, font in blocks:
        for i, line in enumerate(lines):
            draw.text((x - ox + pad, y - oy + pad + i * LINE_SPACING * font.size), line, font=font,
                      fill=_rgb255(style.text), anchor="la")
    if legend is not None:
        entries, font, (lx, ly, lw, row) = legend
        _draw_legend(draw, entries, font, (lx - ox, ly - oy, lw, row), style)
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
