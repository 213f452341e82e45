"""The README's performance section and benchmarks/README.md's targets table, written from benchmarks/results/*.json.

    .venv/bin/python benchmarks/summary.py           # rewrite both between their marker comments (make perf-summary)
    .venv/bin/python benchmarks/summary.py --check   # exit 1, with a diff, where either differs from the records

Each target benchmark records its run (benchmarks/record.py); this script only reads those
records: one row a target of TARGETS, in their order, with the figure, the goal, [met] / [NOT met],
the ratio to the baseline measured in the same run, the command that measures it and when and at
which revision it ran. A target without a record says "not measured yet" and the command to run.
A malformed record is reported as `path:line:column: field: message` (exit 2) and nothing is written.
"""
from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import RESULTS, ROOT, Record, Target  # noqa: E402

from origami_anim.errors import Problem  # noqa: E402
from origami_anim.io.fold_format import JsonLocator  # noqa: E402

BEGIN = "<!-- begin: written by benchmarks/summary.py from benchmarks/results/*.json (make perf-summary); edit those, not this -->"
END = "<!-- end: written by benchmarks/summary.py -->"
WIDTH = 100
README = ROOT / "README.md"
BENCH_README = ROOT / "benchmarks" / "README.md"


@dataclass(frozen=True)
class Goal:
    key: str
    title: str
    benchmark: str
    run: str  # the command to measure it, for a target not measured yet

    def command(self) -> str:
        return f"PYTHONPATH=$PWD .venv/bin/python benchmarks/{self.benchmark}.py {self.run}".strip()


TARGETS = (
    Goal("12.1", "Projection, 10,000 faces, 10 iterations", "projection", "--repeats 3"),
    Goal("12.1.growth", "Projection's growth with faces", "projection", "--repeats 3"),
    Goal("12.2", "Gap left after 10 iterations, >= 1,000 faces", "projection", "--repeats 3"),
    Goal("12.3", "Exact (newton) at 10,000 faces", "exact", "--sizes 100 --repeats 1"),
    Goal("12.4", "Carried Petal fold", "projection", "--repeats 3"),
    Goal("12.4.paper", "The paper's correction (4-7 ms per frame) over ours", "projection", "--repeats 3"),
    Goal("12.5", "Measuring against correcting, 10,000 faces", "measure", "--repeats 3"),
    Goal("12.6", "Memory end to end, 10,000 faces x 123 frames", "memory", ""),
    Goal("12.7.frame", "Video frame at preset m", "render_speed", "--frames 20 --repeats 2"),
    Goal("12.7", "`make demo`, render included", "render_speed", "--frames 20 --repeats 2"),
    Goal("8.contact", "Contact's cost at 10,000 faces (issue 8)", "contact", "--families grid --sizes 100 --repeat 2 --no-baseline"),
    Goal("8.effects", "`effects: []` costs the bare solver's time (issue 8)", "effects_overhead", "--repeats 21"),
)
GOALS = {g.key: g for g in TARGETS}


class RecordError(Exception):
    """Malformed records: every problem found, one `path:line:column: field: message` line each."""

    exit_code = 2

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


