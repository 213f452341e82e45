"""Figures are drawn without pyplot: a caller's matplotlib backend is left alone, and the same
data gives the same bytes (no timestamp in the PNG)."""
import subprocess
import sys

from origami_anim import load_scene, run
from origami_anim.report import plot


def test_drawing_a_report_leaves_the_callers_backend_alone():
    code = ("import matplotlib; matplotlib.use('pdf'); import origami_anim as oa; from origami_anim.report import plot; "
            "import tempfile, pathlib; d = pathlib.Path(tempfile.mkdtemp()); "
            "plot(oa.run(oa.load_scene('keyframes/valley_90.yaml')), d / 'p.png'); "
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "pdf"


def test_the_same_run_gives_the_same_png_bytes(tmp_path):
    result = run(load_scene("keyframes/valley_90.yaml"))
    first, second = plot(result, tmp_path / "a.png"), plot(result, tmp_path / "b.png")
    assert first.read_bytes() == second.read_bytes()
    assert b"Software" not in first.read_bytes()
