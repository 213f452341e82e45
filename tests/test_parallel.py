"""Chunks of frames and scenes on workers: the same results in one process, in a pool of
processes and on a Dask cluster; a task lost with its worker is run again."""
import json
import os
from dataclasses import replace
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

import origami_anim as oa
from origami_anim import bench as benchmark, parallel
from origami_anim.cli import main
from origami_anim.correction import correct
from origami_anim.interpolation import interpolate, schedule
from origami_anim.metrics.measure import measure
from origami_anim.model import generators as gen
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.pipeline import ChunkedRun, deforms, frame_chunks, run, run_chunk
from origami_anim.report import report_dict

from conftest import KEYFRAMES

METRIC_FIELDS = ("gap_max", "gap_rms", "crossing_pairs", "penetration_depth", "fold_angles", "creases_folded_through",
                 "face_flatness", "edge_length_error")


def _short(scene, inbetweens=8):
    return replace(scene, animation=replace(scene.animation, inbetweens=inbetweens),
                   keyframes=tuple(replace(k, inbetweens=None) for k in scene.keyframes))


def _scenes():
    petal = _short(oa.load_scene(KEYFRAMES / "petal_fold.yaml"))  # carried, kinematic, holds
    miura = gen.miura_scene(5, 4, inbetweens=12)  # projection
    return {"petal carried": petal, "petal at once": petal.with_correction(carry=False),
            "miura carried": miura, "miura at once": miura.with_correction(carry=False),
            "paper explicit": _short(oa.load_scene(KEYFRAMES / "petal_fold_paper.yaml")),
            "pinned": oa.load_scene(KEYFRAMES / "valley_pinned.yaml")}


def _whole_array_run(scene):
    """The run without chunks: every frame corrected and measured in one call."""
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    result = correct(scene.pattern, raw, schedule(scene, keys), scene.correction)
    corners = result.poses.corners(scene.pattern)
    return corners, measure(scene.pattern, corners, keys[0].angles, deforming=deforms(scene.correction))


def _same_run(a, b) -> None:
    assert np.array_equal(a.corrected_corners(), b.corrected_corners())
    assert np.array_equal(a.correction.iterations, b.correction.iterations)
    for sequence in ("raw_metrics", "corrected_metrics"):
        for name in METRIC_FIELDS:
            assert np.array_equal(getattr(getattr(a, sequence), name), getattr(getattr(b, sequence), name)), (sequence, name)
    da, db = report_dict(a), report_dict(b)
    da.pop("timing"), db.pop("timing")
    assert json.dumps(da) == json.dumps(db)


# ------------------------------------------------------------------ chunks
@pytest.mark.parametrize("name", list(_scenes()))
def test_chunked_run_is_bit_for_bit_the_whole_array_run(name):
    scene = _scenes()[name]
    chunked = run(scene)
    assert len(ChunkedRun(scene, resolve_keyframes(scene), interpolate(scene, resolve_keyframes(scene)), True).chunks) > 1
    corners, metrics = _whole_array_run(scene)
    assert np.array_equal(chunked.corrected_corners(), corners)
    for field in METRIC_FIELDS:
        assert np.array_equal(getattr(chunked.corrected_metrics, field), getattr(metrics, field)), field


def test_carried_chunks_start_on_keys_and_cover_every_frame():
    weights = np.array([0, 0.9, 0.8, 0, 0, 0.5, 0.4, 0.3, 0, 0.7])  # keys (and a held copy) at 0, 3, 4, 8
    chunks = frame_chunks(len(weights), weights, carry=True, n_corners=4)
    assert chunks[0].start == 0 and chunks[-1].stop == len(weights)
    assert all(a.stop == b.start for a, b in zip(chunks, chunks[1:]))
    assert all(weights[c.start] == 0 for c in chunks)
    assert len(chunks) > 1
    at_once = frame_chunks(len(weights), weights, carry=False, n_corners=4)
    assert [c.stop - c.start for c in at_once] == [2, 2, 2, 2, 2]
    assert frame_chunks(len(weights), weights, carry=True, n_corners=4, splittable=False) == [slice(0, 10)]


