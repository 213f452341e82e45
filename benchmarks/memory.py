"""Memory of 10,000 faces x 123 frames end to end (issue 12, target 6: <= 500 MB, render included).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/memory.py [--size 100] [--baseline main|none]
        [--quality l] [--render-workers 1 all] [--no-render] [--tracemalloc]

The scene: a Miura-ori of size x size cells (`generators.miura_scene`: keys at zigzag angles 0,
90 and 162 degrees, 60 in-betweens a segment, 123 frames, projection solver, carried), written
to a scene file. Each command runs end to end as a person runs it (`origami-anim report FILE
--workers 1`, `origami-anim render FILE -q Q --workers W` for each W of --render-workers, "all"
meaning the default, every core) in a fresh child process (all children at once: each peak is
its own process's, the seconds are inflated by the others), with this tree's code and with the
code of git revision `--baseline` (read with `git archive` into a folder named by the commit,
kept between runs). Each tree first runs the small scene's report and render once in processes
of their own, so that numba's compiled kernels are on disk, and each child runs its command on
the small scene before the measured run, so compilation and first-use costs stay out of the
figures.

Printed per run: `peak` the command's own resident peak (VmHWM: everything, the interpreter and
the libraries included, as `ps` would show); `floor` its resident size after the imports and the
small run; `largest child` the largest resident peak of a child process (a render worker, the
ffmpeg encoder), sampled every 20 ms; `sum` the command's peak plus every child's, an upper
bound on what the run needed at once (a worker forked from the command counts the pages it
shares with it again); `Pss` the largest sum over the command and its children of their
proportional set sizes (a page shared by k processes counts 1/k in each, libraries shared with
processes outside the run included: a lower bound), sampled every 20 ms; wall seconds.

What [met]/[NOT met] is judged on (the `judged` column): `sum` for `report` and `render
--workers 1` (one Python process and the encoder, which share nothing but libc: the sum is what
they held); `Pss` for the render on every core, whose workers are forked from the command and
share its pages: adding their peaks counts every shared page once per process (two workers: the
command's size three times over), while their Pss summed at its largest is what the machine held
at once (each page once). Both figures are printed. With `--tracemalloc`, also the peak of Python-tracked allocations
(numpy's arrays, not what C libraries allocate on their own), in runs of its own.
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
import json, os, sys, threading, time, tracemalloc
from origami_anim.cli import main

def status(field, pid="self"):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None

def pss(pid):
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                if line.startswith("Pss:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None

def descendants(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            children = [int(c) for c in f.read().split()]
    except OSError:
        return []
    return children + [d for c in children for d in descendants(c)]

class Sampler(threading.Thread):
    # Every 20 ms: each descendant's own resident peak (VmHWM, as the kernel keeps it) and the sum
    # of the proportional set sizes (Pss: a page shared by k processes counts 1/k in each) of this
    # process and all its descendants, whose largest value is what the machine held at once. A
    # child counts from its second sample with the same name on: between fork and exec a spawned
    # encoder still runs in this process's memory (vfork), which would be counted twice.
    def __init__(self):
        super().__init__(daemon=True)
        self.me, self.peaks, self.names, self.total, self.done = os.getpid(), {}, {}, 0, threading.Event()
    def run(self):
        last = {}
        while not self.done.wait(0.02):
            total, now = pss(self.me) or 0, {}
            for pid in descendants(self.me):
                try:
                    with open(f"/proc/{pid}/comm") as f:
                        now[pid] = f.read().strip()
                except OSError:
                    continue
                if last.get(pid) != now[pid]:
                    continue
                peak = status("VmHWM", pid)
                if peak is not None:
                    self.names[pid] = now[pid]
                    self.peaks[pid] = max(self.peaks.get(pid, 0), peak)
                    total += pss(pid) or 0
            last = now
            self.total = max(self.total, total)

command, small, scene, out, quality, workers, trace = sys.argv[1:8]
def argv(path, name):
    if command == "render":
        return ["render", path, "-o", f"{out}/{name}.mp4", "-q", quality] + (["--workers", workers] if workers else [])
    return ["report", path, "-o", out] + (["--workers", workers] if workers else [])
if main(argv(small, "small")) != 0:
    sys.exit("the warm-up run failed")
floor = status("VmRSS")
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the resident peak from here on (VmHWM reset to the current size)
if trace == "yes":
    tracemalloc.start()
sampler = Sampler()
sampler.start()
start = time.perf_counter()
code = main(argv(scene, "large"))
seconds = time.perf_counter() - start
sampler.done.set()
sampler.join()
traced = tracemalloc.get_traced_memory()[1] if trace == "yes" else None
others = sorted(((peak, sampler.names[pid]) for pid, peak in sampler.peaks.items()), reverse=True)
print(json.dumps({"code": code, "peak": status("VmHWM"), "floor": floor, "traced": traced, "seconds": seconds,
                  "others": others, "total": sampler.total}))
"""


def write_scenes(folder: Path, size: int) -> tuple[Path, Path]:
    from origami_anim.io.scene_writer import save_scene
    from origami_anim.model import generators as gen

    paths = folder / "small.yaml", folder / f"miura_{size}.yaml"
    save_scene(gen.miura_scene(4, 4), paths[0])
    save_scene(gen.miura_scene(size, size), paths[1])
    return paths


