"""Shared fixtures: the shipped scenes and small patterns built in code."""
from pathlib import Path

import numpy as np
import pytest

from origami_anim import CreasePattern, KeyframeSpec, Scene

ROOT = Path(__file__).resolve().parent.parent
KEYFRAMES = ROOT / "keyframes"
SHARED = ROOT.parent / "shared"


@pytest.fixture(autouse=True)
def _render_in_process(monkeypatch):
    """Videos rendered inside the test process use one process unless a test asks for workers:
    once a process has drawn, its workers come from a fork server (see render/workers.py), whose
    start-up would add seconds to every small test video. The CLI run as a subprocess keeps its
    default (every core), and tests/test_workers.py asks for workers explicitly."""
    from origami_anim.render import workers

    monkeypatch.setattr(workers, "default_workers", lambda: 1)


def shipped_scenes():
    return sorted(KEYFRAMES.glob("*.yaml"))


@pytest.fixture(scope="session")
def petal_scene():
    from origami_anim.io.scene_file import load_scene

    return load_scene(KEYFRAMES / "petal_fold.yaml")


@pytest.fixture(scope="session")
def paper_scene():
    """The Petal fold with the paper's settings: explicit dynamics, k = D = 1, dt = 0.01."""
    from origami_anim.io.scene_file import load_scene

    return load_scene(KEYFRAMES / "petal_fold_paper.yaml")


@pytest.fixture
def valley_pattern():
    return CreasePattern([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]], {(1, 4): "V"})


def valley_scene(angle=90.0, inbetweens=10, interpolation="slerp", **correction):
    pattern = CreasePattern([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]], {(1, 4): "V"})
    keys = (KeyframeSpec(name="flat", flat=True), KeyframeSpec(name="folded", fold_angles={"1-4": angle}))
    scene = Scene("valley", pattern, keys)
    scene = scene.with_correction(**correction) if correction else scene
    from dataclasses import replace

    return replace(scene, animation=replace(scene.animation, inbetweens=inbetweens, interpolation=interpolation))


def perturbed(poses, scale=0.05, angle=0.1, seed=0):
    """Poses with every face moved and turned a little at random (hinges opened)."""
    from scipy.spatial.transform import Rotation

    from origami_anim.model.poses import Poses, quat_multiply

    rng = np.random.default_rng(seed)
    shape = poses.pos.shape
    turn = Rotation.from_rotvec(rng.normal(size=shape).reshape(-1, 3) * angle).as_quat().reshape(shape[:-1] + (4,))
    return Poses(quat_multiply(turn, poses.rot), poses.pos + rng.normal(size=shape) * scale)
