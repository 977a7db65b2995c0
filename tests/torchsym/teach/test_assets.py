"""The page's 3-D model and static files: the GLB of the question, three.js, the guard on both.

In-process server (the ``served`` fixture); the browser that draws them is
``test_browser.py``'s.
"""

import hashlib
import http.client
import json
import re
from importlib import resources
from urllib.parse import urlsplit

import pytest

from scenegen.gltf import HIGHLIGHT_EMISSIVE, TABLE_NODE, glb_json
from torchsym.teach.assets import (
    MIME_TYPES,
    STATIC_PREFIX,
    THREE_VERSION,
    question_glb,
    static_file,
    static_files,
)
from torchsym.teach.questions import object_labels
from torchsym.teach.web import GLB_TYPE

VENDOR = "vendor/three/"
SHIPPED = {
    "LICENSE",
    "README.md",
    "three.module.js",
    "three.core.js",
    "addons/controls/OrbitControls.js",
    "addons/loaders/GLTFLoader.js",
    "addons/utils/BufferGeometryUtils.js",
    "addons/utils/SkeletonUtils.js",
}


def _get(server, path, host=None):
    """GET ``path`` verbatim (no normalisation), with ``host`` as the Host header if given."""
    port = urlsplit(server.url).port
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        conn.putrequest("GET", path, skip_host=True)
        conn.putheader("Host", host or f"127.0.0.1:{port}")
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.getheader("Content-Type"), r.read()
    finally:
        conn.close()


def _materials(doc):
    """Emissive factor of each node's material, by node name."""
    out = {}
    for node in doc["nodes"]:
        (prim,) = doc["meshes"][node["mesh"]]["primitives"]
        out[node["name"]] = doc["materials"][prim["material"]]["emissiveFactor"]
    return out


def test_the_model_is_the_question_on_screen_with_its_arguments_glowing(served):
    server, session = served
    state = json.loads(_get(server, "/api/state")[2])
    q = session.current_question()
    assert state["question"]["model"] == f"/api/model/{q.id}.glb"
    status, ctype, data = _get(server, state["question"]["model"])
    assert status == 200 and ctype == GLB_TYPE
    assert data == question_glb(q)
    doc = glb_json(data)
    glow = _materials(doc)
    scene = q.situation.scene
    assert set(glow) == {TABLE_NODE, *scene.names}
    lit = {name for name, e in glow.items() if e != [0.0, 0.0, 0.0]}
    assert lit == set(q.situation.args) == set(state["question"]["args"])
    assert all(glow[a] == list(HIGHLIGHT_EMISSIVE) for a in lit)
    labels = object_labels(scene)
    for mesh in doc["meshes"]:
        name = mesh["extras"]["object"]
        if name != TABLE_NODE:
            assert mesh["extras"]["label"] == labels[name]

    # once answered, the question is no longer on screen: its model is not found
    session.answer(q.id, "yes")
    status, ctype, body = _get(server, f"/api/model/{q.id}.glb")
    assert status == 404 and ctype == "application/json"
    assert json.loads(body) == {"error": f"question {q.id} is not on screen"}
    nxt = session.current_question()
    status, _, data = _get(server, f"/api/model/{nxt.id}.glb")
    assert status == 200 and data == question_glb(nxt)
    # an undo puts the question back on screen, and its model with it
    session.undo(q.id)
    assert _get(server, f"/api/model/{q.id}.glb")[2] == question_glb(q)


def test_a_foreign_host_gets_neither_model_nor_static_files(served):
    server, session = served
    q = session.current_question()
    for path in (f"/api/model/{q.id}.glb", "/static/vendor/three/three.module.js"):
        assert _get(server, path)[0] == 200
        status, _, body = _get(server, path, host="evil.example")
        assert status == 403, path
        assert "Host" in json.loads(body)["error"]


def test_the_static_files_are_the_shipped_three_js_with_javascript_types(bare_server):
    server = bare_server
    assert set(static_files()) == {VENDOR + f for f in SHIPPED}
    for rel in SHIPPED:
        status, ctype, body = _get(server, STATIC_PREFIX + VENDOR + rel)
        assert status == 200, rel
        want = MIME_TYPES[".js"] if rel.endswith(".js") else "text/plain; charset=utf-8"
        assert ctype == want, rel
        shipped = resources.files("torchsym.teach").joinpath("static", VENDOR, rel)
        assert body == shipped.read_bytes()
    # the version shipped is the one the module says
    core = _get(server, "/static/vendor/three/three.core.js")[2].decode()
    assert re.search(r"const REVISION = '(\d+)'", core).group(1) == THREE_VERSION.split(".")[1]
    # the README's checksums are those of the shipped files (copied unchanged from npm)
    readme = static_file("/static/vendor/three/README.md")[0].decode()
    sums = dict(re.findall(r"^\| `([^`]+)` \| `([0-9a-f]{64})` \|$", readme, re.M))
    assert set(sums) == SHIPPED - {"README.md"}
    for rel, digest in sums.items():
        data = static_file(STATIC_PREFIX + VENDOR + rel)[0]
        assert hashlib.sha256(data).hexdigest() == digest, rel


@pytest.mark.parametrize(
    "path",
    [
        "/static/vendor/three/../../teach.html",
        "/static/vendor/three/addons/../three.module.js",
        "/static/vendor/three/./three.module.js",
        "/static/vendor/three/%2e%2e/%2e%2e/teach.html",
        "/static/vendor/three//three.module.js",
        "/static/vendor/three/",
        "/static/vendor/three/addons",
        "/static/vendor",
        "/static/teach.html",
        "/static/../web.py",
        "/static/vendor/three/three.module.js/",
        "/static/vendor/three/THREE.MODULE.JS",
        "/static//etc/passwd",
        "/static/vendor/three/three.module.js%00.png",
    ],
)
def test_no_path_outside_the_shipped_files_is_served(bare_server, path):
    server = bare_server
    assert static_file(path) is None
    status, ctype, body = _get(server, path)
    assert status == 404 and ctype == "application/json", path
    assert json.loads(body)["error"].startswith("no such page")