def baseline_tree(revision: str) -> Path:
    """The package at `revision`, read with `git archive` into a folder named by its commit that is
    kept between runs: git archive gives every file the commit's time, so numba's cache of
    compiled kernels beside the sources stays valid and a baseline is not measured compiling."""
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", revision], check=True, capture_output=True,
                            text=True).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"origami-anim-memory-baseline-{commit[:12]}"
    if not (folder / "origami_anim").is_dir():
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "origami_anim"], check=True,
                                 capture_output=True).stdout
        partial = folder.with_name(folder.name + ".partial")
        partial.mkdir(parents=True, exist_ok=True)
        subprocess.run(["tar", "-x", "-C", str(partial)], input=archive, check=True)
        partial.rename(folder)
    return folder


def fill_cache(source: Path, small: Path, out: Path) -> None:
    """Run the small scene's report and render once in a process of their own (sequentially), so
    that every measured child finds numba's compiled kernels on disk rather than compiling them
    while it is measured (a first run on a fresh tree compiles ~50 kernels: hundreds of MB)."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    for command in (["report", str(small), "-o", str(out)], ["render", str(small), "-o", str(out / "s.mp4"), "-q", "l"]):
        subprocess.run([sys.executable, "-m", "origami_anim", *command], env=env, capture_output=True, cwd=str(out))


def start(source: Path, command: str, small: Path, scene: Path, out: Path, quality: str, workers: str, trace: bool):
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(source), "ORIGAMI_ANIM_MEMORY_MB": "100000"}  # measure, do not refuse
    return subprocess.Popen([sys.executable, "-c", CHILD, command, str(small), str(scene), str(out), quality,
                             workers, "yes" if trace else "no"], env=env,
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
    parser.add_argument("--baseline", default="main", help="git revision to compare with (default main; none: "
                        "this tree only); it must take --workers")
    parser.add_argument("--quality", default="l", help="render quality preset (default l)")
    parser.add_argument("--render-workers", nargs="+", default=["1", "all"], help="render with these --workers "
                        "(all: the command's default, every core), one run each (default: 1 all)")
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
            sources = {f"old ({args.baseline})": baseline_tree(args.baseline), **sources}
        for name, source in sources.items():
            (tmp / "cache" / name.split()[0]).mkdir(parents=True)
            fill_cache(source, small, tmp / "cache" / name.split()[0])
        commands = [("report", "1")] + ([("render", "" if w == "all" else w) for w in args.render_workers]
                                        if args.render else [])
        print(f"{args.size * args.size:,} faces x 123 frames ({scene.name}), one process per run, target <= "
              f"{TARGET_MB:.0f} MB")
        print(f"{'command':22} {'code':18} {'peak MB':>8} {'floor MB':>9} {'largest child':>14} {'sum MB':>7} "
              f"{'Pss MB':>7} {'s':>7}  judged on")
        passes = [False] + ([True] if args.tracemalloc else [])
        peaks = {}
        runs = {(command, workers, name, trace): start(source, command, small, scene,
                                                       tmp / "out" / f"{command}{workers}-{name.split()[0]}-{trace}",
                                                       args.quality, workers, trace)
                for trace in passes for command, workers in commands for name, source in sources.items()}  # at once
        for (command, workers, name, trace), child in runs.items():
            label = f"{command} --workers {workers or 'all'}"
            figures = figures_of(child)
            if "error" in figures:
                print(f"{label:22} {name:18} failed: {figures['error']}")
                continue
            if trace:
                print(f"{label:22} {name:18} tracemalloc peak {figures['traced'] / 1e6:.0f} MB "
                      f"({figures['seconds']:.1f} s, traced)", flush=True)
                continue
            peak, others = figures["peak"] / 1e6, figures["others"]
            # The command's process and every child's own peak added up (render workers, the encoder):
            # an upper bound (a worker forked from the command counts the pages it shares with it again).
            total = peak + sum(p for p, _ in others) / 1e6
            other = f"{others[0][0] / 1e6:.0f} {others[0][1][:6]}" if others else "-"
            on_pss = command == "render" and workers != "1"  # forked workers share the command's pages
            judged = figures["total"] / 1e6 if on_pss else total
            peaks[label, name.split()[0]] = judged
            verdict = "[met]" if judged <= TARGET_MB else "[NOT met]"
            print(f"{label:22} {name:18} {peak:8.0f} {figures['floor'] / 1e6:9.0f} {other:>14} {total:7.0f} "
                  f"{figures['total'] / 1e6:7.0f} {figures['seconds']:7.1f}  {'Pss' if on_pss else 'sum':3} "
                  f"{judged:4.0f} {verdict}", flush=True)
    record.write("memory", recorded_targets(peaks, args.size, args.baseline), args)


def recorded_targets(peaks: dict, size: int, baseline: str) -> list[record.Target]:
    """Target 6 as benchmarks/results/memory.json records it: each command run's judged figure (this tree:
    the command's and its children's resident peaks added up, or for the render on every core their Pss
    summed at its largest), beside the baseline revision's same command; only from a 10,000-face run with
    the render."""
    if size * size < 10_000 or not any(label.startswith("render") for label, code in peaks if code == "new"):
        return []
    cases = [record.Case(what=f"origami-anim {label}", figure=mb, baseline_figure=peaks.get((label, "old")),
                         met=mb <= TARGET_MB)
             for (label, code), mb in peaks.items() if code == "new"]
    return record.headline("12.6", f"resident peak (VmHWM, children added; the render on every core: Pss summed "
                           f"at its largest), {size * size:,} faces x 123 frames, the largest command",
                           cases, unit="MB", goal=f"<= {TARGET_MB:g} MB end to end, render included",
                           baseline=f"revision {record.resolved(baseline)}")


if __name__ == "__main__":
    main()
