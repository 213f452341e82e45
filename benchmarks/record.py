"""A benchmark run's record: its headline figure per target, written to benchmarks/results/NAME.json.

Each target benchmark ends with `record.write(NAME, [Target(...), ...], args)`: the figure the
target judges (the worst case where the benchmark runs several), its unit, the goal, whether it is
met, the baseline figure measured in the same run and their ratio, beside the exact command, the
date, the git revision, the load average and the machine. The files are committed: they are the
record that `benchmarks/summary.py` writes the README's performance section from. A run that
measured no target's headline case (e.g. no 10,000-face size) writes nothing.

`--no-record` skips the file, `--record PATH` writes it elsewhere (`record.add_arguments`).
"""
from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
RATIO_TOLERANCE = 1e-6
RECORD_OPTIONS = ("--record", "--no-record")


class Case(BaseModel):
    """One case behind a headline figure (a pattern, size and start), with its own baseline figure."""

    model_config = ConfigDict(extra="forbid")
    what: str
    figure: float
    met: bool
    baseline_figure: float | None = None


class Target(BaseModel):
    """The figure one target judges. `ratio` is figure / baseline_figure (both from the same run)."""

    model_config = ConfigDict(extra="forbid")
    key: str = Field(description="the target's key in summary.TARGETS, e.g. '12.1'")
    what: str
    figure: float
    unit: str
    goal: str
    met: bool
    baseline: str | None = Field(None, description="what the baseline is, e.g. 'the kernel of f3e77d9'")
    baseline_figure: float | None = None
    ratio: float | None = None
    cases: list[Case] = []

    @model_validator(mode="before")
    @classmethod
    def _fill_ratio(cls, data):
        if isinstance(data, dict) and data.get("ratio") is None and _numbers(data.get("figure"), data.get("baseline_figure")):
            data = {**data, "ratio": data["figure"] / data["baseline_figure"] if data["baseline_figure"] else None}
        return data

    @model_validator(mode="after")
    def _consistent(self):
        if (self.baseline is None) != (self.baseline_figure is None):
            raise ValueError("baseline and baseline_figure go together (both or neither)")
        if self.baseline_figure is not None and self.baseline_figure != 0:
            expected = self.figure / self.baseline_figure
            if self.ratio is None or abs(self.ratio - expected) > RATIO_TOLERANCE * max(1.0, abs(expected)):
                raise ValueError(f"ratio {self.ratio} is not figure / baseline_figure ({expected:.6g})")
        elif self.ratio is not None:
            raise ValueError("a ratio needs a nonzero baseline_figure")
        return self


class Record(BaseModel):
    """One benchmark run's record, as benchmarks/results/NAME.json holds it."""

    model_config = ConfigDict(extra="forbid")
    benchmark: str
    command: str
    date: str = Field(pattern=r"^\d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC$")
    revision: str
    load_average: tuple[float, float, float]
    machine: str
    targets: list[Target] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique_keys(self):
        keys = [t.key for t in self.targets]
        if len(set(keys)) != len(keys):
            raise ValueError(f"a target key appears twice: {keys}")
        return self


def _numbers(*values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def headline(key: str, what: str, cases: list[Case], *, unit: str, goal: str, baseline: str | None = None,
             by=None) -> list[Target]:
    """The target `cases` report: the worst of them by `by` (default the largest figure) as its figure, met
    when every case is; `baseline` names what the cases' baseline figures are. [] when no case ran."""
    if not cases:
        return []
    worst = max(cases, key=by or (lambda c: c.figure))
    return [Target(key=key, what=f"{what}: {worst.what} (worst of {len(cases)})", figure=worst.figure, unit=unit,
                   goal=goal, met=all(c.met for c in cases), cases=cases,
                   baseline=baseline if worst.baseline_figure is not None else None,
                   baseline_figure=worst.baseline_figure)]


def over_baseline(case: Case) -> float:
    return case.figure / case.baseline_figure


def add_arguments(parser) -> None:
    parser.add_argument("--record", type=Path, metavar="PATH",
                        help="write the run's target figures here (default benchmarks/results/NAME.json)")
    parser.add_argument("--no-record", action="store_true", help="do not write the run's record")


def command(argv: list[str] | None = None) -> str:
    """The command that reproduces this run, from the repository's root (record options left out)."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    rest, skip = [], False
    for arg in argv[1:]:
        if skip:
            skip = False
        elif arg == "--record":
            skip = True
        elif not arg.startswith(RECORD_OPTIONS):
            rest.append(arg)
    return shlex.join(["PYTHONPATH=$PWD", ".venv/bin/python", str(script), *rest]).replace("'PYTHONPATH=$PWD'",
                                                                                            "PYTHONPATH=$PWD")


def revision() -> str:
    """HEAD's short hash, `+changes` when a tracked file of the measured code (origami_anim/, benchmarks/*.py but
    the summary) differs from it."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)

    head = git("rev-parse", "--short", "HEAD").stdout.strip() or "unknown"
    changed = git("diff", "--quiet", "HEAD", "--", "origami_anim", "benchmarks/*.py", ":!benchmarks/summary.py").returncode != 0
    return head + ("+changes" if changed else "")


def resolved(rev: str) -> str:
    """A revision as a record names it: a branch name with the commit it stood at (`main (8632d38)`)."""
    short = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return rev if not short or rev.startswith(short) or short.startswith(rev) else f"{rev} ({short})"


def machine() -> str:
    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        names = [line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                 if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return (f"{os.cpu_count()} cores ({cpu}), {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, numpy {numpy.__version__}")


STARTED_AT = revision()
"""The code's revision when the benchmark started (this module is imported before it measures anything)."""


def build(name: str, targets: list[Target], argv: list[str] | None = None) -> Record:
    return Record(benchmark=name, command=command(argv),
                  date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                  revision=STARTED_AT, load_average=tuple(round(x, 2) for x in os.getloadavg()),
                  machine=machine(), targets=targets)


def write(name: str, targets: list[Target], args=None, argv: list[str] | None = None) -> Path | None:
    """Write the run's record (unless `args.no_record`, or no target was measured); returns its path."""
    if args is not None and getattr(args, "no_record", False):
        return None
    if not targets:
        print(f"record: no target's headline case was run, {name}'s record is left as it was")
        return None
    path = (getattr(args, "record", None) if args is not None else None) or RESULTS / f"{name}.json"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = build(name, targets, argv).model_dump_json(indent=2, exclude_none=True) + "\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    print(f"record: {path}")
    return path
