"""Smoothness in time: how far the farthest corner moves between consecutive frames.

A corrected animation must not pop: no frame may move any corner by more than 2x the largest step
the raw frames take in its segment (issue 8). `corner_steps` gives the worst step per frame,
`step_ratio` each corrected frame's worst step over its segment's largest raw step.
"""
from __future__ import annotations

import numpy as np

STEP_LIMIT = 2.0
"""A corrected frame's worst corner step may be at most this times its segment's largest raw step."""


def corner_steps(corners: np.ndarray) -> np.ndarray:
    """The largest distance any corner moves from the frame before, per frame (N,) (0 for the first)."""
    if len(corners) < 2:
        return np.zeros(len(corners))
    return np.concatenate([[0.0], np.linalg.norm(np.diff(corners, axis=0), axis=2).max(axis=1)])


def step_ratio(raw: np.ndarray, corrected: np.ndarray, key_frames: np.ndarray) -> np.ndarray:
    """Each corrected frame's worst corner step over the largest raw step of its segment (N,).

    Frame j > 0 belongs to the segment that ends at the first key at or after it; a segment whose
    raw frames stand still gives infinity where the corrected frame moves (0 where it does not).
    """
    raw_steps, steps = corner_steps(raw), corner_steps(corrected)
    segment = np.searchsorted(np.asarray(key_frames), np.arange(len(raw)), side="left")
    largest = np.zeros(len(key_frames) + 1)
    np.maximum.at(largest, segment, raw_steps)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(steps > 0, steps / largest[segment], 0.0)
    return ratio
