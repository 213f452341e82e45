"""The MuJoCo peer of `bench`: the same correction done by a general-purpose physics engine, faces
as free bodies joined by `connect` constraints at shared vertices. A research comparison, loaded
only when the bench asks for peers and `mujoco` imports (the `peers` extra)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses


class MujocoPeer:
    """The correction done by MuJoCo: faces as free bodies, `connect` constraints at shared vertices.

    Built once per pattern; every frame resets the data, sets the raw poses (at rest) and steps.
    """

    def __init__(self, pattern: CreasePattern, timestep: float = 0.01):
        import mujoco

        self.mujoco = mujoco
        self.pattern = pattern
        self.timestep = timestep
        self.model = mujoco.MjModel.from_xml_string(mjcf(pattern, timestep))
        self.data = mujoco.MjData(self.model)
        self.available = True
        self.note = (f"MuJoCo {mujoco.__version__}: {pattern.n_faces} free bodies, {self.model.neq} connect constraints, "
                     f"timestep {timestep:g}, solref {2 * timestep:g} 1 (the stiffest allowed)")

    @staticmethod
    def maybe(pattern: CreasePattern, timestep: float = 0.01):
        """The peer, or a stand-in whose `note` says why there is none."""
        try:
            return MujocoPeer(pattern, timestep)
        except ImportError:
            return _Missing("skipped", "the `mujoco` package is not installed (pip install mujoco, or the `peers` extra)")
        except Exception as e:  # a model MuJoCo rejects is a peer row saying so, not a failed bench
            return _Missing("error", f"MuJoCo rejected the model: {type(e).__name__}: {e}")

    def run(self, raw: Poses, steps: Sequence[int], keep_poses: bool = False) -> dict:
        """Step every frame to each count in `steps` (sorted): the seconds spent up to each count
        over all frames, how many frames MuJoCo found unstable, and the poses at each count if asked."""
        mj, m, d = self.mujoco, self.model, self.data
        steps = list(steps)
        seconds = np.zeros(len(steps))
        qpos = np.zeros((len(steps), raw.n_frames, self.pattern.n_faces, 7))
        unstable = 0
        for j in range(raw.n_frames):  # one simulation per frame, by the engine's nature
            mj.mj_resetData(m, d)
            start = time.perf_counter()
            q = d.qpos.reshape(-1, 7)
            q[:, :3] = raw.pos[j]
            q[:, 3] = raw.rot[j, :, 3]  # MuJoCo quaternions are scalar-first
            q[:, 4:] = raw.rot[j, :, :3]
            done, elapsed = 0, time.perf_counter() - start
            for k, n in enumerate(steps):
                start = time.perf_counter()
                if n > done:
                    mj.mj_step(m, d, nstep=n - done)
                elapsed += time.perf_counter() - start
                done = n
                seconds[k] += elapsed
                qpos[k, j] = d.qpos.reshape(-1, 7)
            unstable += d.warning[mj.mjtWarning.mjWARN_BADQACC].number
        out = {"seconds": seconds, "unstable": unstable}
        if keep_poses:
            out["poses"] = [Poses(np.concatenate([q[..., 4:], q[..., 3:4]], axis=-1), q[..., :3]) for q in qpos]
        return out


@dataclass
class _Missing:
    status: str
    note: str
    available: bool = False


def mjcf(pattern: CreasePattern, timestep: float = 0.01, thickness: float = 1e-3) -> str:
    """MJCF of the pattern: one free body per face at its flat place (frame at its centroid, with
    its mass and inertia; a lamina of `thickness` times the sheet size, so that MuJoCo's
    A + B >= C inertia check holds), and one connect constraint per copy to its vertex's first
    copy, anchored at that first copy's corner."""
    mass, inertia = pattern.masses, pattern.inertia_body
    extra = mass * (thickness * pattern.sheet_size) ** 2 / 12.0
    ixx, iyy, izz, ixy = inertia[:, 0, 0] + extra, inertia[:, 1, 1] + extra, inertia[:, 2, 2], inertia[:, 0, 1]
    cx, cy = pattern.centroids.T
    bodies = "".join(
        f'<body name="f{f}" pos="{cx[f]:.17g} {cy[f]:.17g} 0"><freejoint/><inertial pos="0 0 0" mass="{mass[f]:.17g}" '
        f'fullinertia="{ixx[f]:.17g} {iyy[f]:.17g} {izz[f]:.17g} {ixy[f]:.17g} 0 0"/></body>'
        for f in range(pattern.n_faces))
    first, other = _copy_links(pattern)
    solref = f"{2 * timestep:g} 1"
    local = pattern.corner_local
    links = "".join(
        f'<connect body1="f{pattern.face_of_corner[a]}" body2="f{pattern.face_of_corner[b]}" '
        f'anchor="{local[a, 0]:.17g} {local[a, 1]:.17g} 0" solref="{solref}"/>'
        for a, b in zip(first, other))
    return (f'<mujoco model="{_xml_escape(pattern.name)}"><option timestep="{timestep:g}" gravity="0 0 0">'
            f'<flag contact="disable"/></option><worldbody>{bodies}</worldbody><equality>{links}</equality></mujoco>')


def _copy_links(pattern: CreasePattern) -> tuple[np.ndarray, np.ndarray]:
    """(first copy, other copy) corner pairs: every copy of a vertex but the first, tied to the first."""
    order = np.argsort(pattern.vertex_of_corner, kind="stable")
    v = pattern.vertex_of_corner[order]
    first = order[np.searchsorted(v, v)]
    keep = first != order
    return first[keep], order[keep]


def _xml_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
