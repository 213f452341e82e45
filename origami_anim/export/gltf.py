"""A run as a glTF 2.0 animation (.glb or .gltf), written with pygltflib.

Layout: one root node `origami` turns the project's z-up world into glTF's y-up (-90 degrees about
x); under it one node per face. Rigid models animate each face node's translation and rotation
(the run's poses as they are: quaternions are scalar-last in both). A model whose faces deform
(spring-mesh) keeps the face nodes still and gives each face mesh one morph target per frame,
played by a one-hot weights channel. Each face mesh has three primitives: the top side (front
colour), the underside (back colour, reversed winding) and its outline as lines in the crease
assignment colours, lifted a hair off each side so they are not lost in the paper. Colours are the
renderer's (`render.style.Style`). Times are frame / fps. `asset.extras` states the units.
"""
from __future__ import annotations

import base64
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib as g

from origami_anim import __version__
from origami_anim.io.atomic import atomic_path
from origami_anim.model.kinematics import face_normals
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.render.style import Style, _srgb

Z_UP_TO_Y_UP = [-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]
LINE_LIFT = 1e-3
"""How far the outline lines sit off each side of the paper, in units of the sheet's size."""
SEQUENCES = ("corrected", "raw")


@dataclass(frozen=True)
class Sequence:
    """One animation: rigid poses, or (for a deforming model) corner positions only."""

    name: str
    poses: Poses | None
    corners: np.ndarray  # (N, C, 3)


def run_sequences(run, which=("corrected",)) -> list[Sequence]:
    """The named sequences of a pipeline Run ('corrected', 'raw')."""
    out = []
    for name in which:
        if name not in SEQUENCES:
            raise ValueError(f"sequence {name!r} is not one of {', '.join(SEQUENCES)}")
        if name == "raw":
            out.append(Sequence("raw", run.raw, run.raw_corners()))
        else:
            out.append(Sequence("corrected", run.corrected, run.corrected_corners()))
    return out


def export_gltf(run, path, sequences=("corrected",), style: Style = Style()) -> Path:
    """Write the run's sequences as one glTF file; .glb is binary, .gltf embeds its buffer."""
    path = Path(path)
    document = gltf_document(run.scene.pattern, run_sequences(run, sequences), run.scene.animation.fps,
                             style, title=run.scene.name)
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".glb":
            document.save_binary(str(tmp))
        else:
            embed_buffer(document)
            document.save_json(str(tmp))
    return path


def gltf_document(pattern: CreasePattern, sequences: list[Sequence], fps: float, style: Style = Style(),
                  title: str = "origami") -> g.GLTF2:
    deforming = any(s.poses is None for s in sequences)
    if deforming and len(sequences) > 1:
        raise ValueError("a deforming model's frames are morph targets of the meshes: export one sequence "
                         "(corrected or raw), not both")
    builder = _Builder(pattern, style)
    builder.materials()
    if deforming:
        builder.meshes(morph_corners=sequences[0].corners)
        builder.nodes(None)
        builder.morph_animation(sequences[0], fps)
    else:
        builder.meshes()
        builder.nodes(sequences[0].poses)
        for seq in sequences:
            builder.rigid_animation(seq, fps)
    n_frames = len(sequences[0].corners)
    builder.doc.asset = g.Asset(version="2.0", generator=f"origami-anim {__version__}", extras={
        "title": title,
        "units": "sheet units: the crease pattern's own coordinates, 1 glTF unit = 1 sheet unit "
                 f"(the sheet's bounding-box diagonal is {pattern.sheet_size:.6g})",
        "up": "the sheet's z-up world turned y-up by the root node `origami`",
        "fps": fps, "frames": n_frames, "faces": pattern.n_faces,
        "animations": [s.name for s in sequences],
        "model": "morph targets (deforming faces)" if deforming else "rigid faces: one node per face",
    })
    return builder.finish()


