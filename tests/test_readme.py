"""The README's Python example runs as written, and its figures name commands that exist."""
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_custom_fold_example_runs_and_corrects(capsys):
    (block,) = python_blocks()
    assert len([line for line in block.splitlines() if line.strip()]) <= 11
    namespace = {}
    exec(compile(block, "README.md", "exec"), namespace)
    result = namespace["result"]
    raw, corrected = result.raw_metrics.gap_max.max(), result.corrected_metrics.gap_max.max()
    assert raw > 0.01 and corrected < 0.1 * raw
    assert namespace["corners"].shape == (22, 8, 3)


def test_readme_starts_with_the_two_commands():
    text = README.read_text()
    first_block = re.search(r"```sh\n(.*?)```", text, flags=re.S).group(1)
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if line.strip()]
    assert commands == ["make demo", "make test"]
