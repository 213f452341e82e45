"""What the renderer draws from: one sequence of frames whose corners are made a few frames at a
time, never all at once.

A run keeps rigid faces as poses (69 MB a sequence at 10,000 faces x 123 frames) and makes
corners from them when asked; every frame's corners at once would be 118 MB a sequence, and
the renderer used to hold them, lifted for the layer offsets, for both sequences. A
`CornerSource` wraps either what a run keeps (`Poses`) or corners already made (an (N, C, 3)
array, as the API has always taken): `corners(frames)` makes the corners of a few frames, and
`chunks()` walks the whole sequence that way. Corners made frame by frame are the same numbers as
made all at once (every step is per frame), so what is drawn does not depend on the chunking.
"""
from __future__ import annotations

from typing import Iterator

import numpy as np

from origami_anim.model.poses import Poses, checked_corners, checked_poses

CHUNK_FRAMES = 8
"""Frames whose corners are made at once when a whole sequence is walked (about 1 MB each at 10,000 faces)."""


class CornerSource:
    """One sequence's corners, (N, C, 3), made from its poses (rigid faces) or read from an array."""

    def __init__(self, pattern, poses: Poses | None = None, corners: np.ndarray | None = None):
        self.pattern, self.poses, self.array = pattern, poses, corners
        self.n_frames = len(corners) if corners is not None else poses.n_frames
        self._bounds = None

    @staticmethod
    def of(pattern, sequence, name: str = "corners") -> "CornerSource":
        """`sequence` as a source: a CornerSource as it is, Poses (checked against the pattern), or
        corner positions (`checked_corners`: a ValueError naming `name` when they are not)."""
        if isinstance(sequence, CornerSource):
            return sequence
        if isinstance(sequence, Poses):
            return CornerSource(pattern, poses=checked_poses(pattern, sequence, name))
        return CornerSource(pattern, corners=checked_corners(pattern, sequence, name))

    @property
    def n_corners(self) -> int:
        return self.array.shape[1] if self.array is not None else self.pattern.n_corners

    def __len__(self) -> int:
        return self.n_frames

    def corners(self, frames) -> np.ndarray:
        """(n, C, 3): the corners of the frames `frames` (a slice or indices)."""
        if self.array is not None:
            return self.array[frames]
        return self.poses[frames].corners(self.pattern)

    def frame(self, i: int) -> np.ndarray:
        """(C, 3): frame i's corners."""
        return self.corners(slice(i, i + 1))[0]

    def chunks(self, step: int = CHUNK_FRAMES) -> Iterator[tuple[slice, np.ndarray]]:
        """(frames, their corners) over the whole sequence, `step` frames at a time."""
        for start in range(0, self.n_frames, step):
            frames = slice(start, min(start + step, self.n_frames))
            yield frames, self.corners(frames)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (3,) each: the smallest and largest coordinates over every corner of every frame
        (found once: the view and the shadow both ask)."""
        if self._bounds is None:
            lows, highs = zip(*[(c.reshape(-1, 3).min(axis=0), c.reshape(-1, 3).max(axis=0)) for _, c in self.chunks()])
            self._bounds = np.min(lows, axis=0), np.max(highs, axis=0)
        return self._bounds

    def all(self) -> np.ndarray:
        """(N, C, 3): every frame's corners at once (only where a caller needs them whole)."""
        return self.array if self.array is not None else self.poses.corners(self.pattern)