class _Blob:
    """The one binary buffer: arrays appended 4-byte aligned, one bufferView each."""

    def __init__(self, doc: g.GLTF2):
        self.doc = doc
        self.parts: list[bytes] = []
        self.size = 0

    def view(self, array: np.ndarray, target: int | None = None) -> int:
        data = np.ascontiguousarray(array).tobytes()
        stride = array.itemsize * array.shape[1] if target == g.ARRAY_BUFFER else None  # accessors share views
        pad = (-self.size) % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        self.doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=self.size, byteLength=len(data), target=target,
                                                 byteStride=stride))
        self.parts.append(data)
        self.size += len(data)
        return len(self.doc.bufferViews) - 1

    def accessor(self, view: int, offset: int, count: int, kind: str, component: int, values=None) -> int:
        bounds = {}
        if values is not None:  # POSITION and animation inputs need their bounds
            bounds = dict(min=values.min(axis=0).astype(float).tolist(), max=values.max(axis=0).astype(float).tolist())
        self.doc.accessors.append(g.Accessor(bufferView=view, byteOffset=offset, count=count, type=kind,
                                             componentType=component, **bounds))
        return len(self.doc.accessors) - 1

    def accessors_per_face(self, array: np.ndarray, starts: np.ndarray, counts: np.ndarray, kind: str,
                           target: int | None = None, bounds: bool = False) -> list[int]:
        """One accessor per face over rows starts[f]:starts[f] + counts[f] of a float32 or uint32 array."""
        view = self.view(array, target)
        component = g.UNSIGNED_INT if array.dtype == np.uint32 else g.FLOAT
        row_bytes = array.itemsize * (array.shape[1] if array.ndim > 1 else 1)
        return [self.accessor(view, int(s) * row_bytes, int(n), kind, component,
                              array[s:s + n] if bounds else None) for s, n in zip(starts, counts)]

    def data(self) -> bytes:
        return b"".join(self.parts)


