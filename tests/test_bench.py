"""The accuracy/time bench on a tiny scene: one row per solver and setting, outputs written."""
import csv
import dataclasses
import json
import sys
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from origami_anim import bench, correction
from origami_anim.model import generators as gen
from origami_anim.solvers import catalog

ITERATIONS = (0, 1, 5, 20)


@pytest.fixture(scope="module")
def tiny_scene():
    return gen.miura_scene(3, 2, rhos=(0.3, 2.0), inbetweens=4)


@pytest.fixture(scope="module")
def rows(tiny_scene):
    return bench.bench(tiny_scene, iterations=ITERATIONS, until=1e-2, until_cap=200, repeats=1)


def by_solver(rows, model, solver):
    return [r for r in rows if (r["model"], r["solver"]) == (model, solver)]


def test_every_registered_solver_has_its_rows(rows):
    for model, solver in correction.SOLVERS:
        mine = by_solver(rows, model, solver)
        assert [r["iterations"] for r in mine if r["mode"] == "fixed"] == list(ITERATIONS)
        assert [r["mode"] for r in mine].count("until") == 1


def test_rows_have_every_field(rows):
    for r in rows:
        assert set(bench.FIELDS) <= set(r)
        if r["status"] == "ok":
            assert r["gap_max"] >= r["gap_mean"] >= 0 and r["ms_per_frame"] >= 0 and r["frames"] == 6


def test_projection_gap_never_grows_with_iterations(rows):
    fixed = [r for r in by_solver(rows, "spring-hinge", "projection") if r["mode"] == "fixed"]
    gaps = [r["gap_max"] for r in fixed]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 0.2 * gaps[0]


def test_until_row_reports_iterations_run(rows):
    (until,) = [r for r in by_solver(rows, "spring-hinge", "projection") if r["mode"] == "until"]
    assert until["gap_max"] < 1e-2 and 0 < until["iterations_mean"] <= until["iterations"] < 200


def test_pareto_rows_are_not_dominated(rows):
    front = [r for r in rows if r["pareto"]]
    ok = [r for r in rows if r["status"] == "ok"]
    assert front
    for r in front:
        assert not any(o["ms_per_frame"] < r["ms_per_frame"] and o["gap_max"] < r["gap_max"] for o in ok)


def test_mujoco_peer_rows(rows):
    peer = by_solver(rows, "mujoco", "connect")
    try:
        import mujoco  # noqa: F401
    except ImportError:
        assert [r["status"] for r in peer] == ["skipped"]
        return
    assert [r["iterations"] for r in peer] == list(ITERATIONS)
    assert all(r["status"] == "ok" for r in peer)
    assert peer[-1]["gap_max"] < 0.5 * peer[0]["gap_max"]


def test_missing_mujoco_is_a_skipped_row(tiny_scene, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import now raises ImportError
    rows = bench.bench(tiny_scene, iterations=(0, 1), until=None, repeats=1, solvers=["spring-hinge/projection"])
    (peer,) = by_solver(rows, "mujoco", "connect")
    assert peer["status"] == "skipped" and "not installed" in peer["note"]


def test_refusing_unknown_and_diverging_solvers_are_rows(tiny_scene, monkeypatch):
    @dataclass(frozen=True)
    class BlowUp(catalog.HingeSemiImplicit):
        model: ClassVar[str] = "test"
        name: ClassVar[str] = "nan"

        def step(self, state, active=None):
            state.pos[:] = np.nan

    monkeypatch.setitem(correction.SOLVERS, ("test", "nan"), BlowUp)
    scene = tiny_scene.with_correction(solver="explicit", dt=0.5, stability="refuse")
    rows = bench.bench(scene, iterations=(0, 2), until=None, repeats=1, peers=False,
                       solvers=["spring-hinge/explicit", "no-such/solver", ("test", "nan")])
    status = {(r["model"], r["solver"], r["iterations"]): r["status"] for r in rows}
    assert status[("spring-hinge", "explicit", 2)] == "refused"
    assert status[("no-such", "solver", 0)] == "refused"
    assert status[("test", "nan", 2)] == "diverged"
    assert "refused" in bench.format_table(rows)


def test_carry_column(tiny_scene):
    rows = bench.bench(tiny_scene, iterations=(2,), until=None, repeats=1, solvers=["spring-hinge/projection"],
                       carry=(False, True), peers=False)
    assert [r["carry"] for r in rows if r["solver"] == "projection"] == [False, True]  # and its variant's rows
    assert "carry" in bench.format_table(rows).splitlines()[0]


def test_outputs_are_written(rows, tmp_path):
    paths = bench.write_outputs(rows, tmp_path / "out", "tiny")
    assert [p.name for p in paths] == ["tiny.csv", "tiny.json", "tiny.png"]
    assert json.loads(paths[1].read_text()) == json.loads(bench.rows_to_json(rows))
    with open(paths[0]) as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) and set(bench.FIELDS) == set(table[0])
    assert paths[2].stat().st_size > 10_000
    text = bench.format_table(rows)
    assert "spring-hinge/projection" in text and "until < 0.01" in text


