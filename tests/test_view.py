"""`origami-anim view`: one self-contained page, checked in a real browser (Debian's chromium,
headless, driven by Playwright): it loads from disk with no network and no console errors,
scrubbing to frame k shows the shape the project's renderer draws for frame k, the plot's cursor
follows, play/pause and the three views work; `--serve` serves it on 127.0.0.1."""
from __future__ import annotations

import base64
import io
import re
import shutil
import urllib.request

import numpy as np
import pytest
from PIL import Image

from conftest import KEYFRAMES
from origami_anim.cli import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
MEAN_DIFFERENCE_BOUND = 6.0
"""Mean absolute difference per channel (0..255) under which the page drew the frame we drew: left
are the crease lines (GL lines of 1 px against the renderer's bands) and antialiasing."""
W, H = 480, 270  # the 16:9 the page's first view is fitted for


@pytest.fixture(scope="module")
def petal(tmp_path_factory):
    from origami_anim.io.scene_file import load_scene
    from origami_anim.pipeline import run
    from origami_anim.view import write_view

    result = run(load_scene(KEYFRAMES / "petal_fold.yaml"))
    page = write_view(result, tmp_path_factory.mktemp("view") / "petal.html")
    return result, page


def test_the_page_carries_everything_it_needs(petal):
    result, page = petal
    html = page.read_text()
    assert not re.search(r"""(src|href)=["']?https?:""", html) and "importmap" not in html
    for module in ("three.core.js", "three.module.js", "GLTFLoader.js", "OrbitControls.js", "viewer.js"):
        assert f'id="{module}"' in html
    from origami_anim.view import VENDOR

    assert "MIT License" in (VENDOR / "LICENSE").read_text() and "MIT licence" in html
    data = re.search(r'<script type="application/json" id="data">(.*?)</script>', html, flags=re.S).group(1)
    import json

    data = json.loads(data)
    assert data["frames"] == result.scene.n_frames and data["keyNames"] == ["preliminary base", "flap half lifted", "petal folded"]
    assert base64.b64decode(data["glb"])[:4] == b"glTF"


@pytest.fixture(scope="module")
def browser():
    playwright = pytest.importorskip("playwright.sync_api")
    if not shutil.which("chromium") and not __import__("os").path.exists(CHROMIUM):
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--enable-unsafe-swiftshader"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, petal):
    _, path = petal
    page = browser.new_page(viewport={"width": 1000, "height": 800})
    problems, fetched = [], []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("request", lambda r: fetched.append(r.url))
    page.goto(path.as_uri())
    page.wait_for_function("document.body.dataset.ready", timeout=60_000)
    assert page.evaluate("document.body.dataset.ready") == "yes", page.inner_text("#frame")
    page.problems, page.fetched = problems, fetched
    yield page
    page.close()


def canvas_image(page) -> np.ndarray:
    url = page.evaluate("document.getElementById('view').toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB")).astype(int)


def scrub(page, k: int) -> None:
    page.evaluate("k => { const s = document.getElementById('timeline'); s.value = String(k);"
                  " s.dispatchEvent(new Event('input')); }", k)


def our_frame(result, k: int) -> np.ndarray:
    from origami_anim.render import Camera, Style
    from origami_anim.render.gl import _Painter

    sequences = [result.raw_corners(), result.corrected_corners()]
    with _Painter(result.scene.pattern, sequences, Camera(), W, H, 1.0, Style(), frame_on=1) as painter:
        return painter.render(1, k).astype(int)


def test_it_loads_from_disk_with_no_network_and_no_errors(page):
    assert page.problems == []
    assert all(url.startswith(("file:", "blob:", "data:")) for url in page.fetched), page.fetched


def test_scrubbing_to_a_frame_shows_the_shape_the_renderer_draws(page, petal):
    result, _ = petal
    page.evaluate(f"viewer.setMode('corrected'); viewer.resize({W}, {H})")
    k, other = 120, 60
    scrub(page, k)
    assert page.evaluate("viewer.frame") == k
    theirs = canvas_image(page)
    assert theirs.shape == (H, W, 3)
    difference = np.abs(theirs - our_frame(result, k)).mean()
    elsewhere = np.abs(theirs - our_frame(result, other)).mean()
    print(f"mean difference {difference:.2f} at frame {k}, {elsewhere:.2f} against frame {other}")
    assert difference < MEAN_DIFFERENCE_BOUND and elsewhere > 2 * difference, (difference, elsewhere)


def test_the_plot_cursor_follows_the_frame(page):
    for k in (0, 76, 150):
        scrub(page, k)
        x = page.evaluate("viewer.cursor")
        assert x == page.evaluate(f"viewer.plotX({k})")
        column = page.evaluate(f"""() => {{ const c = document.getElementById('plot');
            return Array.from(c.getContext('2d').getImageData({x}, 0, 1, c.height).data); }}""")
        pixels = np.array(column).reshape(-1, 4)[:, :3]
        assert (pixels.max(axis=1) < 40).mean() > 0.9  # the cursor line runs down the plot
    assert "flap half lifted" in page.inner_text("#frame")  # frame 76 showed the key's name; 150 its segment
    scrub(page, 76)
    assert page.inner_text("#frame").endswith("flap half lifted")


def test_play_pause_and_the_three_views(page):
    scrub(page, 0)
    page.click("#play")
    page.wait_for_function("viewer.frame > 5", timeout=10_000)
    page.click("#play")
    stopped = page.evaluate("viewer.frame")
    page.wait_for_timeout(300)
    assert page.evaluate("viewer.frame") == stopped and not page.evaluate("viewer.playing")
    scrub(page, 120)
    page.evaluate(f"viewer.resize({2 * W}, {H})")
    images = {}
    for mode in ("raw", "corrected", "both"):
        page.click(f"#mode-{mode}")
        assert page.evaluate("viewer.mode") == mode
        images[mode] = canvas_image(page)
    assert np.abs(images["raw"] - images["corrected"]).mean() > 3
    assert np.abs(images["both"] - images["corrected"]).mean() > 3


def test_the_cli_writes_the_page_and_serves_it_on_localhost(tmp_path, capsys):
    out = tmp_path / "valley.html"
    assert main(["view", str(KEYFRAMES / "valley_90.yaml"), "-o", str(out)]) == 0
    assert out.read_text().startswith("<!doctype html>") and "wrote" in capsys.readouterr().out
    from origami_anim.view import serve, serve_in_background

    server = serve(out, 0)
    try:
        host, port = server.server_address
        assert host == "127.0.0.1"
        serve_in_background(server)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/valley.html", timeout=10) as response:
            assert response.status == 200 and response.read() == out.read_bytes()
    finally:
        server.shutdown()
        server.server_close()
    assert main(["view", str(KEYFRAMES / "valley_90.yaml"), "-o", str(tmp_path / "v.txt")]) == 2
