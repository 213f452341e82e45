"""A newcomer's first minutes: the README says how to run the CLI, `make demo` says what to try
next and leaves a clean checkout, and the report's plot is the same bytes on every run."""
import re
import shlex
import subprocess
from pathlib import Path

from origami_anim.cli import build_parser, main

from conftest import valley_scene

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_says_where_the_command_is_in_its_first_lines():
    head = "\n".join((ROOT / "README.md").read_text().splitlines()[:15])
    assert ".venv/bin/origami-anim" in head and ". .venv/bin/activate" in head


def test_make_demo_prints_a_next_command_the_cli_accepts():
    recipe = re.search(r"^demo:.*?\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), flags=re.M).group(1)
    nxt = re.search(r'echo "next: \.venv/bin/origami-anim ([^"]+)"', recipe)
    assert nxt, recipe
    build_parser().parse_args(shlex.split(nxt.group(1)))  # exits (SystemExit) on an unknown option


def test_make_demo_writes_only_ignored_files():
    outputs = [f"renders/petal_fold{suffix}" for suffix in (".mp4", ".csv", ".json", "_report.png")]
    for path in outputs:
        ignored = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT)
        assert ignored.returncode == 0, f"{path} must be ignored: make demo writes it"
    tracked = subprocess.run(["git", "ls-files", *outputs], cwd=ROOT, capture_output=True, text=True).stdout
    assert tracked == ""


def test_the_report_is_the_same_bytes_on_every_run(tmp_path):
    from origami_anim.pipeline import run
    from origami_anim.report import write_report

    result = run(valley_scene(inbetweens=4))
    first = [p.read_bytes() for p in write_report(result, tmp_path / "a", "valley")]
    second = [p.read_bytes() for p in write_report(result, tmp_path / "b", "valley")]
    assert first[2][:8] == b"\x89PNG\r\n\x1a\n" and b"Software" not in first[2]
    assert first[0] == second[0] and first[2] == second[2]


def test_the_readme_scene_example_is_a_valid_scene_with_timing(tmp_path):
    from origami_anim.io.scene_file import load_scene

    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Scene files\n\n```yaml\n(.*?)```", text, flags=re.S).group(1)
    (tmp_path / "example.yaml").write_text(block)
    scene = load_scene(tmp_path / "example.yaml")
    assert scene.key_holds().tolist() == [15, 30] and scene.segment_easing() == ("ease-in-out",)
