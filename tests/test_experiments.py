"""The paper's convergence experiment: patterns A and B, the start, theta, and a short run of it."""
import re
from pathlib import Path

import numpy as np
import pytest

from origami_anim.research.experiments import (RUNS, VERDICTS, _verdict, convergence, convergence_setup, half_angle,
                                              run_convergence_experiment)
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.kinematics import forward


@pytest.mark.parametrize("name", ["A", "B"])
def test_starts_are_folded_90_with_the_hinge_open(name):
    setup = convergence_setup(name, "open")
    p = setup.pattern
    corners = setup.start.corners(p)
    assert np.isclose(half_angle(setup, corners)[0], 90.0, atol=1e-9)
    assert np.isclose(gap_stats(p, corners)[0][0], 0.1326, atol=1e-3)
    turned = convergence_setup(name, "turned")
    assert np.isclose(half_angle(turned, turned.start.corners(p))[0], 80.0, atol=1e-9)
    on_crease = np.isclose(p.vertices[p.creases, 0], 0.5).all(axis=1)
    folded = forward(p, np.where(on_crease, np.pi / 2, 0.0)[None])
    assert gap_stats(p, folded.corners(p))[0][0] < 1e-15  # undisplaced, it closes exactly


@pytest.mark.parametrize("name", ["A", "B"])
def test_spring_hinge_converges_to_90_with_the_hinge_closing(name):
    r = convergence(name, "spring-hinge", "explicit", steps=300)
    assert np.abs(r["theta"] - 90.0).max() < 0.5
    assert r["gap"][-1] < 0.5 * r["gap"][0]
    assert r["max_flatness"] < 1e-12
    assert r["ms"][-1] > 0 and len(r["theta"]) == 301 and r["time"][-1] == pytest.approx(3.0)


@pytest.mark.parametrize("name", ["A", "B"])
def test_projection_closes_the_hinge_at_90(name):
    r = convergence(name, "spring-hinge", "projection", steps=100)
    assert abs(r["final_theta"] - 90.0) < 1e-6 and r["final_gap"] < 1e-8
    assert r["steps_to_converge"] is not None and r["steps_to_converge"] < 30


def test_mesh_faces_twist_while_rigid_faces_stay_flat():
    mesh = convergence("A", "spring-mesh", "explicit", steps=300)
    hinge = convergence("A", "spring-hinge", "explicit", steps=300)
    assert mesh["max_flatness"] > 1e-2 > 1e-12 > hinge["max_flatness"]
    assert mesh["gap"][-1] < hinge["gap"][-1]  # light corners close the hinge in fewer steps


def test_no_model_restores_a_turned_hinge():
    """The crease is a free hinge: started at 80 degrees, no model returns to 90."""
    for _, model, solver, extra in RUNS:
        r = convergence("A", model, solver, steps=100, perturbation="turned", **extra)
        assert abs(r["final_theta"] - 90.0) > 1.0


def test_the_experiment_writes_both_figures_and_checks_the_findings(tmp_path):
    summary, table = run_convergence_experiment(tmp_path, steps=100)
    assert (tmp_path / "convergence_A.png").stat().st_size > 10_000
    assert (tmp_path / "convergence_B.png").stat().st_size > 10_000
    assert len(summary["runs"]) == 2 * 2 * len(RUNS)
    assert len(summary["findings"]) == 6 and all(isinstance(f["holds"], bool) for f in summary["findings"])
    assert "final theta" in table and "findings:" in table


def test_a_claim_of_parts_holds_half_holds_or_does_not():
    assert _verdict(True, True)["verdict"] == "holds" and _verdict(True, True)["holds"]
    assert _verdict(True, False)["verdict"] == "half holds" and not _verdict(True, False)["holds"]
    assert _verdict(False, False)["verdict"] == "does not hold"
    assert _verdict(False, True, causal=True)["verdict"] == "does not hold as stated"
    assert _verdict(True, False, causal=True)["verdict"] == "half holds"
    assert {_verdict(*p, causal=c)["verdict"] for p in ((1, 1), (1, 0), (0, 1), (0, 0)) for c in (0, 1)} == set(VERDICTS)


README = Path(__file__).resolve().parent.parent / "README.md"


def test_the_readme_states_the_verdicts_the_experiment_reaches(tmp_path):
    """The README's three findings say, word for word, what `experiment convergence` prints."""
    section = README.read_text().split("## The paper's convergence experiment", 1)[1].split("\n## ", 1)[0]
    stated = re.findall(r"^\d\. \*[^*]+\*:\s+\*\*([^*]+)\*\*", section, flags=re.M)
    summary, table = run_convergence_experiment(tmp_path, plots=False)
    reached = [f["verdict"] for f in summary["findings"]]
    assert len(stated) == 3 and reached == stated + stated  # patterns A and B, in that order
    for verdict in stated:
        assert f": {verdict} (" in table
