"""The README's performance section and benchmarks/README.md's targets table are what
benchmarks/summary.py writes from the committed records (benchmarks/results/*.json), and a
malformed record is refused, located, with nothing written."""
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import record  # noqa: E402  (benchmarks/record.py)
import summary  # noqa: E402  (benchmarks/summary.py)


def a_target(**changes) -> dict:
    target = {"key": "12.5", "what": "measuring at 10,000 faces", "figure": 12.0, "unit": "ms per frame (CPU)",
              "goal": "<= the correction's", "met": False, "baseline": "the correction", "baseline_figure": 10.0,
              "ratio": 1.2}
    return {**target, **changes}


def a_record(**changes) -> dict:
    data = {"benchmark": "measure", "command": "PYTHONPATH=$PWD .venv/bin/python benchmarks/measure.py --repeats 3",
            "date": "2026-12-15 12:00 UTC", "revision": "abc1234", "load_average": [1.0, 2.0, 3.0],
            "machine": "2 cores", "targets": [a_target()]}
    return {**data, **changes}


@pytest.fixture
def tree(tmp_path):
    """A results folder and copies of both READMEs, as summary.main's options take them."""
    results = tmp_path / "results"
    results.mkdir()
    readme, bench = tmp_path / "README.md", tmp_path / "BENCH.md"
    readme.write_text(summary.README.read_text())
    bench.write_text(summary.BENCH_README.read_text())
    return results, readme, bench


def run(tree, *extra) -> int:
    results, readme, bench = tree
    return summary.main(["--results", str(results), "--readme", str(readme), "--bench-readme", str(bench), *extra])


def test_the_readmes_hold_what_the_committed_records_give():
    texts = summary.outputs()
    for path, text in texts.items():
        assert path.read_text() == text, f"{path.name} differs from benchmarks/results/*.json: run `make perf-summary`"
    assert summary.main(["--check"]) == 0


def test_every_committed_record_is_known_and_its_ratio_is_figure_over_baseline():
    records = summary.load_records()
    assert records, "no record in benchmarks/results"
    for key, (target, rec) in records.items():
        assert summary.GOALS[key].benchmark == rec.benchmark
        assert rec.command.startswith("PYTHONPATH=$PWD .venv/bin/python benchmarks/")
        if target.baseline_figure:
            assert target.ratio == pytest.approx(target.figure / target.baseline_figure)


def test_a_record_shows_its_figure_verdict_ratio_and_command_and_a_missing_one_says_not_measured(tree):
    results, readme, bench = tree
    (results / "measure.json").write_text(json.dumps(a_record()))
    assert run(tree) == 0
    table = bench.read_text().split(summary.BEGIN, 1)[1].split(summary.END, 1)[0]
    row = next(line for line in table.splitlines() if line.startswith("| 12.5 "))
    assert "12 ms per frame (CPU)" in row and "[NOT met]" in row and "| 1.2 (the correction: 10) |" in row
    assert "`PYTHONPATH=$PWD .venv/bin/python benchmarks/measure.py --repeats 3`" in row
    assert "2026-12-15 12:00 UTC, abc1234, load 1.0" in row
    row = next(line for line in table.splitlines() if line.startswith("| 12.3 "))
    assert "not measured yet" in row and "benchmarks/exact.py" in row
    section = readme.read_text().split(summary.BEGIN, 1)[1].split(summary.END, 1)[0]
    assert "**12.3 Exact (newton) at 10,000 faces: not measured yet.**" in section
    assert "**12.5 Measuring against correcting, 10,000 faces: 12 ms per frame (CPU) [NOT met]**" in section
    assert all(len(line) <= summary.WIDTH or line.count("`") >= 2 for line in section.splitlines())


def test_check_catches_a_hand_edit(tree, capsys):
    results, readme, bench = tree
    (results / "measure.json").write_text(json.dumps(a_record()))
    assert run(tree) == 0
    assert run(tree, "--check") == 0
    bench.write_text(bench.read_text().replace("[NOT met]", "[met]"))
    assert run(tree, "--check") == 1
    assert "differs from benchmarks/results/*.json" in capsys.readouterr().err


@pytest.mark.parametrize("text, field, message", [
    (json.dumps(a_record(targets=[a_target(figure="fast")]), indent=2), "targets.0.figure", "valid number"),
    (json.dumps(a_record(targets=[a_target(figure=20.0)]), indent=2), "targets.0", "ratio 1.2 is not figure / baseline_figure"),
    (json.dumps(a_record(targets=[a_target(key="12.9")]), indent=2), "targets.0.key", "unknown target '12.9'"),
    (json.dumps(a_record(targets=[a_target(key="12.3")]), indent=2), "targets.0.key", "measured by exact.py"),
    (json.dumps(a_record(date="today"), indent=2), "date", "should match pattern"),
    (json.dumps({k: v for k, v in a_record().items() if k != "command"}, indent=2), "command", "Field required"),
    ('{"benchmark": "measure",\n  "command": }', "", "not valid JSON"),
])
def test_a_malformed_record_is_located_exit_2_and_nothing_is_written(tree, capsys, text, field, message):
    results, readme, bench = tree
    before = readme.read_text(), bench.read_text()
    readme.write_text(before[0].replace("## Scale", "## Scale (stale)"))  # would be rewritten by a good run
    (results / "measure.json").write_text(text)
    assert run(tree) == 2
    err = capsys.readouterr().err.strip()
    first = err.splitlines()[0]
    located = re.match(r"^(.*measure\.json):(\d+):(\d+): (.*)$", first)
    assert located, first
    assert located.group(4).startswith(f"{field}: " if field else "not valid JSON")
    assert message in first
    assert "Traceback" not in err
    assert readme.read_text() == before[0].replace("## Scale", "## Scale (stale)") and bench.read_text() == before[1]


def test_a_missing_field_points_at_the_object_that_should_hold_it(tree, capsys):
    results, _, _ = tree
    target = {k: v for k, v in a_target().items() if k != "unit"}
    (results / "measure.json").write_text(json.dumps(a_record(targets=[target]), indent=2))
    assert run(tree) == 2
    line = capsys.readouterr().err.strip().splitlines()[0]
    assert re.search(r"measure\.json:13:5: targets\.0\.unit: Field required", line), line


def test_a_record_written_by_a_benchmark_reads_back(tmp_path):
    target = record.Target(key="12.4", what="carried Petal fold", figure=0.037, unit="ms per frame (CPU)", goal="<= 0.05 ms",
                           met=True, baseline="the Python frame loop", baseline_figure=0.37,
                           cases=[record.Case(what="one", figure=0.037, met=True, baseline_figure=0.37)])
    argv = [str(ROOT / "benchmarks" / "projection.py"), "--repeats", "3", "--record", str(tmp_path / "x.json")]

    class Args:
        record, no_record = tmp_path / "projection.json", False

    path = record.write("projection", [target], Args, argv=argv)
    back = summary.load_record(path)
    assert back.command == "PYTHONPATH=$PWD .venv/bin/python benchmarks/projection.py --repeats 3"
    assert back.targets[0].ratio == pytest.approx(0.1)
    assert re.fullmatch(r"[0-9a-f]{7,}(\+changes)?", back.revision)
    Args.no_record = True
    assert record.write("projection", [target], Args, argv=argv) is None
