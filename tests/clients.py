"""The real programs the export tests hand files to, and why a test skips when one is absent.

`tools/ensure-clients.sh` installs them: Blender and Chromium from Debian, numpy 1.23.5 for
Blender's Python, and the npm packages in tools/clients (glTF-Validator, FOLD, three.js, Playwright).
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CLIENTS = ROOT / "tools" / "clients"
BLENDER_NUMPY = CLIENTS / "blender-numpy"
INSTALL = "run tools/ensure-clients.sh"


def need_node_package(name: str) -> None:
    if shutil.which("node") is None:
        pytest.skip(f"node is not installed ({INSTALL}, or apt-get install nodejs npm)")
    if not (CLIENTS / "node_modules" / name).is_dir():
        pytest.skip(f"the npm package {name} is not installed in tools/clients ({INSTALL})")


def node_json(script: str, *args, package: str, timeout: float = 120):
    """Run tools/clients/SCRIPT with node and parse the JSON it prints."""
    need_node_package(package)
    done = subprocess.run(["node", str(CLIENTS / script), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=CLIENTS)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def gltf_validator_issues(path) -> dict:
    """Khronos glTF-Validator's issue counts and messages for a .glb or .gltf file."""
    return node_json("validate_gltf.js", path, package="gltf-validator")


def need_blender() -> str:
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip(f"Blender is not installed ({INSTALL}, or apt-get install blender)")
    if not (BLENDER_NUMPY / "numpy").is_dir():
        pytest.skip("numpy 1.23.5 for Blender's glTF importer is missing in tools/clients/blender-numpy "
                    f"(Debian's Blender 3.4 fails on numpy 1.24; {INSTALL})")
    return blender


def blender_json(expression: str, timeout: float = 300):
    """Run a Python expression in headless Blender; it prints one line `RESULT <json>`."""
    import os

    blender = need_blender()
    env = dict(os.environ, PYTHONPATH=str(BLENDER_NUMPY))
    done = subprocess.run([blender, "-b", "--factory-startup", "--python-expr", expression], capture_output=True,
                          text=True, timeout=timeout, env=env)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(lines[-1][len("RESULT "):])


def need_chromium() -> str:
    import os

    chromium = os.environ.get("CHROMIUM") or shutil.which("chromium")
    if chromium is None:
        pytest.skip(f"Chromium is not installed ({INSTALL}, or apt-get install chromium)")
    for package in ("playwright-core", "three"):
        need_node_package(package)
    return chromium


def three_frame(glb, params: dict, out_png, timeout: float = 180) -> dict:
    """Draw one frame of a glTF animation with three.js' GLTFLoader in headless Chromium."""
    import os
    import tempfile

    chromium = need_chromium()
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(params, f)
    try:
        done = subprocess.run(["node", str(CLIENTS / "three_frame.js"), str(glb), f.name, str(out_png)],
                              capture_output=True, text=True, timeout=timeout, env=dict(os.environ, CHROMIUM=chromium))
    finally:
        os.unlink(f.name)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)