# ------------------------------------------------------------------ reading the records
def load_record(path: Path) -> Record:
    text, name = path.read_text(), _shown(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise RecordError([Problem(name, e.lineno, e.colno, "", f"not valid JSON: {e.msg}")]) from None
    locator = JsonLocator(text)
    try:
        record = Record.model_validate(data)
    except ValidationError as e:
        raise RecordError([_located(name, locator, err["loc"], err["msg"]) for err in e.errors()]) from None
    problems = []
    if record.benchmark != path.stem:
        problems.append(_located(name, locator, ("benchmark",), f"{record.benchmark!r} in a file named {path.name}: "
                                 f"a record is benchmarks/results/<benchmark>.json"))
    for i, target in enumerate(record.targets):
        goal = GOALS.get(target.key)
        if goal is None:
            problems.append(_located(name, locator, ("targets", i, "key"),
                                     f"unknown target {target.key!r} (known: {', '.join(GOALS)})"))
        elif goal.benchmark != record.benchmark:
            problems.append(_located(name, locator, ("targets", i, "key"),
                                     f"target {target.key} is measured by {goal.benchmark}.py, not {record.benchmark}.py"))
    if problems:
        raise RecordError(problems)
    return record


def _located(name: str, locator: JsonLocator, loc, message: str) -> Problem:
    field, where = ".".join(str(part) for part in loc) or "record", list(loc)
    line, column = locator.locate(where)
    while line is None and where:  # a missing field: point at the object that should hold it
        where.pop()
        line, column = locator.locate(where)
    return Problem(name, line, column, field, message)


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def load_records(folder: Path = RESULTS) -> dict[str, tuple[Target, Record]]:
    """Every target recorded in `folder`, by key, with the record it came from; all problems raised together."""
    found, problems = {}, []
    for path in sorted(folder.glob("*.json")):
        try:
            record = load_record(path)
        except RecordError as e:
            problems.extend(e.problems)
            continue
        for target in record.targets:
            found[target.key] = (target, record)
    if problems:
        raise RecordError(problems)
    return found


# ------------------------------------------------------------------ writing the text
def number(x: float) -> str:
    """Three significant digits, thousands with commas, never an exponent above 1e-4."""
    if x == 0:
        return "0"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    if abs(x) < 1e-4:
        return f"{x:.2g}"
    return f"{float(f'{x:.3g}'):g}"


def figure(t: Target) -> str:
    return f"{number(t.figure)}x" if t.unit == "x" else f"{number(t.figure)} {t.unit}"


def verdict(t: Target) -> str:
    return "[met]" if t.met else "[NOT met]"


def case_ratios(t: Target) -> str:
    ratios = [c.figure / c.baseline_figure for c in t.cases if c.baseline_figure]
    return f"{len(ratios)} cases {number(min(ratios))}-{number(max(ratios))}" if len(ratios) > 1 else ""


def against_baseline(t: Target) -> str:
    """The table's cell: the ratio, what it is to, the baseline's own figure."""
    if t.baseline is None:
        return "no baseline in this run"
    cases = case_ratios(t)
    return f"{number(t.ratio)} ({t.baseline}: {number(t.baseline_figure)}{'; ' + cases if cases else ''})"


def when(r: Record) -> str:
    return f"{r.date}, {r.revision}, load {r.load_average[0]:.1f}"


def section(records: dict) -> str:
    """The README's performance section: a paragraph a target."""
    lines = [wrapped("Each figure is its benchmark's last recorded run (`benchmarks/results/<benchmark>.json`, "
                     "written by the benchmark itself), on a 2-core machine shared with other work: times move "
                     "with the load the record names, so the ratio to the baseline measured in the same run is the "
                     "figure that carries over. Each benchmark's cases and method are in benchmarks/README.md."), ""]
    for goal in TARGETS:
        if goal.key not in records:
            lines.append(wrapped(f"- **{goal.key} {goal.title}: not measured yet.** Measure: `{goal.command()}`."))
            continue
        t, r = records[goal.key]
        baseline = " No baseline in this run."
        if t.baseline is not None:
            cases = case_ratios(t)
            baseline = (f" Against {t.baseline} in the same run: {number(t.baseline_figure)}, ratio "
                        f"{number(t.ratio)}{f' ({cases})' if cases else ''}.")
        lines.append(wrapped(f"- **{goal.key} {goal.title}: {figure(t)} {verdict(t)}** (target {t.goal}).{baseline} "
                             f"The figure: {t.what}. Measured by `{r.command}` ({when(r)})."))
    return "\n".join(lines)


def wrapped(paragraph: str) -> str:
    """A README paragraph at its width (100), list items indented under their dash; code spans kept whole."""
    words = re.findall(r"(?:`[^`]*`|[^\s`])+", paragraph)  # a code span is part of the word it stands in
    indent = "  " if paragraph.startswith("- ") else ""
    lines, line = [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > WIDTH:
            lines.append(line)
            line = indent + word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join(lines + [line])


def table(records: dict) -> str:
    """benchmarks/README.md's targets table: one row a target."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = ["| target | figure | goal | | ratio to the baseline of the same run | command | recorded |",
             "|---|---|---|---|---|---|---|"]
    for goal in TARGETS:
        if goal.key not in records:
            lines.append(f"| {goal.key} {cell(goal.title)} | not measured yet | | | | `{goal.command()}` | |")
            continue
        t, r = records[goal.key]
        lines.append(f"| {goal.key} {cell(goal.title)} | {cell(figure(t))} | {cell(t.goal)} | {verdict(t)} | "
                     f"{cell(against_baseline(t))} | `{cell(r.command)}` | {when(r)} |")
    return "\n".join(lines)


def replaced(text: str, body: str, path: str) -> str:
    """`text` with what stands between the markers replaced by `body`."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise RecordError([Problem(path, None, None, "", f"no marker pair {BEGIN!r} ... {END!r} to write between")])
    return text[:start] + BEGIN + "\n" + body + "\n" + text[end:]


def outputs(results: Path = RESULTS, readme: Path = README, bench_readme: Path = BENCH_README) -> dict[Path, str]:
    """Each file's text as the records make it (nothing written)."""
    records = load_records(results)
    return {readme: replaced(readme.read_text(), section(records), _shown(readme)),
            bench_readme: replaced(bench_readme.read_text(), table(records), _shown(bench_readme))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 where a file differs from the records")
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--readme", type=Path, default=README)
    parser.add_argument("--bench-readme", type=Path, default=BENCH_README)
    args = parser.parse_args(argv)
    try:
        texts = outputs(args.results, args.readme, args.bench_readme)
    except RecordError as e:
        print(e, file=sys.stderr)
        return e.exit_code
    stale = [path for path, text in texts.items() if path.read_text() != text]
    if args.check:
        for path in stale:
            diff = difflib.unified_diff(path.read_text().splitlines(), texts[path].splitlines(), f"{_shown(path)} (as it is)",
                                        f"{_shown(path)} (from the records)", lineterm="", n=0)
            print("\n".join(diff))
            print(f"{_shown(path)}: differs from benchmarks/results/*.json: run `make perf-summary`", file=sys.stderr)
        return 1 if stale else 0
    for path in stale:
        path.write_text(texts[path])
        print(f"wrote {_shown(path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
