"""The teaching page's 3-D view in a real browser: headless Chromium driven by Playwright.

The page draws the question's GLB (``/api/model/ID.glb``) with the shipped three.js. Checked
here: the canvas shows the scene (not a blank), the objects that glow are the question's
arguments (by the nodes' materials and by the pixels: turning the glow off changes only pixels
of the arguments, towards less amber), the orbit controls turn the view and *Reset view* brings
it back, the undo key brings the question back (in the page and in the 3-D view), and without
three.js, the model or WebGL the page falls back to the PNG pictures and still takes answers.

It uses Debian's ``chromium`` (``apt-get install chromium``; Playwright's own browser download
needs the network) with SwiftShader's software WebGL, and skips when the ``playwright``
package (the ``browser`` extra) or a ``chromium`` executable is missing. With
``TORCHSYM_UPDATE_DOCS=1`` it rewrites the docs' screenshot ``docs/images/teach_3d.png``.
"""

import base64
import io
import json
import os
import shutil
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import torch

from torchsym.teach.records import read_session

SCREENSHOT = Path(__file__).resolve().parents[3] / "docs" / "images" / "teach_3d.png"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",  # software WebGL: the same pixels on any machine
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
READY = "window.torchsym3d && torchsym3d.status === 'ready' && torchsym3d.question === {!r}"


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="needs playwright (pip install 'torchsym[browser]')"
    )
    exe = _chromium()
    if exe is None:
        pytest.skip("needs a chromium executable on PATH (apt-get install chromium)")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, headless=True, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
    ctx.set_default_timeout(60_000)  # a loaded machine is slow
    p = ctx.new_page()
    yield p
    ctx.close()


def _state(server):
    with urllib.request.urlopen(server.url + "api/state", timeout=30) as r:
        return json.loads(r.read())


def _pixels(page):
    """The 3-D view's canvas as an ``H x W x 3`` integer array (its drawing buffer)."""
    from PIL import Image

    url = page.evaluate("torchsym3d.render(), document.querySelector('#view3d canvas').toDataURL()")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int64)


def _box_mask(shape, box, grow=0):
    """Pixels inside a screen box ``{x0, y0, x1, y1}`` (CSS pixels), grown by ``grow``."""
    h, w = shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    return (
        (xs >= box["x0"] - grow)
        & (xs <= box["x1"] + grow)
        & (ys >= box["y0"] - grow)
        & (ys <= box["y1"] + grow)
    )


def _show(page, server, qid):
    page.goto(server.url)
    page.wait_for_function(READY.format(qid))