class _Builder:
    FRONT, BACK, LINE = 0, 1, 2

    def __init__(self, pattern: CreasePattern, style: Style):
        self.pattern, self.style = pattern, style
        self.doc = g.GLTF2()
        self.blob = _Blob(self.doc)
        self.lift = LINE_LIFT * pattern.sheet_size

    def materials(self) -> None:
        def paper(name, colour):
            rgba = [*(_srgb(colour) ** 2.2).tolist(), 1.0]  # the renderer's linear light
            return g.Material(name=name, doubleSided=False, pbrMetallicRoughness=g.PbrMetallicRoughness(
                baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=1.0))

        lines = g.Material(name="crease lines", pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0, roughnessFactor=1.0),
            extensions={"KHR_materials_unlit": {}})
        self.doc.materials = [paper("paper front", self.style.front), paper("paper back", self.style.back), lines]
        self.doc.extensionsUsed = ["KHR_materials_unlit"]

    # --------------------------------------------------------------- geometry
    def _face_geometry(self):
        """Fan triangles as corner indices within their face (uint32), and each face's first and count."""
        p = self.pattern
        tri = p.triangles - p.corner_offsets[p.triangle_face][:, None]  # corner index within its face
        tri_counts = p.face_sizes - 2
        tri_starts = np.concatenate([[0], np.cumsum(tri_counts)[:-1]])
        return tri.astype(np.uint32), tri_starts, tri_counts

    def _line_colours(self) -> np.ndarray:
        p, s = self.pattern, self.style
        palette = np.array([_srgb(s.crease_colour(a)) for a in p.crease_assignment] + [_srgb(s.boundary)]) ** 2.2
        crease = p.crease_of_corner  # -1 on the outline
        colour = palette[np.where(crease >= 0, crease, len(palette) - 1)]
        return np.repeat(colour, 4, axis=0).astype(np.float32)  # 4 line ends per corner

    def _line_positions(self, corners: np.ndarray, normals_per_corner: np.ndarray) -> np.ndarray:
        """(4C, 3): per corner its edge to the next corner, lifted above the top, then below the underside."""
        q = corners[self.pattern.next_corner]
        up = self.lift * normals_per_corner
        return np.stack([corners + up, q + up, corners - up, q - up], axis=1).reshape(-1, 3).astype(np.float32)

    def meshes(self, morph_corners: np.ndarray | None = None) -> None:
        p = self.pattern
        c = p.n_corners
        base = p.corner_local if morph_corners is None else np.column_stack([p.corner_xy, np.zeros(c)])
        up = np.tile([0.0, 0.0, 1.0], (c, 1))
        starts, counts = p.corner_offsets[:-1], p.face_sizes
        positions = self.blob.accessors_per_face(base.astype(np.float32), starts, counts, g.VEC3,
                                                 g.ARRAY_BUFFER, bounds=True)
        normal_top = self.blob.accessors_per_face(up.astype(np.float32), starts, counts, g.VEC3, g.ARRAY_BUFFER)
        normal_bottom = self.blob.accessors_per_face(-up.astype(np.float32), starts, counts, g.VEC3, g.ARRAY_BUFFER)
        tri, tri_starts, tri_counts = self._face_geometry()
        top = self.blob.accessors_per_face(tri.reshape(-1), 3 * tri_starts, 3 * tri_counts, g.SCALAR,
                                           g.ELEMENT_ARRAY_BUFFER)
        bottom = self.blob.accessors_per_face(tri[:, ::-1].reshape(-1), 3 * tri_starts, 3 * tri_counts, g.SCALAR,
                                              g.ELEMENT_ARRAY_BUFFER)
        line_base = self._line_positions(base, up)
        lines = self.blob.accessors_per_face(line_base, 4 * starts, 4 * counts, g.VEC3, g.ARRAY_BUFFER, bounds=True)
        colours = self.blob.accessors_per_face(self._line_colours(), 4 * starts, 4 * counts, g.VEC3, g.ARRAY_BUFFER)
        targets = self._morph_targets(morph_corners, base, line_base) if morph_corners is not None else None
        for f in range(p.n_faces):
            t = targets[f] if targets else None
            prims = [
                g.Primitive(attributes=g.Attributes(POSITION=positions[f], NORMAL=normal_top[f]), indices=top[f],
                            material=self.FRONT, targets=t and t["top"]),
                g.Primitive(attributes=g.Attributes(POSITION=positions[f], NORMAL=normal_bottom[f]), indices=bottom[f],
                            material=self.BACK, targets=t and t["bottom"]),
                g.Primitive(attributes=g.Attributes(POSITION=lines[f], COLOR_0=colours[f]), mode=g.LINES,
                            material=self.LINE, targets=t and t["lines"]),
            ]
            weights = [1.0] + [0.0] * (len(morph_corners) - 1) if morph_corners is not None else None
            self.doc.meshes.append(g.Mesh(name=f"face {f}", primitives=prims, weights=weights))

    def _morph_targets(self, corners: np.ndarray, base: np.ndarray, line_base: np.ndarray) -> list[dict]:
        """Per face: frame k's displacement of positions and normals from the flat sheet, per primitive."""
        p = self.pattern
        starts, counts = p.corner_offsets[:-1], p.face_sizes
        normals = face_normals(p, corners)[:, p.face_of_corner]  # (N, C, 3)
        out = [{"top": [], "bottom": [], "lines": []} for _ in range(p.n_faces)]
        up = np.array([0.0, 0.0, 1.0])
        for frame, (xyz, n) in enumerate(zip(corners, normals)):
            vertex = g.ARRAY_BUFFER
            shift = self.blob.accessors_per_face((xyz - base).astype(np.float32), starts, counts, g.VEC3, vertex,
                                                 bounds=True)
            turn_top = self.blob.accessors_per_face((n - up).astype(np.float32), starts, counts, g.VEC3, vertex)
            turn_bottom = self.blob.accessors_per_face((up - n).astype(np.float32), starts, counts, g.VEC3, vertex)
            line_shift = self.blob.accessors_per_face(self._line_positions(xyz, n) - line_base, 4 * starts,
                                                      4 * counts, g.VEC3, vertex, bounds=True)
            for f in range(p.n_faces):
                out[f]["top"].append({"POSITION": shift[f], "NORMAL": turn_top[f]})
                out[f]["bottom"].append({"POSITION": shift[f], "NORMAL": turn_bottom[f]})
                out[f]["lines"].append({"POSITION": line_shift[f]})
        return out

    # ------------------------------------------------------- nodes, animation
    def nodes(self, poses: Poses | None) -> None:
        n = self.pattern.n_faces
        root = g.Node(name="origami", rotation=Z_UP_TO_Y_UP, children=list(range(1, n + 1)))
        faces = []
        for f in range(n):
            node = g.Node(name=f"face_{f}", mesh=f)
            if poses is not None:
                node.translation = poses.pos[0, f].tolist()
                node.rotation = _unit(poses.rot[0, f]).tolist()
            faces.append(node)
        self.doc.nodes = [root, *faces]
        self.doc.scenes = [g.Scene(name="origami", nodes=[0])]
        self.doc.scene = 0

    def _times(self, n_frames: int, fps: float) -> int:
        times = (np.arange(n_frames) / fps).astype(np.float32)
        view = self.blob.view(times)
        return self.blob.accessor(view, 0, n_frames, g.SCALAR, g.FLOAT, times[:, None])

    def rigid_animation(self, seq: Sequence, fps: float) -> None:
        n, f = seq.poses.n_frames, self.pattern.n_faces
        times = self._times(n, fps)
        rot = _continuous(_unit(seq.poses.rot)).transpose(1, 0, 2).reshape(-1, 4).astype(np.float32)
        pos = seq.poses.pos.transpose(1, 0, 2).reshape(-1, 3).astype(np.float32)
        starts, counts = np.arange(f) * n, np.full(f, n)
        rotations = self.blob.accessors_per_face(rot, starts, counts, g.VEC4)
        translations = self.blob.accessors_per_face(pos, starts, counts, g.VEC3)
        samplers, channels = [], []
        for face in range(f):
            for output, path in ((translations[face], "translation"), (rotations[face], "rotation")):
                samplers.append(g.AnimationSampler(input=times, output=output, interpolation=g.ANIM_LINEAR))
                channels.append(g.AnimationChannel(sampler=len(samplers) - 1,
                                                   target=g.AnimationChannelTarget(node=face + 1, path=path)))
        self.doc.animations.append(g.Animation(name=seq.name, samplers=samplers, channels=channels))

    def morph_animation(self, seq: Sequence, fps: float) -> None:
        n = len(seq.corners)
        times = self._times(n, fps)
        one_hot = np.eye(n, dtype=np.float32).reshape(-1)
        weights = self.blob.accessor(self.blob.view(one_hot), 0, n * n, g.SCALAR, g.FLOAT)
        samplers = [g.AnimationSampler(input=times, output=weights, interpolation=g.ANIM_LINEAR)]
        channels = [g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=f + 1, path="weights"))
                    for f in range(self.pattern.n_faces)]
        self.doc.animations.append(g.Animation(name=seq.name, samplers=samplers, channels=channels))

    def finish(self) -> g.GLTF2:
        data = self.blob.data()
        self.doc.buffers = [g.Buffer(byteLength=len(data))]
        self.doc.set_binary_blob(data)
        return self.doc


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions of a face are on the same side ((N, F, 4)): glTF's
    linear rotation sampler interpolates between the stored values, the long way round if negated."""
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.ones((1, q.shape[1])), np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)])
    return q * flips[..., None]


def embed_buffer(document: g.GLTF2) -> None:
    """For .gltf: the binary blob as a base64 data URI in the JSON (one self-contained file)."""
    data = document.binary_blob()
    document.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