def test_a_scene_with_contact_is_one_chunk():
    scene = oa.load_scene(KEYFRAMES / "petal_fold_contact.yaml")
    keys = resolve_keyframes(scene)
    assert ChunkedRun(scene, keys, interpolate(scene, keys), True).chunks == [slice(0, scene.n_frames)]


def test_a_run_keeps_poses_not_corners():
    result = run(gen.miura_scene(4, 3, inbetweens=6))
    assert result.correction.kept_corners is None
    assert result.corrected_corners().shape == (result.n_frames, result.scene.pattern.n_corners, 3)


# ------------------------------------------------------------------ processes
def test_two_processes_give_the_single_process_run(tmp_path):
    for name in ("petal carried", "miura at once"):
        scene = _scenes()[name]
        _same_run(run(scene), run(scene, executor=parallel.Processes(2)))


def test_report_with_two_workers_writes_the_single_process_report(tmp_path, capsys):
    from origami_anim.io.scene_writer import save_scene

    scene = save_scene(_scenes()["petal carried"], tmp_path / "petal_fold.yaml")
    for workers in ("1", "2"):
        assert main(["report", str(scene), "-o", str(tmp_path / workers), "--workers", workers]) == 0
    one, two = (json.loads((tmp_path / w / "petal_fold.json").read_text()) for w in ("1", "2"))
    one.pop("timing"), two.pop("timing")
    assert one == two
    assert (tmp_path / "1" / "petal_fold.csv").read_text() == (tmp_path / "2" / "petal_fold.csv").read_text()


def _die_once(task, marker_dir):
    """Square `task`; the first time task 1 runs, its worker process is killed (SIGKILL) under it."""
    marker = Path(marker_dir) / f"task{task}"
    if task == 1 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return task * task


def test_a_task_lost_with_its_worker_process_is_run_again(tmp_path):
    pool = parallel.Processes(2)
    assert pool.map(_die_once, list(range(6)), str(tmp_path)) == [t * t for t in range(6)]
    assert pool.reruns >= 1
    assert (tmp_path / "task1").exists()


def test_workers_that_keep_dying_stop_the_run_clearly():
    # Task 1 always dies; a task still running or pending on the broken pool when it does is lost
    # with it (tasks 0 and 2 may not have finished yet, loaded machine or not), so 1 to 3 of the 3
    # are lost in the last round.
    with pytest.raises(parallel.WorkerLost, match=r"[123] of 3 tasks were lost with their worker process 3 times"):
        parallel.Processes(2).map(_always_die_for_one, [0, 1, 2])


def _always_die_for_one(task, shared):
    if task == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return task


def test_a_killed_chunk_of_a_real_run_is_recomputed(tmp_path):
    scene = gen.miura_scene(5, 4, inbetweens=12).with_correction(carry=False)
    keys = resolve_keyframes(scene)
    chunked = ChunkedRun(scene, keys, interpolate(scene, keys), True)
    jobs = chunked.jobs()
    pool = parallel.Processes(2)
    results = pool.map(_chunk_dying_once, jobs, (chunked.shared, str(tmp_path)))
    assert pool.reruns >= 1
    expected = [run_chunk(job, chunked.shared) for job in jobs]
    for got, want in zip(results, expected):
        assert np.array_equal(got.poses.rot, want.poses.rot) and np.array_equal(got.poses.pos, want.poses.pos)
        assert np.array_equal(got.corrected_metrics.gap_max, want.corrected_metrics.gap_max)


