"""Pinning: the hand that holds the paper. `effects: [{pin: {faces: [0, 3]}}]` (or `vertices: [4]`).

Pinned faces stay exactly (bit for bit) at their interpolated pose on every frame, with contact too
(`effects.contact_pin`: a pinned face is an obstacle contact never moves); correction
moves only the others, which close their gaps toward the held faces. `vertices` pins every face
that touches one of those vertices (a hand holding the sheet at a point holds the paper around
it). How each solver holds them (`Held`):
- projection and the dynamics solvers: the pinned faces start each frame at their raw pose and are
  put back there after every iteration (a dynamics face also stops: velocity and spin 0), so the
  other faces' fits and springs pull toward them;
- spring-mesh: the pinned faces' corners likewise (the corners and their velocities);
- kinematic and newton: the pinned faces are the gauge the step never moves (kinematic: one face,
  its tree root; newton: any number, each a face the Levenberg-Marquardt step leaves where it is).
Every stored frame then takes the pinned faces' raw pose itself, so they are the interpolated
pose exactly, not a refit of it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from origami_anim.errors import SettingProblem


@dataclass(frozen=True)
class Pin:
    kind: ClassVar[str] = "pin"
    faces: tuple[int, ...] = ()
    vertices: tuple[int, ...] = ()

    @classmethod
    def from_params(cls, params) -> "Pin":
        return cls(tuple(int(i) for i in params.get("faces", ()) or ()),
                   tuple(int(i) for i in params.get("vertices", ()) or ()))

    def problems(self, where: tuple) -> list[SettingProblem]:
        if not self.faces and not self.vertices:
            return [SettingProblem(where, "pin needs the paper it holds: faces: [face indices] or vertices: "
                                   "[vertex indices], at least one, e.g. `- pin: {faces: [0]}`")]
        return []

    def pattern_problems(self, pattern, where: tuple) -> list[SettingProblem]:
        """Indices that name no face or vertex of `pattern`, each at its place in the list."""
        out = []
        for name, values, count in (("faces", self.faces, pattern.n_faces), ("vertices", self.vertices, pattern.n_vertices)):
            for k, i in enumerate(values):
                if not 0 <= i < count:
                    out.append(SettingProblem(where + (name, k), (
                        f"{i} is not a {name[:-1] if name == 'faces' else 'vertex'} index of this pattern; "
                        f"allowed: 0..{count - 1}")))
        return out

    def pinned_faces(self, pattern) -> np.ndarray:
        """The faces held: those listed and those touching a listed vertex, sorted (P,)."""
        faces = set(self.faces)
        if self.vertices:
            touching = np.isin(pattern.vertex_of_corner, np.asarray(self.vertices))
            faces |= set(np.unique(pattern.face_of_corner[touching]).tolist())
        return np.array(sorted(faces), dtype=np.int64)

    @staticmethod
    def refusal(solver_name: str) -> str:
        return f"pin holds faces still while correction moves the others; solver {solver_name} cannot hold them"


@dataclass(frozen=True, eq=False)
class Held:
    """The pinned faces of one run and their raw (interpolated) place on every frame."""

    faces: np.ndarray  # (P,) face indices
    corners: np.ndarray  # (Q,) their corner indices
    rot: np.ndarray  # (N, P, 4) raw quaternions
    pos: np.ndarray  # (N, P, 3) raw centroids
    corner_pos: np.ndarray  # (N, Q, 3) raw corner positions

    @classmethod
    def of(cls, pattern, term: Pin, raw) -> "Held":
        faces = term.pinned_faces(pattern)
        corners = np.flatnonzero(np.isin(pattern.face_of_corner, faces))
        return cls(faces, corners, raw.rot[:, faces].copy(), raw.pos[:, faces].copy(),
                   raw.corners(pattern)[:, corners])

    def restricted(self, frames: slice) -> "Held":
        """The same pin for the frames `frames` of the run only, renumbered from 0 (one chunk)."""
        return Held(self.faces, self.corners, self.rot[frames], self.pos[frames], self.corner_pos[frames])

    def start_poses(self, start, frames: slice):
        """Rigid start poses with the pinned faces at their raw pose."""
        from origami_anim.model.poses import Poses

        rot, pos = start.rot.copy(), start.pos.copy()
        rot[:, self.faces], pos[:, self.faces] = self.rot[frames], self.pos[frames]
        return Poses(rot, pos)

    def start_corners(self, start: np.ndarray, frames: slice) -> np.ndarray:
        out = np.array(start, dtype=float)
        out[:, self.corners] = self.corner_pos[frames]
        return out

    def hold_dynamics(self, state, frames: slice) -> None:
        """A rigid dynamics state's pinned faces back at their raw pose, at rest."""
        state.rot[:, self.faces], state.pos[:, self.faces] = self.rot[frames], self.pos[frames]
        state.vel[:, self.faces] = 0.0
        state.omega[:, self.faces] = 0.0

    def hold_mesh(self, state, frames: slice) -> None:
        state.pos[:, self.corners] = self.corner_pos[frames]
        state.vel[:, self.corners] = 0.0

    def hold_projection(self, state, frames: slice) -> None:
        from origami_anim.solvers import projection

        projection.hold_faces(state, self.faces, self.rot[frames], self.pos[frames])

    def store_poses(self, rot: np.ndarray, pos: np.ndarray, frames) -> None:
        """Stored rigid frames (rot, pos) given the pinned faces' raw pose exactly, in place."""
        rot[..., self.faces, :], pos[..., self.faces, :] = self.rot[frames], self.pos[frames]

    def store_corners(self, corners: np.ndarray, frames) -> None:
        corners[..., self.corners, :] = self.corner_pos[frames]
