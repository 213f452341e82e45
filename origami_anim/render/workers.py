"""A video's frames rendered by worker processes and handed back in order (`render --workers N`).

The frames are split into contiguous chunks (`CHUNK` frames each); each worker, a process forked
from this one with its own GL context, renders the chunks it is given with `render_frame_range`
and sends each frame back through a pipe. Frames are yielded strictly in order, so the encoder
sees the same stream as from one process; a worker gets its next chunk only while the frames
waiting for their turn stay within a few chunks, so memory stays bounded however long the video.

Forked, not spawned, and this process does not draw: a forked worker shares this process's pages
(its modules, numba's kernels, the run's poses) until it writes them, so what it adds to the
machine is its drawing alone (~125-160 MB at 10,000 faces: its GL context, llvmpipe's buffers, a
frame's arrays). A spawned worker would import numpy, numba and moderngl anew and be sent both
sequences' poses whole (69 MB each at 10,000 faces x 123 frames: the layer sides and offsets are
found from every frame). Once this process holds a GL context, forking it can deadlock in Mesa,
so the workers then come from a fork server (`parallel.process_context`) with the comparison
pickled to them, at that cost: that is why this process never draws a share of the frames itself.

A worker that fails sends its exception, which is raised here; a worker that dies (killed, out of
memory) is a RenderError naming the signal. Either way every worker is stopped and the caller's
writer is aborted, so nothing half-written is left (the video appears only when complete).
"""
from __future__ import annotations

import contextlib
import os
import signal
from multiprocessing.connection import wait
from typing import Iterator

import numpy as np

from origami_anim.errors import RenderError
from origami_anim.heap import release_free_memory
from origami_anim.parallel import default_workers, process_context  # noqa: F401  (default_workers: the render's default)

CHUNK = 4
"""Frames per chunk: small enough that both workers start at once on a short video, large enough
that a chunk's messages cost little beside its rendering."""

AHEAD = 2
"""Chunks per worker that may be rendered ahead of the frame being encoded."""


def render_frame_range(comparison, frames: np.ndarray) -> np.ndarray:
    """Frames `frames` (indices into the comparison's sequences) as (n, h, w, 3) uint8, rendered in
    this process (its own GL context, made on first use)."""
    width, height = comparison.size
    out = np.empty((len(frames), height, width, 3), dtype=np.uint8)
    for k, i in enumerate(frames):
        out[k] = comparison.frame(int(i))
    return out


@contextlib.contextmanager
def frames_in_order(comparison, picks: np.ndarray, workers: int):
    """An iterator over the comparison's frames `picks`, in order: rendered here when `workers` is
    1 (or the video is a single chunk), else by that many processes, started on entry (so start
    them before opening anything a forked child must not hold, such as the encoder's pipe) and
    stopped on exit."""
    chunks = [picks[a:a + CHUNK] for a in range(0, len(picks), CHUNK)]
    workers = min(workers, len(chunks))
    if _drawn_size(comparison) >= RELEASE_FROM:
        release_free_memory()  # the sides' pass over every frame left its pages: not carried into drawing, or into workers
    if workers <= 1:
        yield (comparison.frame(int(i)) for i in picks)
        return
    pool = _Pool(comparison, workers)
    try:
        yield pool.frames(chunks)
    finally:
        pool.stop()


RELEASE_FROM = 1_000_000
"""Comparisons of this many corners x frames (a sequence) give the heap's free pages back before drawing."""


def _drawn_size(comparison) -> int:
    prepared = getattr(getattr(comparison, "painter", None), "prepared", None) or []
    return max((s.n_frames * s.pattern.n_corners for s in prepared), default=0)


class _Pool:
    """Forked worker processes, each with one pipe for chunks out and frames back."""

    def __init__(self, comparison, n: int):
        context = process_context(["origami_anim.render.comparison"])  # the comparison is pickled to a fork server
        self.size = comparison.size
        self.workers = []
        for _ in range(n):
            here, there = context.Pipe()
            process = context.Process(target=_serve, args=(comparison, there), daemon=True)
            process.start()
            there.close()
            self.workers.append((process, here))

    def frames(self, chunks: list[np.ndarray]) -> Iterator[np.ndarray]:
        width, height = self.size
        n = len(self.workers)
        starts = np.concatenate([[0], np.cumsum([len(c) for c in chunks])]).astype(int)
        last_frames = set((starts[1:] - 1).tolist())  # positions that end a chunk
        pipes = {pipe: k for k, (_, pipe) in enumerate(self.workers)}
        held = [0] * n  # chunks each worker has been given and not finished
        waiting: dict[int, bytes] = {}  # position -> a frame received before its turn
        next_chunk, position = 0, 0

        def top_up() -> None:
            nonlocal next_chunk
            limit = int(np.searchsorted(starts, position, side="right")) - 1 + AHEAD * n  # bounds the frames waiting
            for k, (_, pipe) in enumerate(self.workers):
                while held[k] < AHEAD and next_chunk < min(len(chunks), limit):
                    pipe.send((int(starts[next_chunk]), chunks[next_chunk]))
                    held[k] += 1
                    next_chunk += 1

        top_up()
        while position < starts[-1]:
            if position in waiting:
                frame = np.frombuffer(waiting.pop(position), dtype=np.uint8).reshape(height, width, 3)
                position += 1
                top_up()
                yield frame
                continue
            for pipe in wait(list(pipes)):
                k = pipes[pipe]
                at, data = self._receive(k)
                waiting[at] = data
                if at in last_frames:
                    held[k] -= 1
            top_up()

    def _receive(self, k: int) -> tuple[int, bytes]:
        process, pipe = self.workers[k]
        try:
            kind, value = pipe.recv()
            if kind == "frame":
                return value, pipe.recv_bytes()
        except (EOFError, OSError):
            process.join(timeout=5)
            raise RenderError(_death(process)) from None
        raise value  # the worker's own exception, as it raised it

    def stop(self) -> None:
        for process, pipe in self.workers:
            if process.is_alive():
                process.kill()
        for process, pipe in self.workers:
            process.join()
            pipe.close()


def _death(process) -> str:
    code = process.exitcode
    how = (f"was killed by {signal.Signals(-code).name}" if code is not None and code < 0 and -code in signal.valid_signals()
           else f"exited with status {code}" if code is not None else "stopped answering")
    return f"a render worker (pid {process.pid}) {how} before sending its frames; nothing was written"


def _serve(comparison, pipe) -> None:
    """A worker: render each chunk it is sent, frame by frame; exceptions go back to the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    # One core's worth of drawing per worker: llvmpipe rasterises in the drawing thread instead of
    # threads of its own (the same pixels; ~17 MB less per worker at 10,000 faces).
    os.environ.setdefault("LP_NUM_THREADS", "0")
    try:
        while True:
            start, frames = pipe.recv()
            for k, i in enumerate(frames):
                frame = comparison.frame(int(i))
                pipe.send(("frame", start + k))
                pipe.send_bytes(memoryview(np.ascontiguousarray(frame)).cast("B"))
    except EOFError:  # the parent closed the pipe: done
        pass
    except BaseException as exc:  # noqa: BLE001  (handed to the parent, which raises it)
        with contextlib.suppress(Exception):
            try:
                pipe.send(("error", exc))
            except Exception:  # an exception that does not pickle: its words, as a RenderError
                pipe.send(("error", RenderError(f"a render worker failed: {type(exc).__name__}: {exc}")))
    finally:
        with contextlib.suppress(Exception):
            comparison.painter.close()
