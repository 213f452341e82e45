"""What the video's soft ground shadow costs per frame.

    .venv/bin/python benchmarks/render_cost.py [--quality m] [--frames 40] [--repeats 3]

Renders the same frames of the Petal fold comparison (both panes, the demo's captions and
readouts) with and without the shadow, the two interleaved in every repeat so a busy machine
slows both alike, and prints per frame the CPU time of the process (all threads: Mesa's
software renderer draws on several) and the fastest wall time, each the best of the repeats
(on a shared machine the least disturbed run is the closest to the cost). Rendering only: no
encoding (the video writer's cost does not change with the shadow).
"""
import argparse
import time
from pathlib import Path

import numpy as np

from origami_anim.io.scene_file import load_scene
from origami_anim.pipeline import run
from origami_anim.render import Camera, Extras, Style
from origami_anim.render.comparison import _Comparison
from origami_anim.render.quality import QUALITY

SCENE = Path(__file__).resolve().parent.parent / "keyframes" / "petal_fold.yaml"


def ms_per_frame(result, quality, frames, shadow: bool) -> tuple[float, float]:
    """(CPU, wall) milliseconds per frame."""
    raw, corrected = result.raw_corners(), result.corrected_corners()
    with _Comparison(result.scene.pattern, raw, corrected, quality, Camera(), ("raw", "corrected"), None, Style(),
                     Extras(shadow=shadow)) as comparison:
        comparison.frame(int(frames[0]))  # the first frame sets GL up: not timed
        cpu, wall = time.process_time(), time.perf_counter()
        for i in frames:
            comparison.frame(int(i))
        return (1000.0 * (time.process_time() - cpu) / len(frames), 1000.0 * (time.perf_counter() - wall) / len(frames))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quality", default="m", choices=list(QUALITY))
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    result = run(load_scene(SCENE))
    frames = np.linspace(0, result.raw.n_frames - 1, args.frames).round().astype(int)
    times = {False: [], True: []}
    for _ in range(args.repeats):
        for shadow in (False, True):
            times[shadow].append(ms_per_frame(result, QUALITY[args.quality], frames, shadow))
    q = QUALITY[args.quality]
    best = {k: np.min(np.array(v), axis=0) for k, v in times.items()}
    print(f"Petal fold, {len(frames)} frames at {q.width}x{q.height}, best of {args.repeats} interleaved repeats")
    for shadow, label in ((False, "without shadow"), (True, "with shadow")):
        print(f"  {label:15} CPU {best[shadow][0]:6.1f} ms per frame, wall {best[shadow][1]:6.1f} ms")
    extra = best[True] - best[False]
    print(f"  the shadow costs CPU {extra[0]:.1f} ms per frame ({100 * extra[0] / best[False][0]:.0f} %), "
          f"wall {extra[1]:.1f} ms ({100 * extra[1] / best[False][1]:.0f} %)")


if __name__ == "__main__":
    main()