def test_the_mujoco_peer_model_has_a_body_per_face_and_a_link_per_extra_copy():
    import xml.etree.ElementTree as ET

    from origami_anim import load_scene
    from origami_anim.research.mujoco_peer import mjcf

    pattern = load_scene("keyframes/petal_fold.yaml").pattern
    root = ET.fromstring(mjcf(pattern))
    assert len(root.findall("./worldbody/body")) == pattern.n_faces
    assert len(root.findall("./equality/connect")) == pattern.n_corners - pattern.n_vertices


def test_a_contact_scene_has_a_contact_share_column_in_the_table_csv_json_and_plot(tmp_path):
    from pathlib import Path

    from origami_anim.io.scene_file import load_scene

    root = Path(__file__).resolve().parent.parent
    scene = load_scene(root / "keyframes" / "petal_fold_contact.yaml")
    scene = dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=2))
    rows = bench.bench(scene, iterations=(0, 5), until=None, repeats=1, peers=False, carry=True,
                       solvers=["spring-hinge/projection", "spring-hinge/kinematic"])
    projection = [r for r in rows if r["solver"] == "projection"]
    kinematic = [r for r in rows if r["solver"] == "kinematic"]
    assert projection and kinematic and all(r["status"] == "ok" for r in projection + kinematic)
    # contact's own clock (its pushes and the closing of each frame) over the correction's; the
    # kinematic solver's barrier steps are its own iterations, with no clock apart
    assert all(0.0 < r["contact_share"] < 1.0 for r in projection)
    assert all(r.get("contact_share") is None for r in kinematic)
    assert all(r["gravity_share"] is None for r in rows)
    table = bench.format_table(rows)
    assert "contact %" in table.splitlines()[0] and "gravity %" not in table
    paths = bench.write_outputs(rows, tmp_path, "contact")
    header = paths[0].read_text().splitlines()[0].split(",")
    assert "contact_share" in header
    assert json.loads(paths[1].read_text())[0]["contact_share"] == projection[0]["contact_share"]
    assert paths[2].stat().st_size > 0


def test_a_scene_without_effects_has_no_effect_column(rows):
    assert all(r[f] is None for r in rows for f in bench.SHARE_FIELDS)
    assert "%" not in bench.format_table(rows).splitlines()[0]


def test_a_solvers_bench_variants_have_their_own_rows(rows):
    """projection's `bench_variants` (the coupled global steps) run beside its defaults, named by
    their settings, each at every iteration count and once `until`."""
    from origami_anim.solvers.catalog import HingeProjection

    plain = [r for r in by_solver(rows, "spring-hinge", "projection") if r["mode"] == "fixed"]
    assert len(HingeProjection.bench_variants) == 2
    for variant in HingeProjection.bench_variants:
        name = "projection {" + ", ".join(f"{k}: {v}" for k, v in variant.items()) + "}"
        mine = by_solver(rows, "spring-hinge", name)
        assert [r["iterations"] for r in mine if r["mode"] == "fixed"] == list(ITERATIONS)
        assert [r["mode"] for r in mine].count("until") == 1 and all(r["status"] == "ok" for r in mine)
        gaps = [r["gap_max"] for r in mine if r["mode"] == "fixed"]
        assert all(b <= a * (1 + 1e-12) for a, b in zip(gaps, gaps[1:])) and gaps[-1] < 0.2 * gaps[0]
        assert gaps != [r["gap_max"] for r in plain]  # the variant's settings reached the solver
        assert name in bench.format_table(rows)