def _chunk_dying_once(job, shared):
    chunked_shared, marker_dir = shared
    marker = Path(marker_dir) / "killed"
    if job.frames.start > 0 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return run_chunk(job, chunked_shared)


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_workers_must_be_one_or_more(workers, tmp_path, capsys):
    assert main(["report", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path), "--workers", workers]) == 2
    assert "--workers: must be a whole number of processes, 1 or more" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_scheduler_without_distributed_says_what_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    assert main(["report", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "needs dask.distributed" in err and "pip install" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_bench_with_two_workers_measures_what_one_process_measures(tmp_path):
    scene = gen.miura_scene(3, 2, rhos=(0.3, 2.0), inbetweens=4)
    options = dict(iterations=(0, 5), repeats=1, solvers=["spring-hinge/projection", "spring-hinge/kinematic"], peers=False)
    one = benchmark.bench(scene, **options)
    two = benchmark.bench(scene, executor=parallel.Processes(2), **options)
    accuracy = ("model", "solver", "iterations", "gap_max", "gap_mean", "gap_rms", "penetrating_pairs", "status")
    assert [{k: r[k] for k in accuracy} for r in one] == [{k: r[k] for k in accuracy} for r in two]
    assert all(r["ms_per_frame"] > 0 for r in two if r["status"] == "ok")


# ------------------------------------------------------------------ batch
BAD_SCENE = "origami-anim: 1\nname: bad\nanimation: {fps: 0}\nkeyframes: []\n"


@pytest.mark.parametrize("workers", ["1", "2"])
def test_batch_reports_every_scene_and_names_the_bad_one(workers, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD_SCENE)
    out = tmp_path / "out"
    files = [str(KEYFRAMES / "valley_90.yaml"), str(bad), str(KEYFRAMES / "convergence_a.yaml")]
    assert main(["batch", *files, "-o", str(out), "--workers", workers]) == 2
    captured = capsys.readouterr()
    table = captured.out.splitlines()
    assert table[0].split()[:3] == ["scene", "faces", "frames"]
    assert any("valley_90.yaml" in line and line.rstrip().endswith("ok") for line in table)
    assert any("bad.yaml" in line and "bad input (exit 2)" in line for line in table)
    assert "3 scenes, 2 ok, 1 not" in table[-1]
    assert f"{bad}:3:18: animation.fps: input should be greater than or equal to 1" in captured.err
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{s}{e}" for s in ("valley_90", "convergence_a")
                                                           for e in (".csv", ".json", "_report.png"))
    single = tmp_path / "single"
    assert main(["report", files[0], "-o", str(single), "--workers", "1"]) == 0
    batch_report, own_report = (json.loads((d / "valley_90.json").read_text()) for d in (out, single))
    batch_report.pop("timing"), own_report.pop("timing")
    assert batch_report == own_report


def test_batch_of_good_scenes_exits_0_with_json_rows(tmp_path, capsys):
    assert main(["batch", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path), "--workers", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["status"] == "ok" and rows[0]["faces"] == 2 and rows[0]["corrected_gap"] < 1e-9


def test_batch_refuses_two_scenes_that_would_write_the_same_files(tmp_path, capsys):
    other = tmp_path / "valley_90.yaml"
    other.write_text((KEYFRAMES / "valley_90.yaml").read_text())
    assert main(["batch", str(KEYFRAMES / "valley_90.yaml"), str(other), "-o", str(tmp_path / "out")]) == 2
    assert "would write the same outputs" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ Dask
@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install distributed)")
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the cluster's workers cannot import this test file
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as local:
        yield local.scheduler_address


@pytest.mark.slow
def test_a_dask_cluster_gives_the_single_process_run(cluster):
    where = parallel.Cluster(cluster)
    try:
        assert where.workers == 2
        for name in ("petal carried", "miura at once"):
            scene = _scenes()[name]
            _same_run(run(scene), run(scene, executor=where))
    finally:
        where.close()


@pytest.mark.slow
def test_report_on_a_dask_cluster_writes_the_single_process_report(cluster, tmp_path):
    for name, option in (("local", ["--workers", "1"]), ("cluster", ["--scheduler", cluster])):
        assert main(["report", str(KEYFRAMES / "petal_fold.yaml"), "-o", str(tmp_path / name), *option]) == 0
    local, remote = (json.loads((tmp_path / n / "petal_fold.json").read_text()) for n in ("local", "cluster"))
    local.pop("timing"), remote.pop("timing")
    assert local == remote


@pytest.mark.slow
def test_a_chunk_whose_dask_worker_is_killed_is_recomputed(cluster, tmp_path):
    scene = gen.miura_scene(5, 4, inbetweens=12).with_correction(carry=False)
    keys = resolve_keyframes(scene)
    chunked = ChunkedRun(scene, keys, interpolate(scene, keys), True)
    where = parallel.Cluster(cluster)
    try:
        results = where.map(_chunk_dying_once, chunked.jobs(), (chunked.shared, str(tmp_path)))
    finally:
        where.close()
    assert (tmp_path / "killed").exists()  # a worker died under a chunk ...
    for got, job in zip(results, chunked.jobs()):  # ... and every chunk came back, as computed here
        want = run_chunk(job, chunked.shared)
        assert np.array_equal(got.poses.rot, want.poses.rot)
        assert np.array_equal(got.corrected_metrics.crease_angles, want.corrected_metrics.crease_angles)


@pytest.mark.parametrize("name", ["petal carried", "miura at once"])
def test_measuring_a_few_frames_at_a_time_changes_nothing(name, monkeypatch):
    from origami_anim import pipeline

    scene = _scenes()[name]
    whole = run(scene)
    monkeypatch.setattr(pipeline, "CHUNK_BYTES", 3 * pipeline.WORKING_COPIES * 24 * scene.pattern.n_corners)
    assert pipeline.frames_in_memory(scene.pattern.n_corners) == 3
    _same_run(whole, run(scene))


@pytest.mark.slow
def test_batch_renders_scenes_on_two_workers_after_this_process_has_drawn(tmp_path):
    """Each scene renders in its own pool worker. A process that has drawn holds a GL context, and a
    forked copy of it deadlocked inside Mesa when it drew (seen under pytest-xdist, whose worker had
    rendered before): its pool's workers must be fresh interpreters. Run in a child with a timeout,
    so a deadlock fails the test instead of hanging it."""
    import subprocess

    files = [str(KEYFRAMES / "valley_90.yaml"), str(KEYFRAMES / "valley_pinned.yaml")]
    script = (
        "import sys\n"
        "from origami_anim.cli import main\n"
        f"assert main(['render', {files[0]!r}, '-o', {str(tmp_path / 'first.mp4')!r}, '-q', 'l', '--workers', '1']) == 0\n"
        f"sys.exit(main(['batch', *{files!r}, '-o', {str(tmp_path / 'out')!r}, '--workers', '2', '--render', '-q', 'l']))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    for stem in ("valley_90", "valley_pinned"):
        assert (tmp_path / "out" / f"{stem}.mp4").stat().st_size > 0


def test_a_batch_on_processes_imports_what_its_scenes_share_before_forking_them(monkeypatch, tmp_path):
    """The modules every scene's task imports are imported once in the batch's process, before its
    workers are forked (they share them); a batch in this process alone has nothing to share."""
    from origami_anim import batch
    from origami_anim.parallel import Processes, Serial
    from origami_anim.render import gl

    contexts = dict(gl._CONTEXTS)
    batch.preload(render=True)
    assert all(name in sys.modules for name in batch.SHARED_MODULES + batch.RENDER_MODULES)
    assert gl._CONTEXTS == contexts  # imported, not drawn: a forked worker makes its own context
    asked = []
    monkeypatch.setattr(batch, "preload", asked.append)
    files = [KEYFRAMES / "valley_90.yaml", KEYFRAMES / "convergence_a.yaml"]
    for executor, expected in ((Serial(), []), (Processes(2), [False])):
        asked.clear()
        rows = batch.run_batch(files, tmp_path / type(executor).__name__, executor=executor)
        assert [row["status"] for row in rows] == ["ok", "ok"] and asked == expected
