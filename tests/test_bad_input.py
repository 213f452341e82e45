"""Bad input gets a clear answer: the corpus in tests/bad_inputs/, and a fuzz test over mutated files.

Each corpus file must raise SceneError (never another exception) carrying a problem at the line
and with the text listed in tests/bad_inputs/EXPECTED.yaml.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from origami_anim.errors import SceneError
from origami_anim.io.scene_file import load_scene, validate_scene
from origami_anim.model.scene import Scene

CORPUS = Path(__file__).parent / "bad_inputs"
DATA = Path(__file__).parent / "data"
EXPECTED = yaml.safe_load((CORPUS / "EXPECTED.yaml").read_text())
LINE_FORMAT = re.compile(r"^[^\n:]+(:\d+(:\d+)?)?: .+$")


def test_corpus_is_large_and_fully_listed():
    files = sorted(p.name for p in CORPUS.iterdir() if p.name != "EXPECTED.yaml")
    assert len(files) >= 35
    assert sorted(EXPECTED) == files


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_file_reports_line_and_message(name):
    expected = EXPECTED[name]
    with pytest.raises(SceneError) as caught:
        validate_scene(CORPUS / name)
    problems = caught.value.problems
    matching = [p for p in problems if expected["message"] in p.message]
    assert matching, f"no problem mentions {expected['message']!r}:\n{caught.value}"
    assert matching[0].line == expected["line"], str(caught.value)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_file_message_is_one_line_per_problem(name):
    with pytest.raises(SceneError) as caught:
        load_scene(CORPUS / name)
    text = str(caught.value)
    lines = text.splitlines()
    assert len(lines) == len(caught.value.problems)
    for line in lines:
        assert LINE_FORMAT.match(line), line
        assert "Traceback" not in line


def test_all_problems_are_reported_not_just_the_first(tmp_path):
    path = tmp_path / "many.yaml"
    path.write_text((DATA / "valley.yaml").read_text()
                    .replace("fps: 30", "fps: 0")
                    .replace("dt: 1e-3", "dt: -1")
                    .replace('{"1-4": 90}', '{"1-4": 90, "0-1": 10}'))
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    fields = {p.field for p in caught.value.problems}
    assert {"animation.fps", "correction.dt"} <= fields


def test_semantic_problems_are_all_reported(tmp_path):
    path = tmp_path / "many.yaml"
    path.write_text((DATA / "valley.yaml").read_text().replace(
        '    fold_angles: {"1-4": 90}',
        '    fold_angles: {"1-4": 90, "0-1": 10}\n    root: 9\n'
        '    faces: {1: {position: [0, 0, 0], quaternion: [0, 0, 0, 0]}}'))
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    messages = str(caught.value)
    assert "0-1 is not a crease" in messages
    assert "root face 9 does not exist" in messages
    assert "has norm 0" in messages


# --------------------------------------------------------------------- fuzz
NASTY = list(":-[]{},#&*!|>'\"%@`?\t\n 0123456789.eE+_~xyz") + ["\x00", "\u00e9", "\ufeff", "---\n", ": ", "- "]


@st.composite
def mutations(draw, text: str) -> str:
    for _ in range(draw(st.integers(1, 4))):
        lines = text.splitlines(keepends=True) or [""]
        op = draw(st.sampled_from(["delete", "duplicate", "replace", "insert", "drop_line", "dup_line",
                                   "swap_lines", "indent_line"]))
        pos = draw(st.integers(0, max(len(text) - 1, 0)))
        line = draw(st.integers(0, len(lines) - 1))
        char = draw(st.sampled_from(NASTY) | st.characters())
        if op == "delete":
            text = text[:pos] + text[pos + 1:]
        elif op == "duplicate":
            text = text[:pos] + text[pos:pos + 1] + text[pos:]
        elif op == "replace":
            text = text[:pos] + char + text[pos + 1:]
        elif op == "insert":
            text = text[:pos] + char + text[pos:]
        elif op == "drop_line":
            text = "".join(lines[:line] + lines[line + 1:])
        elif op == "dup_line":
            text = "".join(lines[:line + 1] + lines[line:])
        elif op == "swap_lines":
            other = draw(st.integers(0, len(lines) - 1))
            lines[line], lines[other] = lines[other], lines[line]
            text = "".join(lines)
        else:
            lines[line] = draw(st.sampled_from([" ", "  ", "\t", "- "])) + lines[line]
            text = "".join(lines)
    return text


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "valley.fold").write_text((DATA / "valley.fold").read_text())
    return folder


def _load_only_scene_error(path: Path) -> None:
    try:
        assert isinstance(load_scene(path), Scene)
    except SceneError as e:
        assert e.problems and all(str(p) for p in e.problems)


FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("source, target", [
    ("valley.yaml", "scene.yaml"),
    ("valley_from_fold.yaml", "with_fold.yaml"),  # its pattern is fuzz_dir's unmutated valley.fold
    ("valley.fold", "mutated.fold"),
])
@FUZZ
@given(data=st.data())
def test_mutated_files_give_scene_error_or_scene(fuzz_dir, source, target, data):
    text = data.draw(mutations((DATA / source).read_text()), label="text")
    path = fuzz_dir / target
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _load_only_scene_error(path)


@FUZZ
@given(data=st.binary(max_size=200), suffix=st.sampled_from([".yaml", ".fold"]))
def test_random_bytes_give_scene_error(fuzz_dir, data, suffix):
    path = fuzz_dir / f"bytes{suffix}"
    path.write_bytes(data)
    _load_only_scene_error(path)
