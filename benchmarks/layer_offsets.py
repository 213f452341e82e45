"""The render's layer offsets at 10,000 faces x 123 frames: one block-diagonal system (before) against
one factorisation of the per-frame matrix solved for every frame at once (after), in one run.

    .venv/bin/python benchmarks/layer_offsets.py [--size 100] [--frames 123] [--repeats 2]

The input is a Miura-ori of size x size cells (100: 10,000 faces) folded by its rigid motion from
rho = 0.7 pi to 0.97 pi, so every frame has creases folded past 120 degrees: `layer_offsets` skips
frames with nothing flat, and this input gives it none to skip. Prints, per formulation, the best
wall time over the repeats (interleaved), the peak of Python-tracked memory (tracemalloc: numpy's
arrays, not what SuperLU or cholespy allocate for their factors in C/C++) and the peak resident
memory above the start (VmHWM after resetting it through /proc/self/clear_refs, which sees every
allocation), then the largest difference between the two as a share of the sheet.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core, both formulations alike

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.model.kinematics import assignment_signs, face_normals, fold_angles_from_corners, fold_sides  # noqa: E402
from origami_anim.render.paper_mesh import LAYER_OFFSET, layer_offsets  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from layer_offsets_reference import block_diagonal_layer_offsets  # noqa: E402  (the formulation before)


def inputs(size: int, frames: int):
    pattern = gen.miura_ori(size, size)
    corners = gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.linspace(0.7 * np.pi, 0.97 * np.pi, frames))).corners(pattern)
    normals = face_normals(pattern, corners)
    angles = fold_angles_from_corners(pattern, corners, normals=normals)
    sides = fold_sides(angles, assignment_signs(pattern))
    return pattern, (pattern, normals, angles, sides, LAYER_OFFSET * pattern.sheet_size)


def _status_kib(field: str) -> int | None:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return None


def _reset_peak_rss() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as clear:
            clear.write("5")  # resets VmHWM to the current resident size (Linux 4.0+)
        return True
    except OSError:
        return False


def measure(function, arguments):
    """(seconds, tracemalloc peak bytes, resident peak above the start in bytes or None, result)."""
    can_reset = _reset_peak_rss()
    start_rss = _status_kib("VmRSS")
    tracemalloc.start()
    start = time.perf_counter()
    result = function(*arguments)
    seconds = time.perf_counter() - start
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    peak_rss = _status_kib("VmHWM") if can_reset else None
    rss = None if peak_rss is None or start_rss is None else 1024 * (peak_rss - start_rss)
    return seconds, traced_peak, rss, result


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=100, help="Miura-ori cells per side (100: 10,000 faces)")
    parser.add_argument("--frames", type=int, default=123)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    pattern, arguments = inputs(args.size, args.frames)
    folded = int((np.abs(arguments[2]) > 2 * math.pi / 3).any(axis=1).sum())
    print(f"{pattern.n_faces:,} faces x {args.frames} frames ({folded} with a crease past 120 degrees), "
          f"{args.repeats} interleaved repeats, one thread")
    variants = {"before: block-diagonal spsolve": block_diagonal_layer_offsets,
                "after: factorised once, multi-RHS": layer_offsets}
    best = {name: (math.inf, 0, None, None) for name in variants}
    for _ in range(args.repeats):
        for name, function in variants.items():
            seconds, traced, rss, result = measure(function, arguments)
            old = best[name]
            rss_peak = rss if old[2] is None else old[2] if rss is None else max(rss, old[2])
            best[name] = (min(seconds, old[0]), max(traced, old[1]), rss_peak, result)
    print(f"{'formulation':36} {'best s':>8} {'tracemalloc peak MB':>20} {'RSS peak MB':>12}")
    for name, (seconds, traced, rss, _) in best.items():
        rss_text = "n/a" if rss is None else f"{rss / 1e6:.0f}"
        print(f"{name:36} {seconds:8.2f} {traced / 1e6:20.0f} {rss_text:>12}")
    before, after = (best[name] for name in variants)
    print(f"speed-up {before[0] / after[0]:.1f}x, tracemalloc peak / {before[1] / max(after[1], 1):.0f}")
    print(f"largest difference: {np.abs(before[3] - after[3]).max() / pattern.sheet_size:.1e} of the sheet")


if __name__ == "__main__":
    main()
