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


# --------------------------------------------------- issue 9: what is read, and how much of it
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from origami_anim.io.yaml_source import parse_yaml  # noqa: E402

VALLEY = (DATA / "valley.yaml").read_text()


def validate_in_a_process(*paths, env=None, timeout=60) -> subprocess.CompletedProcess:
    """`origami-anim validate` in its own process, so a hang or a runaway read cannot take the suite."""
    return subprocess.run([sys.executable, "-m", "origami_anim", "validate", *map(str, paths)], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


def assert_one_line(done: subprocess.CompletedProcess, *needles: str) -> None:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    for needle in needles:
        assert needle in done.stderr, done.stderr


@pytest.mark.parametrize("source", ["/dev/zero", "/dev/urandom", "fifo", "link-to-zero", "fold-fifo"])
def test_devices_and_fifos_are_refused_before_reading(tmp_path, source):
    """/dev/zero grew to 3.4 GB and a MemoryError; a FIFO with no writer hung in open() forever."""
    if source == "fifo":
        path = tmp_path / "scene.yaml"
        os.mkfifo(path)
    elif source == "fold-fifo":
        path = tmp_path / "pattern.fold"
        os.mkfifo(path)
    elif source == "link-to-zero":
        path = tmp_path / "scene.yaml"
        path.symlink_to("/dev/zero")
    else:
        path = Path(source)
    started = time.monotonic()
    done = validate_in_a_process(path, timeout=30)
    assert_one_line(done, "not a regular file")
    assert time.monotonic() - started < 30


def test_a_sparse_file_over_the_size_limit_is_refused_unread(tmp_path):
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as f:
        f.truncate(5 * 10**9)  # 5 GB of holes: nothing on disk, everything to read
    assert_one_line(validate_in_a_process(path), "too large to read", "5,000.0 MB", "ORIGAMI_ANIM_MAX_INPUT_MB")


def test_the_size_limit_can_be_raised_and_lowered(tmp_path):
    path = tmp_path / "valley.yaml"
    path.write_text(VALLEY)
    assert_one_line(validate_in_a_process(path, env={"ORIGAMI_ANIM_MAX_INPUT_MB": "0.0001"}), "over the 0.0001 MB limit")
    assert validate_in_a_process(path, env={"ORIGAMI_ANIM_MAX_INPUT_MB": "1"}).returncode == 0


@pytest.mark.parametrize("target", ["/dev/null", "/dev/zero", "fifo", "link-to-null"])
def test_a_fold_reference_that_is_not_a_file_says_what_it_is(tmp_path, target):
    """It said "FOLD file not found" for a device, a FIFO or a link to a device."""
    if target == "fifo":
        os.mkfifo(tmp_path / "p.fold")
        target = "p.fold"
    elif target == "link-to-null":
        (tmp_path / "p.fold").symlink_to("/dev/null")
        target = "p.fold"
    scene = tmp_path / "s.yaml"
    scene.write_text(f"origami-anim: 1\npattern: {{fold: {target}}}\nkeyframes:\n  - pose: flat\n  - pose: folded\n")
    with pytest.raises(SceneError) as caught:
        validate_scene(scene)
    text = str(caught.value)
    assert "not found" not in text and "not a regular file" in text and caught.value.problems[0].line == 2, text


def test_a_large_list_without_aliases_is_not_called_an_alias_bomb(tmp_path, monkeypatch):
    """2 MB of plain values was refused as "aliases expand too far" after 40 s and 1 GB. The count
    is made while composing (the limit lowered here from 1,000,000 to keep the test fast)."""
    from origami_anim.io import yaml_source

    monkeypatch.setattr(yaml_source, "MAX_NODES", 20_000)
    path = tmp_path / "big.yaml"
    path.write_text(VALLEY.replace("keyframes:", "name: [" + ", ".join(["0"] * 20_001) + "]\nkeyframes:", 1))
    with pytest.raises(SceneError) as caught:
        validate_scene(path)
    assert "aliases" not in str(caught.value) and "more than 20,000 values" in str(caught.value)
    assert caught.value.problems[0].line is not None


def test_an_alias_bomb_is_still_called_one():
    laughs = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefg", "bcdefgh"))
    with pytest.raises(SceneError, match="aliases expand too far"):
        parse_yaml(laughs)


# --------------------------------------------------------------- issue 9: YAML 1.2 numbers
@pytest.mark.parametrize("written, value", [("010", 10), ("0o17", 15), ("0x1f", 31), ("-007", -7), ("+12", 12),
                                            ("1_000", 1000), ("1_000.5", 1000.5)])
def test_integers_are_read_as_yaml_1_2(written, value):
    """YAML 1.1 read `010` as 8 (octal) and `1:00` as 60."""
    assert parse_yaml(f"v: {written}").data["v"] == value


@pytest.mark.parametrize("written", ["1:00", "0b101", "190:20:30", "1:30.5"])
def test_yaml_1_1_numbers_are_text(written):
    assert parse_yaml(f"v: {written}").data["v"] == written


@pytest.mark.parametrize("written, value", [("true", True), ("False", False), ("yes", "yes"), ("no", "no"),
                                            ("on", "on"), ("off", "off"), ("y", "y")])
def test_booleans_are_read_as_yaml_1_2(written, value):
    assert parse_yaml(f"v: {written}").data["v"] == value


def test_inbetweens_010_makes_ten_frames_not_eight(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(VALLEY.replace("keyframes:", "animation: {inbetweens: 010}\nkeyframes:", 1)
                    if "animation:" not in VALLEY else re.sub(r"inbetweens: \d+", "inbetweens: 010", VALLEY))
    assert validate_scene(path).segment_inbetweens().tolist() == [10] * (len(validate_scene(path).keyframes) - 1)


@pytest.mark.parametrize("where", ["value", "key", "fold-coordinate", "fold-index"])
def test_integers_too_long_for_python_are_one_located_line(tmp_path, where):
    digits = "7" * 5000
    if where.startswith("fold"):
        path = tmp_path / "p.fold"
        faces = f"[[0, 1, {digits}]]" if where == "fold-index" else "[[0, 1, 2]]"
        coords = f"[[0, 0], [1, 0], [{digits}, 1]]" if where == "fold-coordinate" else "[[0, 0], [1, 0], [1, 1]]"
        path.write_text(f'{{"vertices_coords": {coords},\n "faces_vertices": {faces}}}')
    else:
        path = tmp_path / "s.yaml"
        path.write_text(VALLEY.replace("origami-anim: 1", f"origami-anim: 1\nx{digits if where == 'key' else ''}: "
                                       f"{digits if where == 'value' else 1}", 1))
    with pytest.raises(SceneError) as caught:
        validate_scene(path)
    assert all(p.line is not None for p in caught.value.problems), str(caught.value)
    assert len(str(caught.value)) < 2000  # the number is not echoed back whole
