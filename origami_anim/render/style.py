"""Colours of the paper, its lines, the background and the text."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np







# ------------------------------------------------------------------------------ settings
def _srgb(hex_colour: str) -> np.ndarray:
    h = hex_colour.lstrip("#")
    return np.array([int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4)])


@dataclass(frozen=True)
class Style:
    """Colours (sRGB hex) of the paper, its lines, the background and the text."""

    front: str = "#e2a63c"  # the sheet's top side: a kami colour
    back: str = "#f7f3ea"  # the underside: off-white paper
    background: str = "#dfe2e5"
    mountain: str = "#b0281f"
    valley: str = "#1f5cbf"
    unassigned: str = "#6e665c"
    flat: str = "#b8ad9c"  # 'F' creases: drawn, but faint
    boundary: str = "#3a332b"
    text: str = "#1c1c1c"
    panel: str = "#ffffff"

    def crease_colour(self, assignment: str) -> str:
        return {"M": self.mountain, "V": self.valley, "F": self.flat}.get(assignment, self.unassigned)