def test_the_3d_view_draws_the_question_with_its_arguments_highlighted(served, page, tmp_path):
    server, session = served
    q = session.current_question()
    _show(page, server, q.id)
    view = page.evaluate("({...torchsym3d})")
    args = list(q.situation.args)
    # the glowing nodes of the loaded GLB are the question's arguments, named by scene name
    assert sorted(view["highlighted"]) == sorted(args)
    assert sorted(view["nodes"]) == sorted(q.situation.scene.names)
    assert page.locator("#view3d").get_attribute("data-highlighted").split() == view["highlighted"]
    names = ", ".join(q.names)
    assert page.locator("#view3dnames").text_content() == f"Glowing and outlined: {names}."
    assert page.locator("#pictures img").count() == 2  # the PNG views stay, below

    on = _pixels(page)
    h, w, _ = on.shape
    assert (h, w) == tuple(page.evaluate("[view3d.clientHeight, view3d.clientWidth]"))
    # not a blank: most pixels differ from the clear colour, in many colours
    background = np.abs(on - 250).sum(-1) > 12
    assert background.mean() > 0.3
    assert len(np.unique(on.reshape(-1, 3), axis=0)) > 200

    # the glow: turning it off changes the arguments' pixels only, and they lose amber
    page.evaluate("torchsym3d.setHighlight(false)")
    off = _pixels(page)
    page.evaluate("torchsym3d.setHighlight(true)")
    torch.testing.assert_close(torch.tensor(_pixels(page)), torch.tensor(on), atol=2, rtol=0)
    changed = np.abs(on - off).sum(-1) > 24
    boxes = {n: page.evaluate("n => torchsym3d.screenBox(n)", n) for n in view["nodes"]}
    lit = np.zeros((h, w), dtype=bool)
    for a in args:
        inside = changed & _box_mask(on.shape, boxes[a])
        assert inside.sum() > 50, f"{a} does not glow"
        lit |= _box_mask(on.shape, boxes[a], grow=3)
    assert (changed & ~lit).sum() == 0, "pixels outside the arguments changed"
    glow = changed & (on.sum(-1) > off.sum(-1))  # the faces (the outlines are darker)
    d = (on - off)[glow].mean(0)
    assert d[0] > d[2] + 15 and d[1] > d[2] + 10, f"not amber: {d}"

    # the orbit controls turn the view; Reset view brings the first one back
    canvas = page.locator("#view3d canvas").bounding_box()
    x, y = canvas["x"] + canvas["width"] / 2, canvas["y"] + canvas["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 150, y + 40, steps=8)
    page.mouse.up()
    turned = _pixels(page)
    assert (np.abs(turned - on).sum(-1) > 24).mean() > 0.05
    page.get_by_role("button", name="Reset view").click()
    torch.testing.assert_close(torch.tensor(_pixels(page)), torch.tensor(on), atol=2, rtol=0)

    update = os.environ.get("TORCHSYM_UPDATE_DOCS") == "1"
    shot = SCREENSHOT if update else tmp_path / "teach_3d.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 20_000


def test_undo_in_the_browser_brings_the_question_and_its_model_back(served, page):
    server, session = served
    first = session.current_question()
    _show(page, server, first.id)
    page.keyboard.press("y")
    page.wait_for_function(f"torchsym3d.status === 'ready' && torchsym3d.question !== {first.id!r}")
    second = session.current_question()
    assert page.evaluate("torchsym3d.question") == second.id
    assert sorted(page.evaluate("torchsym3d.highlighted")) == sorted(second.situation.args)
    assert [r.answer for r in session.records] == ["yes"]

    page.keyboard.press("u")
    page.wait_for_function(READY.format(first.id))
    assert page.locator("#question").text_content() == first.text
    assert page.locator("#message").text_content() == "Taken back: here is that question again."
    assert sorted(page.evaluate("torchsym3d.highlighted")) == sorted(first.situation.args)
    assert len(session.records) == 0 and _state(server)["question"]["id"] == first.id
    lines = session.path.read_text().splitlines()
    assert json.loads(lines[-1])["undo"] == 1  # appended to the session file
    assert len(read_session(session.path).records) == 0


def test_without_three_js_the_model_or_webgl_the_pictures_remain(served, page):
    server, session = served
    q = session.current_question()
    pictures = (
        "Array.from(document.querySelectorAll('#pictures img'))"
        ".filter(i => i.complete && i.naturalWidth > 0).length === 2"
    )
    # three.js does not load: the module never runs; the page still shows and takes answers
    page.route("**/static/vendor/three/**", lambda route: route.abort())
    page.goto(server.url)
    page.wait_for_function(pictures)
    assert page.evaluate("window.torchsym3d === undefined")
    assert page.locator("#view3d").is_hidden()
    page.get_by_role("button", name="No", exact=True).click()
    page.wait_for_function("document.getElementById('count').textContent.includes('1 asked')")
    assert [r.answer for r in session.records] == ["no"]
    page.keyboard.press("u")
    page.wait_for_function(f"document.getElementById('question').textContent === {q.text!r}")
    page.unroute("**/static/vendor/three/**")

    # the model does not load: the view reports it and hides, the pictures stay
    page.route("**/api/model/**", lambda route: route.abort())
    page.goto(server.url)
    page.wait_for_function("window.torchsym3d && torchsym3d.status === 'error'")
    page.wait_for_function(pictures)
    assert page.locator("#view3d").is_hidden()
    page.unroute("**/api/model/**")

    # no WebGL: the renderer cannot start; the pictures are the view
    page.add_init_script("HTMLCanvasElement.prototype.getContext = () => null;")
    page.goto(server.url)
    page.wait_for_function("window.torchsym3d && torchsym3d.status === 'unavailable'")
    page.wait_for_function(pictures)
    assert page.locator("#view3d").is_hidden()
    assert page.get_by_role("button", name="Yes", exact=True).is_enabled()
