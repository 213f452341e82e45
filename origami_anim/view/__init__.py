"""`origami-anim view`: one self-contained HTML page to scrub the fold in.

The page holds the run's glTF export (corrected and raw animations, `export.gltf`), the per-frame
gap and penetration, the keys' frames and names, and three.js (the npm package `three`, MIT
licence, in `vendor/three/` with its LICENSE), so it opens from disk with no network. It draws
with three.js in the browser: play/pause, a timeline to scrub, raw | corrected | side by side, an
orbit camera, and the plot of gap and penetration under the timeline with a cursor.

Its first view is the project's own camera (`render.camera._view`: fitted to the corrected fold
over the sequence, centred) and its lights are the renderer's, so a frame in the page looks like
the same frame of `origami-anim render` (tests/test_view.py measures the difference).
"""
from __future__ import annotations

import base64
import functools
import http.server
import json
import tempfile
import threading
from pathlib import Path

import numpy as np

from origami_anim.io.atomic import atomic_path

HERE = Path(__file__).resolve().parent
VENDOR = HERE / "vendor" / "three"
THREE_MODULES = ("three.core.js", "three.module.js", "BufferGeometryUtils.js", "SkeletonUtils.js", "GLTFLoader.js",
                 "OrbitControls.js")
THREE_VERSION = "0.187.0"
VIEW_SIZE = (960, 540)
"""The aspect the first view is fitted for (a 16:9 pane); the page keeps its vertical field of view."""


def write_view(run, path) -> Path:
    """Write the page for a pipeline Run to `path` (whole, or not at all)."""
    from origami_anim.export.gltf import export_gltf

    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        glb = export_gltf(run, Path(tmp) / "fold.glb", sequences=("corrected", "raw")).read_bytes()
    page = page_html(run, glb)
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return path


def page_html(run, glb: bytes) -> str:
    title = f"{run.scene.name}: raw and corrected"
    modules = "\n".join(_module(name, (VENDOR / name).read_text(encoding="utf-8")) for name in THREE_MODULES)
    modules += "\n" + _module("viewer.js", (HERE / "viewer.js").read_text(encoding="utf-8"))
    template = (HERE / "page.html").read_text(encoding="utf-8")
    data = json.dumps(page_data(run, glb), separators=(",", ":")).replace("</", "<\\/")
    return template.format(title=_escape(title), data=data, modules=modules, three_version=THREE_VERSION)


def page_data(run, glb: bytes) -> dict:
    from origami_anim.interpolation import frame_captions, key_names
    from origami_anim.render.gl import AMBIENT, HEADLIGHT, KEY_FROM, KEYLIGHT
    from origami_anim.render.style import Style

    scene = run.scene
    return {
        "name": scene.name, "fps": scene.animation.fps, "frames": int(run.n_frames),
        "keyFrames": run.key_frames.astype(int).tolist(), "keyNames": key_names(scene), "captions": frame_captions(scene),
        "gap": {"raw": _floats(run.raw_metrics.gap_max), "corrected": _floats(run.corrected_metrics.gap_max)},
        "penetration": {"raw": run.raw_metrics.penetrations.astype(int).tolist(),
                        "corrected": run.corrected_metrics.penetrations.astype(int).tolist()},
        "view": first_view(run), "background": Style().background, "ambient": AMBIENT,
        # directions in camera coordinates (right, up, back): the lights turn with the orbit camera
        "lights": [[[0.0, 0.0, 1.0], HEADLIGHT], [KEY_FROM.tolist(), KEYLIGHT]],
        "glb": base64.b64encode(glb).decode("ascii"),
    }


def first_view(run, size=VIEW_SIZE) -> dict:
    """The project's camera for the corrected sequence, in glTF's y-up world."""
    from origami_anim.render import Camera
    from origami_anim.render.camera import _view

    view = _view(Camera(), [run.raw_corners(), run.corrected_corners()], *size, frame_on=1)
    pose = view.poses[0]
    return {"fov": float(np.degrees(view.yfov)), "aspect": size[0] / size[1], "near": float(view.znear), "far": float(view.zfar),
            "eye": _y_up(pose[:3, 3]), "target": _y_up(pose[:3, 3] - pose[:3, 2]), "up": _y_up(pose[:3, 1])}


def _y_up(v) -> list[float]:
    """The glTF root node turns the z-up world y-up: (x, y, z) -> (x, z, -y)."""
    return [float(v[0]), float(v[2]), float(-v[1])]


def _floats(values) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float)]


def _module(name: str, source: str) -> str:
    safe = source.replace("</script", "<\\/script")  # the same text to JavaScript, not the end of this element
    return f'<script type="text/plain" id="{name}">{safe}</script>'


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def serve(path, port: int = 8000) -> http.server.ThreadingHTTPServer:
    """An HTTP server on 127.0.0.1 for the page's folder (port 0: any free one), not yet serving."""
    path = Path(path).resolve()
    handler = functools.partial(_QuietHandler, directory=str(path.parent))
    return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        pass


def serve_in_background(server) -> threading.Thread:
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    return thread
