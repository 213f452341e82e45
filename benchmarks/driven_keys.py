"""What solving driven keys costs: CPU seconds to resolve every key of a scene, once.

    .venv/bin/python benchmarks/driven_keys.py [--repeats 3]

For the shipped driven scenes (keyframes/petal_fold_driven.yaml, bird_base_driven.yaml,
miura_percent.yaml) and Miura-ori patterns folded by percentage (fold 0, 0.5, 1) of 36, 100 and
400 faces: the median over the repeats of the CPU time of `resolve_keyframes` on a fresh scene
(nothing cached), and each scene's worst key gap. One thread. Figures, not targets.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from origami_anim.io.scene_file import load_scene  # noqa: E402
from origami_anim.model import generators  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.scene import KeyframeSpec, Scene  # noqa: E402


def scenes():
    for name in ("petal_fold_driven", "bird_base_driven", "miura_percent"):
        yield name, load_scene(ROOT / "keyframes" / f"{name}.yaml")
    for n in (6, 10, 20):
        pattern = generators.miura_ori(n, n)
        root = generators.center_face(pattern)
        yield f"miura {n}x{n} by percentage", Scene("m", pattern, tuple(KeyframeSpec(fold=a, root=root) for a in (0.0, 0.5, 1.0)))


def cpu_seconds(scene: Scene) -> tuple[float, float]:
    fresh = Scene(scene.name, scene.pattern, scene.keyframes)  # no keys cached on it
    start = time.process_time()
    keys = resolve_keyframes(fresh)
    return time.process_time() - start, max(k.gap for k in keys)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'scene':32} {'faces':>5} {'keys':>4} {'cpu s':>7} {'worst gap':>9}")
    for name, scene in scenes():
        runs = [cpu_seconds(scene) for _ in range(args.repeats)]
        print(f"{name:32} {scene.pattern.n_faces:5d} {len(scene.keyframes):4d} "
              f"{statistics.median(r[0] for r in runs):7.2f} {max(r[1] for r in runs):9.1e}")


if __name__ == "__main__":
    main()
