"""Pin and contact together: pinned faces are obstacles that move on their own (raw) path.

`effects: [{pin: {faces: [...]}}, {contact: {thickness: T}}]`: the pinned faces stay exactly at
their interpolated pose (`effects.pin`), and contact moves only the others. `PinnedContact` is
`effects.contact.Contact` with three changes, each keeping the pinned faces where the solver puts
them (their raw pose):

- A move from a collision-free frame first carries the whole sheet with the pinned faces' own
  rigid motion (the best fit of their corners' move, one rotation and translation for all of
  them). A rigid motion keeps every distance, and the straight path there, x -> (1 - s) x +
  s (R x + t), is an invertible affine map of space for every s while R turns by less than 180
  degrees, so it crosses nothing (two disjoint triangles stay disjoint under a one-to-one map):
  no CCD is needed for it. From there the pinned faces have (nearly) nothing left to move and the
  continuous check stops only the others.
- A pinned face that the check would still stop (pinned faces moving relative to each other into
  paper in the way) is refused with a `ContactError`: contact cannot hold it and keep the paper
  whole.
- The thickness pushes leave the pinned faces where they are (the other side of each pair takes
  the push over the rounds).

The Newton closing (`effects.contact_barrier.close`) holds the pinned faces as the faces a step
never moves (`NewtonState.fixed`), so a closed frame has them where they started.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from origami_anim.effects.contact import MIN_SHARE, Contact, ContactError

STUCK_SHARE = 0.01
"""A pinned corner left farther than this share of the check's floor (MIN_SHARE thicknesses) from its
place was stopped by the check; nearer, it is put there (too little to reach any pair, which the
check keeps at least the floor apart)."""

HALF_TURN = np.radians(179.0)
"""The pinned faces' turn between two frames the carrying path is used for (it is free below 180)."""


@dataclass(frozen=True, eq=False)
class PinnedContact(Contact):
    """Contact of one pattern at one thickness whose `pinned` faces (P,) go where they are sent."""

    pinned: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @cached_property
    def pinned_corners(self) -> np.ndarray:
        return np.flatnonzero(np.isin(self.pattern.face_of_corner, self.pinned))

    def move(self, previous: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """`previous` carried with the pinned faces, then moved toward `proposed` as far as each free
        face can go without crossing; the pinned faces end exactly at their `proposed` corners."""
        pc = self.pinned_corners
        out = super().move(carried_with(previous, proposed, pc), proposed)
        stuck = float(np.abs(out[pc] - proposed[pc]).max(initial=0.0))
        if stuck > STUCK_SHARE * MIN_SHARE * self.thickness:
            raise ContactError(f"contact: a pinned face (of faces {self.pinned[:6].tolist()}) would pass through other "
                               f"paper on its way to its pose (stopped {stuck:.3g} short: the raw frames bring "
                               "pinned faces closer than the thickness, or through paper held between them); pin faces "
                               "that move together, or fewer")
        out[pc] = proposed[pc]
        return out

    def separated(self, corners: np.ndarray) -> np.ndarray | None:
        pushed = super().separated(corners)
        if pushed is not None:
            pushed[self.pinned_corners] = corners[self.pinned_corners]
        return pushed

    def layered_start(self, corners: np.ndarray, face_orders) -> np.ndarray:
        """The stated layer order stacked about the first pinned face's level (it stays where it is)."""
        out = super().layered_start(corners, face_orders)
        pc = self.pinned_corners
        out = out - (out[pc[0]] - corners[pc[0]])  # the stack shifted along its normal as a whole
        if np.abs(out[pc] - corners[pc]).max() > STUCK_SHARE * MIN_SHARE * self.thickness:
            raise ContactError("contact: the first key's layer order puts the pinned faces at different levels of "
                               "its stack, so some of them would have to move; pin faces of one layer")
        out[pc] = corners[pc]
        return out


def carried_with(previous: np.ndarray, proposed: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """`previous` (C, 3) moved rigidly by the motion that best takes its `corners` to theirs in
    `proposed` (Kabsch); `previous` itself when they do not move or turn by HALF_TURN or more."""
    a, b = previous[corners], proposed[corners]
    if not len(corners) or np.array_equal(a, b):
        return previous
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((b - cb).T @ (a - ca))
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, 1.0, d]) @ vt
    if np.arccos(np.clip(0.5 * (np.trace(rotation) - 1.0), -1.0, 1.0)) >= HALF_TURN:
        return previous
    return (previous - ca) @ rotation.T + cb


def contact_for(pattern, thickness: float, effects) -> Contact:
    """The contact operator of a run: a `PinnedContact` when the scene also pins faces."""
    pin = next((t for t in effects if t.kind == "pin"), None)
    if pin is None:
        return Contact(pattern, thickness)
    return PinnedContact(pattern, thickness, pinned=pin.pinned_faces(pattern))
