"""Memory of 10,000 faces x 123 frames end to end (issue 12, target 6: <= 500 MB, render included).

    .venv/bin/python benchmarks/memory.py [--size 100] [--baseline 0cca614|none] [--quality l] [--no-render]

The scene: a Miura-ori of size x size cells (`generators.miura_scene`: keys at zigzag angles 0,
90 and 162 degrees, 60 in-betweens a segment, 123 frames, projection solver, carried), written
to a scene file. Each command runs end to end as a person runs it (`origami-anim report FILE`,
`origami-anim render FILE -q Q`, with `--workers 1` where the command takes it, so one process
holds everything) in a fresh child process (all children at once: each peak is its own
process's, the seconds are inflated by the others), once with this tree's code and once with the code of
git revision `--baseline` (read with `git archive` into a temporary folder), in the same run.
Each child first runs the same command on a small Miura-ori, so numba's compiled kernels come
from its cache and their compilation stays out of the figures. Printed per run: the process's
resident peak (VmHWM: everything, the interpreter and the libraries included, as `ps` would
show), the resident size after the imports and the small run (the floor), wall seconds, and
[met]/[NOT met] against the target; with `--tracemalloc`, also the peak of Python-tracked
allocations (numpy's arrays, not what C libraries allocate on their own), in runs of its own.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import record

ROOT = Path(__file__).resolve().parent.parent
TARGET_MB = 500.0

CHILD = r"""
import json, sys, time, tracemalloc
from origami_anim.cli import main

def status(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024

command, small, scene, out, quality, workers, trace = sys.argv[1:8]
def argv(path, name):
    if command == "render":
        return ["render", path, "-o", f"{out}/{name}.mp4", "-q", quality]
    return ["report", path, "-o", out] + (["--workers", "1"] if workers == "yes" else [])
if main(argv(small, "small")) != 0:
    sys.exit("the warm-up run failed")
floor = status("VmRSS")
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the resident peak from here on (VmHWM reset to the current size)
if trace == "yes":
    tracemalloc.start()
start = time.perf_counter()
code = main(argv(scene, "large"))
seconds = time.perf_counter() - start
traced = tracemalloc.get_traced_memory()[1] if trace == "yes" else None
print(json.dumps({"code": code, "peak": status("VmHWM"), "floor": floor, "traced": traced, "seconds": seconds}))
"""


def write_scenes(folder: Path, size: int) -> tuple[Path, Path]:
    from origami_anim.io.scene_writer import save_scene
    from origami_anim.model import generators as gen

    paths = folder / "small.yaml", folder / f"miura_{size}.yaml"
    save_scene(gen.miura_scene(4, 4), paths[0])
    save_scene(gen.miura_scene(size, size), paths[1])
    return paths


def baseline_tree(revision: str, folder: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "origami_anim"], check=True,
                             capture_output=True).stdout
    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def start(source: Path, command: str, small: Path, scene: Path, out: Path, quality: str, new: bool, trace: bool):
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(source), "ORIGAMI_ANIM_MEMORY_MB": "100000"}  # measure, do not refuse
    return subprocess.Popen([sys.executable, "-c", CHILD, command, str(small), str(scene), str(out), quality,
                             "yes" if new and command == "report" else "no", "yes" if trace else "no"], env=env,
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=str(out))


def figures_of(child) -> dict:
    stdout, stderr = child.communicate()
    if child.returncode != 0 or not stdout.strip():
        return {"error": (stderr.strip().splitlines() or ["no output"])[-1]}
    return json.loads(stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=100, help="Miura-ori cells per side (100: 10,000 faces)")
    parser.add_argument("--baseline", default="0cca614", help="git revision of the old path (default: before "
                        "streaming; none: this tree only)")
    parser.add_argument("--quality", default="l", help="render quality preset (default l)")
    parser.add_argument("--no-render", dest="render", action="store_false", help="only the report command")
    parser.add_argument("--tracemalloc", action="store_true", help="also the tracemalloc peak, in runs of its own "
                        "(its bookkeeping of every allocation would inflate the resident peak)")
    record.add_arguments(parser)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        small, scene = write_scenes(tmp, args.size)
        sources = {"new (this tree)": ROOT}
        if args.baseline != "none":
            sources = {f"old ({args.baseline})": baseline_tree(args.baseline, tmp / "baseline"), **sources}
        commands = ["report"] + (["render"] if args.render else [])
        print(f"{args.size * args.size:,} faces x 123 frames ({scene.name}), one process per run, target <= "
              f"{TARGET_MB:.0f} MB resident peak")
        print(f"{'command':8} {'code':18} {'resident peak MB':>17} {'floor MB':>9} {'s':>7}")
        passes = [False] + ([True] if args.tracemalloc else [])
        peaks = {}
        runs = {(command, name, trace): start(source, command, small, scene,
                                              tmp / "out" / f"{command}-{name.split()[0]}-{trace}", args.quality,
                                              name.startswith("new"), trace)
                for trace in passes for command in commands for name, source in sources.items()}  # at once: peaks are per process
        for (command, name, trace), child in runs.items():
            figures = figures_of(child)
            if "error" in figures:
                print(f"{command:8} {name:18} failed: {figures['error']}")
                continue
            if trace:
                print(f"{command:8} {name:18} tracemalloc peak {figures['traced'] / 1e6:.0f} MB "
                      f"({figures['seconds']:.1f} s, traced)", flush=True)
                continue
            peak = peaks[command, name.split()[0]] = figures["peak"] / 1e6
            verdict = "[met]" if peak <= TARGET_MB else "[NOT met]"
            print(f"{command:8} {name:18} {peak:17.0f} {figures['floor'] / 1e6:9.0f} {figures['seconds']:7.1f}  {verdict}",
                  flush=True)
    record.write("memory", recorded_targets(peaks, args.size, args.baseline), args)


def recorded_targets(peaks: dict, size: int, baseline: str) -> list[record.Target]:
    """Target 6 as benchmarks/results/memory.json records it: the larger resident peak of report and render
    (this tree), beside the baseline revision's same command; only from a 10,000-face run with the render."""
    if size * size < 10_000 or ("render", "new") not in peaks:
        return []
    cases = [record.Case(what=f"origami-anim {command}", figure=peaks[command, "new"],
                         baseline_figure=peaks.get((command, "old")), met=peaks[command, "new"] <= TARGET_MB)
             for command in ("report", "render") if (command, "new") in peaks]
    return record.headline("12.6", f"resident peak (VmHWM), {size * size:,} faces x 123 frames, the larger command",
                           cases, unit="MB", goal=f"<= {TARGET_MB:g} MB end to end, render included",
                           baseline=f"revision {record.resolved(baseline)} (before streaming)")


if __name__ == "__main__":
    main()
