"""Large scene texts are read by libyaml (C) with the same schema and the same positions as the
Python loader, and positions are found only when a problem needs them."""
from __future__ import annotations

import pytest
import yaml

from origami_anim.io import yaml_source as ys
from origami_anim.errors import SceneError

pytestmark = pytest.mark.skipif(ys._CLoader is None, reason="PyYAML without libyaml")


def large_text(extra: str = "") -> str:
    rows = "\n".join(f"  - [{i}.5, 1e-3, 010, yes, true, {i}]" for i in range(4000))
    return f"name: big\nflags: {{a: on, b: 0x1F, c: .inf}}\nrows:\n{rows}\n{extra}"


def test_a_large_text_is_read_by_libyaml_with_the_yaml_1_2_schema():
    text = large_text()
    assert len(text) >= ys.LIBYAML_FROM and ys._fast_loader(text) is ys._CLoader
    doc = ys.parse_yaml(text, "big.yaml")
    assert doc.data["rows"][7] == [7.5, 0.001, 10, "yes", True, 7]
    assert doc.data["flags"] == {"a": "on", "b": 31, "c": float("inf")}
    slow = ys._Loader(text)
    try:
        expected = ys._Builder(slow, "big.yaml").build(slow.get_single_node(), ())
    finally:
        slow.dispose()
    assert doc.data == expected


def test_positions_are_found_when_asked_and_match_the_text():
    text = large_text()
    doc = ys.parse_yaml(text, "big.yaml")
    assert doc._positions is None  # a valid file never needed them
    line = text.splitlines()[4002]
    assert doc.locate(("rows", 3999, 5)) == (4003, line.rindex("3999") + 1)
    assert doc.field_name(("rows", 3999, 5)) == "rows[3999][5]"
    assert doc.locate(("flags", "b"), key=True) == (2, 16)


def test_a_repeated_key_in_a_large_text_is_located():
    with pytest.raises(SceneError) as e:
        ys.parse_yaml(large_text("name: again\n"), "big.yaml")
    (problem,) = e.value.problems
    assert (problem.line, problem.column, problem.field) == (4004, 1, "name")
    assert "duplicate key 'name'" in problem.message


def test_a_text_with_more_values_than_the_bound_uses_the_counting_loader():
    text = "[" + ",".join(["1"] * (ys.MAX_NODES // 2 + 1)) + "]"
    assert ys._fast_loader(text) is None


def test_a_syntax_error_in_a_large_text_is_one_located_problem():
    with pytest.raises(SceneError) as e:
        ys.parse_yaml(large_text("oops: [1, 2\n"), "big.yaml")
    (problem,) = e.value.problems
    assert problem.path == "big.yaml" and problem.line is not None and problem.line >= 4004
    assert isinstance(yaml.CSafeLoader, type)


def node_reader_data(text: str):
    """What the text read as through libyaml's composed nodes (before the event reader)."""
    loader = ys._CLoader(text)
    try:
        return ys._Builder(loader, "big.yaml").build(loader.get_single_node(), ())
    finally:
        loader.dispose()


def test_a_large_plain_text_is_built_from_events_without_the_node_tree(monkeypatch):
    text = large_text("nested: {a: [1, {b: [2, 3]}], 'q': \"x\", empty: , 3: three}\n")
    expected = node_reader_data(text)
    monkeypatch.setattr(ys._CLoader, "get_single_node", lambda self: pytest.fail("composed the node tree"))
    assert ys.parse_yaml(text, "big.yaml").data == expected


@pytest.mark.parametrize("extra", [
    "base: &b {x: 1}\nuse: *b\n",  # anchor and alias
    "base: &b {x: 1}\nmerged: {<<: *b, y: 2}\n",  # merge key
    "tagged: !!str 12\n",  # an explicit scalar tag: still plain data
    "pairs: !!omap [a: 1]\n",  # a collection tag the node reader refuses
    "? [1, 2]\n: a list as a key\n",
    "deep: " + "[" * 150 + "]" * 150 + "\n",
])
def test_what_events_leave_to_the_node_reader_reads_as_it_did(extra):
    text = large_text(extra)
    try:
        expected = node_reader_data(text)
    except yaml.YAMLError:
        with pytest.raises(SceneError):
            ys.parse_yaml(text, "big.yaml")
        return
    assert ys.parse_yaml(text, "big.yaml").data == expected


def test_a_second_document_in_a_large_text_is_the_node_readers_error():
    with pytest.raises(SceneError) as e:
        ys.parse_yaml(large_text("---\nname: two\n"), "big.yaml")
    assert "more than one YAML document" in e.value.problems[0].message
