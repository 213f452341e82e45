"""Render quality presets: one table, from which the CLI's `--quality` choices and help derive.

Sizes are of the whole side-by-side frame (both halves); each half is `width // 2` wide. `fps` is
the highest output frame rate: a sequence made at a higher rate is thinned to it (its duration
kept), one made at a lower rate plays at its own. `line_px` is the crease line width in pixels at
the camera's target.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Quality:
    name: str
    width: int
    height: int
    fps: int
    line_px: float

    def describe(self) -> str:
        return f"{self.name}: {self.width}x{self.height} (two {self.width // 2}x{self.height} halves), up to {self.fps} fps"


QUALITY: dict[str, Quality] = {
    q.name: q
    for q in (
        Quality("l", 960, 540, 15, 2.5),
        Quality("m", 1280, 720, 30, 3.0),
        Quality("h", 1920, 1080, 60, 4.5),
    )
}
DEFAULT_QUALITY = "m"


def get_quality(name: str) -> Quality:
    try:
        return QUALITY[name]
    except KeyError:
        raise ValueError(f"quality: unknown preset {name!r} (choose one of {', '.join(QUALITY)})") from None


def quality_help() -> str:
    """One line per preset, for the CLI's --quality help."""
    return "; ".join(q.describe() for q in QUALITY.values()) + f" (default {DEFAULT_QUALITY})"
