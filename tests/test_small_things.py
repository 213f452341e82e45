"""Small things a user hit: the bench's warm-up, unresolved timings and its notes; `--model none`."""
import numpy as np

from conftest import KEYFRAMES, valley_scene
from origami_anim import bench
from origami_anim.cli import main


def test_every_solver_runs_untimed_before_the_timed_repeats(monkeypatch):
    calls = []
    real = bench.correct

    def recording(pattern, raw, timing, settings):
        result = real(pattern, raw, timing, settings)
        calls.append((settings.solver, raw.n_frames, result.seconds))
        return result

    monkeypatch.setattr(bench, "correct", recording)
    scene = valley_scene(90.0, inbetweens=6)
    rows = bench.bench(scene, iterations=(0, 3), repeats=1, solvers=["spring-hinge/projection", "spring-hinge/kinematic"],
                       peers=False)
    solvers = {"projection", "kinematic"}
    warm = [c for c in calls if c[1] == 2]
    timed = [c for c in calls if c[1] == scene.n_frames]
    assert {c[0] for c in warm} == solvers and calls.index(warm[-1]) < calls.index(timed[0])
    from origami_anim.solvers.catalog import HingeProjection

    settings = 2 + len(HingeProjection.bench_variants)  # projection, its variants, kinematic
    assert len(timed) == len(rows) == settings * 3  # two counts and one `until` per setting, each timed once


def test_a_time_the_clock_or_the_repeats_cannot_resolve_is_marked():
    assert bench._timing([1.0, 1.1, 0.9], 10, frames=100)["resolved"]
    assert not bench._timing([1.0, 3.0, 0.9], 10, frames=100)["resolved"]  # repeats disagree
    tick_ms = 1000 * __import__("time").get_clock_info("perf_counter").resolution
    assert not bench._timing([tick_ms] * 3, 10, frames=1)["resolved"]  # a run of one clock tick
    row = dict.fromkeys(bench.FIELDS) | {"model": "m", "solver": "s", "mode": "fixed", "carry": False, "iterations": 1,
                                         "status": "ok", "pareto": True, "ms_per_frame": 0.001, "resolved": False,
                                         "penetrating_pairs": 0}
    table = bench.format_table([row])
    assert "0.0010~" in table and "*: on the Pareto front" in table and "~: not resolved" in table
    assert "until < G: N max, M mean:" in table


def test_model_none_names_no_solver(tmp_path, capsys):
    assert main(["report", str(KEYFRAMES / "valley_90.yaml"), "--model", "none", "-o", str(tmp_path)]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "no correction" in head and "projection" not in head and "none/" not in head
