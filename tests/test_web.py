"""The web page at ``/`` (api/web.py): served with every asset it loads, its plan options
taken from ``PlanOptionsModel``, the scene endpoint's ``frame`` and ``rank``, ``grasp-planner
view``; and in a real browser (Debian's chromium driven by playwright) against a real uvicorn
server: nothing leaves 127.0.0.1, a plan made on the page equals the API's, the 3D view is
drawn, the top-k switcher redraws the hand, an invalid upload shows the service's problem
detail, and the ``view`` command's page shows its plan."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

import httpx
import trimesh
from scipy.spatial import cKDTree

from api.models.options import PlanOptionsModel
from api.store import Store
from api.view import prepare_plan
from api.web import PAGE_FOLDER
from planner.geometry.samples import SAMPLES
from planner.hands.description import load_hand
from tests.test_api import assert_problem, make_client
from tests.test_api_e2e import HOST, ROOT, UVICORN, Server, free_port, wait_ready
from tests.test_api_plans import assert_same_grasp

FAST = {"candidates": 96, "refine": 0, "seed": 3, "time_budget": 20}
BOX_PLAN = {"mesh": "sample:box", "hand": "three-finger", "task": "lift_and_place"}
MUG_PLAN = {"mesh": "sample:mug", "hand": "three-finger", "task": "pour"}
CHROMIUM = "/usr/bin/chromium"
LOADED = 120_000
"""Milliseconds a browser test waits for a plan and its scene at most."""


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("store")) as c:
        yield c


@pytest.fixture(scope="module")
def mug_plan(client):
    """A plan of the mug (its body frame O is not its file's frame M), with several grasps."""
    response = client.post("/v1/plans?wait=true", json={**MUG_PLAN, "options": FAST})
    assert response.status_code == 201, response.text
    record = response.json()
    assert record["found"] and len(record["top"]) >= 2
    return record


def references(html: str) -> list[str]:
    """Every URL an HTML page names in a ``src`` or ``href``."""
    return re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", html)


def module_imports(script: str) -> list[str]:
    """The modules an ES module script imports (``import ... from "URL"``)."""
    return re.findall(r"""^import\s[^;]*?from\s+["']([^"']+)["']""", script, re.MULTILINE)


# --------------------------------------------------------------------------------------------
# the page and its assets (TestClient)
# --------------------------------------------------------------------------------------------


def test_the_root_serves_the_page(client):
    response = client.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    assert '<canvas id="scene"' in response.text and "/static/web/page.js" in response.text
    for path in ("/docs", "/redoc"):  # kept as they were
        assert client.get(path).status_code == 200


def test_every_asset_the_page_references_is_served_here(client):
    html = client.get("/").text
    urls = references(html)
    script = client.get("/static/web/page.js").text
    urls += module_imports(script)
    assert {"/static/web/page.js", "/static/web/page.css", "/static/three/index.js"} <= set(urls)
    for url in urls:
        assert url.startswith("/") and not url.startswith("//"), url  # this service's own
        response = client.get(url)
        assert response.status_code == 200, url
        assert len(response.content) > 100, url
    bundle = client.get("/static/three/index.js").text
    for name in ("THREE", "GLTFLoader", "OrbitControls"):  # what page.js imports from it
        assert re.search(rf"\bas {name}\b|[{{,]{name}[,}}]", bundle.rsplit("export", 1)[-1])
    assert "https://" not in bundle and "http://" not in bundle.replace("http://www.w3.org", "")


def test_the_pages_plan_options_are_plan_options_models():
    script = (PAGE_FOLDER / "page.js").read_text()
    assert 'const OPTIONS_MODEL = "PlanOptionsModel";' in script  # read from /openapi.json
    assert "Object.keys(properties)" in script  # every property of it, none listed here
    assert "const OPTIONS = [" not in script  # no list of them kept in the page
    # the browser test below checks that every field of the model gets its input


def test_the_openapi_schema_gives_the_page_the_models_defaults(client):
    schema = client.get("/openapi.json").json()["components"]["schemas"]["PlanOptionsModel"]
    for name, field in PlanOptionsModel.model_fields.items():
        assert schema["properties"][name].get("default") == field.default, name


def test_meshes_lists_the_samples(client):
    response = client.get("/v1/meshes")
    assert response.status_code == 200
    samples = response.json()["samples"]
    assert [s["id"] for s in samples] == [f"sample:{name}" for name in SAMPLES]
    assert all(s["description"] == SAMPLES[s["id"][7:]].description for s in samples)


# --------------------------------------------------------------------------------------------
# the scene's frame and rank (TestClient)
# --------------------------------------------------------------------------------------------


def scene(client, plan_id: str, **query) -> trimesh.Scene:
    response = client.get(f"/v1/plans/{plan_id}/scene.glb", params=query)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "model/gltf-binary"
    return trimesh.load(io.BytesIO(response.content), file_type="glb")


def node_vertices(glb: trimesh.Scene, name: str) -> np.ndarray:
    """A node's vertices in the scene's frame."""
    transform, geometry = glb.graph[name]
    return trimesh.transform_points(glb.geometry[geometry].vertices, transform)


def spread(V: np.ndarray) -> float:
    """The largest distance of a node's vertices from their mean: the same after a turn."""
    return float(np.linalg.norm(V - V.mean(axis=0), axis=1).max())


def test_the_scene_in_M_is_the_scene_in_O_moved_by_X_MO(client, mug_plan):
    X_MO = np.asarray(mug_plan["X_MO"])
    assert not np.allclose(X_MO, np.eye(4), atol=1e-3)  # the frames differ: not vacuous
    in_O, in_M = scene(client, mug_plan["id"], frame="O"), scene(client, mug_plan["id"], frame="M")
    default = client.get(f"/v1/plans/{mug_plan['id']}/scene.glb").content
    assert default == client.get(f"/v1/plans/{mug_plan['id']}/scene.glb?frame=O").content
    assert sorted(in_O.graph.nodes_geometry) == sorted(in_M.graph.nodes_geometry)
    assert {"object", "palm", "contact[0]", "cone[0]", "approach", "force[0]"} <= set(
        in_O.graph.nodes_geometry
    )
    # capsules, spheres, cones and arrows are built along the drawing frame's axes, a turn
    # about their own axis or centre apart: a capsule's rings of 24 vertices turned about its
    # axis move its farthest vertex from the node's centre by up to r (1 - cos(pi / 24))
    hand = load_hand("three-finger")
    radius = max(
        c.radius for c in (*hand.palm_capsules, *(c for f in hand.fingers for c in f.capsules))
    )
    ring = radius * (1 - np.cos(np.pi / 24))
    for name in in_O.graph.nodes_geometry:
        V_O, V_M = node_vertices(in_O, name), node_vertices(in_M, name)
        moved = V_O @ X_MO[:3, :3].T + X_MO[:3, 3]
        assert len(V_M) == len(moved), name
        # where they are and how large
        np.testing.assert_allclose(V_M.mean(axis=0), moved.mean(axis=0), atol=1e-6, err_msg=name)
        assert spread(V_M) == pytest.approx(spread(V_O), abs=ring + 1e-9), name
        if name == "object":  # the mesh, point for point
            assert cKDTree(V_M).query(moved)[0].max() < 1e-5, name


def test_the_scene_of_another_rank_draws_that_grasp(client, mug_plan):
    plan_id = mug_plan["id"]
    best, second = scene(client, plan_id, frame="M"), scene(client, plan_id, frame="M", rank=1)
    np.testing.assert_allclose(
        node_vertices(best, "object"), node_vertices(second, "object"), atol=1e-6
    )  # the same object, another grasp: its contacts are the plan's top[1]
    points_M = np.array([c["point_M"] for c in mug_plan["top"][1]["contacts"]])
    centres = np.array([node_vertices(second, f"contact[{i}]").mean(axis=0) for i in range(3)])
    np.testing.assert_allclose(centres, points_M, atol=1e-4)
    assert not np.allclose(node_vertices(best, "contact[0]"), node_vertices(second, "contact[0]"))
    png = client.get(f"/v1/plans/{plan_id}/render.png", params={"rank": 1})
    assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
    assert png.content != client.get(f"/v1/plans/{plan_id}/render.png").content


@pytest.mark.parametrize(
    ("query", "detail"),
    [
        ({"rank": 99}, "rank: the plan has"),
        ({"rank": -1}, "rank"),
        ({"frame": "P"}, "frame"),
        ({"rank": "one"}, "rank"),
    ],
)
def test_a_bad_frame_or_rank_is_a_problem(client, mug_plan, query, detail):
    response = client.get(f"/v1/plans/{mug_plan['id']}/scene.glb", params=query)
    assert_problem(response, 422, detail)


def test_a_rank_beyond_the_grasps_names_how_many_there_are(client, mug_plan):
    count = len(mug_plan["top"])
    response = client.get(f"/v1/plans/{mug_plan['id']}/render.png", params={"rank": count})
    assert_problem(response, 422, f"the plan has {count} grasps (0 to {count - 1}), got {count}")


# --------------------------------------------------------------------------------------------
# grasp-planner view
# --------------------------------------------------------------------------------------------


def test_a_saved_plan_is_served_and_drawn(tmp_path, client, mug_plan):
    saved = {k: v for k, v in mug_plan.items() if k not in ("id", "request")}
    with make_client(tmp_path) as other:
        store: Store = other.app.state.store
        plan_id = prepare_plan(store, saved)
        served = other.get(f"/v1/plans/{plan_id}").json()
        assert served["top"] == saved["top"] and served["request"]["mesh"] == "sample:mug"
        glb = other.get(f"/v1/plans/{plan_id}/scene.glb?frame=M&rank=1").content
        assert glb == client.get(f"/v1/plans/{mug_plan['id']}/scene.glb?frame=M&rank=1").content


def test_a_saved_plan_of_a_mesh_file_stores_the_file_as_an_upload(tmp_path):
    from planner.plan import PlanOptions, plan

    path = ROOT / "meshes/box.stl"
    options = {k: v for k, v in FAST.items() if k != "time_budget"}
    saved = plan(str(path), "three-finger", "lift_and_place", PlanOptions(**options)).to_dict()
    assert saved["mesh"] == str(path)  # a file, which the service never reads by its path
    with make_client(tmp_path) as other:
        plan_id = prepare_plan(other.app.state.store, saved)
        served = other.get(f"/v1/plans/{plan_id}").json()
        assert re.fullmatch(r"[0-9a-f]{64}", served["mesh"]) and served["top"] == saved["top"]
        assert other.get(f"/v1/meshes/{served['mesh']}").json()["filename"] == "box.stl"
        glb = other.get(f"/v1/plans/{plan_id}/scene.glb", params={"frame": "M"})
        assert glb.status_code == 200 and glb.content[:4] == b"glTF"


def test_a_saved_plan_with_a_foreign_hand_needs_its_description(tmp_path, mug_plan):
    saved = {**mug_plan, "hand": "someone-elses-hand"}
    with pytest.raises(ValueError, match="not built in; give its description with --hand"):
        prepare_plan(Store(tmp_path / "store"), saved)


def start_view(plan: Path, log: Path) -> tuple[subprocess.Popen, str]:
    """``grasp-planner view PLAN`` in a subprocess, and the URL it printed; with an API key
    in its environment, which view's loopback service does not ask for."""
    process = subprocess.Popen(
        [sys.executable, "-m", "api.cli", "view", str(plan)],
        cwd=ROOT,
        env=os.environ | {"GRASP_PLANNER_API_KEY": "not-for-the-page"},
        stdout=subprocess.PIPE,
        stderr=log.open("wb"),
        text=True,
    )
    line = process.stdout.readline()
    match = re.search(r"http://127\.0\.0\.1:\d+/\?plan=[0-9a-f]{32}", line)
    if match is None:
        process.kill()
        raise AssertionError(f"no URL printed: {line!r}; {log.read_text()}")
    return process, match.group(0)


def stop(process: subprocess.Popen) -> None:
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=10)


@pytest.fixture(scope="module")
def saved_plan(tmp_path_factory, mug_plan) -> Path:
    path = tmp_path_factory.mktemp("saved") / "grasp.json"
    path.write_text(json.dumps({k: v for k, v in mug_plan.items() if k not in ("id", "request")}))
    return path


def test_view_serves_the_saved_plan_on_loopback(tmp_path, saved_plan, mug_plan):
    process, url = start_view(saved_plan, tmp_path / "view.log")
    try:
        assert urlparse(url).hostname == "127.0.0.1"
        page = httpx.get(url, timeout=20)
        assert page.status_code == 200 and '<canvas id="scene"' in page.text
        plan_id = url.rsplit("=", 1)[1]
        served = httpx.get(url.split("/?")[0] + f"/v1/plans/{plan_id}", timeout=20).json()
        assert served["top"][0]["pm"] == mug_plan["top"][0]["pm"]
    finally:
        stop(process)


def test_view_refuses_a_file_that_is_not_a_plan(tmp_path):
    bad = tmp_path / "not-a-plan.json"
    bad.write_text('{"found": false}')
    result = subprocess.run(
        [sys.executable, "-m", "api.cli", "view", str(bad)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "holds no found grasp" in result.stderr


# --------------------------------------------------------------------------------------------
# in a real browser
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    playwright = pytest.importorskip("playwright.sync_api")
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"no {CHROMIUM} (apt-get install chromium; .ci/run does)")
    with playwright.sync_playwright() as p:
        launched = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
        )
        yield launched
        launched.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("web-server")
    with Server(folder / "store", folder / "server.log") as running:
        yield running


class Page:
    """A browser tab on the service's page, with every URL it requested."""

    def __init__(self, browser, url: str):
        self.tab = browser.new_page(viewport={"width": 1280, "height": 1000})
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.tab.on("request", lambda request: self.requests.append(request.url))
        self.tab.on("pageerror", lambda error: self.errors.append(str(error)))
        self.tab.goto(url)
        self.tab.wait_for_selector("body[data-ready=true]", timeout=60_000)

    def choose(self, request: dict, options: dict) -> None:
        for field in ("mesh", "hand", "task"):
            self.tab.select_option(f"#{field}", request[field])
        for name, value in options.items():
            selector = f"#option-{name}"
            if (
                isinstance(value, str)
                and self.tab.eval_on_selector(selector, "e => e.tagName") == "SELECT"
            ):
                self.tab.select_option(selector, value)
            else:
                self.tab.fill(selector, str(value))

    def wait_scene(self, part: str) -> str:
        """Wait until the view has drawn a scene whose URL contains ``part``; the URL."""
        self.tab.wait_for_function(
            "part => (document.getElementById('scene').dataset.loaded || '').includes(part)",
            arg=part,
            timeout=LOADED,
        )
        return self.tab.eval_on_selector("#scene", "e => e.dataset.loaded")

    def canvas(self) -> np.ndarray:
        """The 3D view's pixels (RGB)."""
        import matplotlib.image

        png = self.tab.locator("#scene").screenshot()
        return matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]


def keep_screenshot(page: Page, name: str) -> None:
    """With GRASP_PLANNER_SCREENSHOTS=FOLDER (docs/), the whole page is kept there, in 256
    colours (a small file for the repository)."""
    folder = os.environ.get("GRASP_PLANNER_SCREENSHOTS")
    if folder:
        from PIL import Image

        shot = Image.open(io.BytesIO(page.tab.screenshot(full_page=True))).convert("RGB")
        small = shot.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
        small.save(Path(folder) / name, optimize=True)


@pytest.fixture(scope="module")
def planned(browser, server, pytestconfig):
    """A page on which a verified plan of the box was made; the empty view seen first."""
    start = time.perf_counter()
    page = Page(browser, server.url + "/")
    empty = page.canvas()
    page.choose(BOX_PLAN, {**FAST, "verify": "strict"})
    page.tab.click("#plan-button")
    url = page.wait_scene("rank=0")
    seconds = time.perf_counter() - start
    capture = pytestconfig.pluginmanager.getplugin("capturemanager")
    with capture.global_and_fixture_disabled():  # in the test output, whatever -s says
        print(f"\nweb page: open / -> a grasp of sample:box drawn: {seconds:.2f} s")
    keep_screenshot(page, "web-page-verified.png")
    yield page, empty, url
    page.tab.close()


def test_the_page_loads_nothing_from_beyond_loopback(planned):
    page, _, _ = planned
    assert any(u.endswith("/static/three/index.js") for u in page.requests)  # it did load
    assert any("/scene.glb" in u for u in page.requests)
    hosts = {urlparse(u).hostname for u in page.requests}
    assert hosts == {HOST}, page.requests
    assert page.errors == []


def test_a_plan_from_the_page_equals_the_apis(planned, server):
    page, _, _ = planned
    record = page.tab.evaluate("window.graspPage.record")
    assert record["request"]["options"] == {**record["request"]["options"], **FAST}
    body = {**BOX_PLAN, "options": {**FAST, "verify": "strict"}}
    expected = httpx.post(server.url + "/v1/plans?wait=true", json=body, timeout=120).json()
    assert record["request"] == expected["request"]
    assert not record["budget_exhausted"] and not expected["budget_exhausted"]
    assert len(record["top"]) == len(expected["top"])
    for served, api in zip(record["top"], expected["top"], strict=True):
        assert_same_grasp(served, api)
    pm = record["top"][0]["pm"]
    assert f"PM\t{pm:.4g}" in page.tab.inner_text("#measures")  # the table shows 4 digits


def test_the_verified_plan_shows_the_verdict_per_direction(planned):
    page, _, _ = planned
    record = page.tab.evaluate("window.graspPage.record")
    directions = record["top"][0]["taking"]["verification"]["directions"]
    rows = page.tab.locator("#verdict tr").all_inner_texts()[1:]
    assert len(rows) == len(directions) == 6
    for row, direction in zip(rows, directions, strict=True):
        assert row.split("\t")[:2] == [
            direction["direction"],
            "held" if direction["held"] else "slipped",
        ]
    assert "protocol strict" in page.tab.inner_text("#verification")


def test_the_3d_view_is_drawn(planned):
    page, empty, _ = planned
    drawn = page.canvas()
    assert empty.std() < 0.01  # the empty view: its background alone
    assert drawn.std() > 0.05  # the object, the hand, the contacts
    assert np.abs(drawn - empty).mean() > 0.01


def test_the_downloads_are_the_plans(planned, server):
    page, _, _ = planned
    links = page.tab.eval_on_selector_all("#downloads a", "as => as.map(a => a.href)")
    assert len(links) == 4 and all(urlparse(u).hostname == HOST for u in links)
    record = page.tab.evaluate("window.graspPage.record")
    assert httpx.get(links[0], timeout=20).json()["top"] == record["top"]
    assert httpx.get(links[1], timeout=60).content[:4] == b"glTF"
    assert httpx.get(links[2], timeout=60).content.startswith(b"\x89PNG")
    k = min(len(record["top"]), 12)
    assert k >= 2 and links[3].endswith(f"/v1/plans/{record['id']}/render.png?grid={k}")
    grid, one = png_size(httpx.get(links[3], timeout=120)), png_size(httpx.get(links[2]))
    assert grid[0] > one[0]  # K panels side by side: wider than the one grasp's picture
    texts = page.tab.eval_on_selector_all("#downloads a", "as => as.map(a => a.textContent)")
    assert texts[3] == f"top-{k} grid PNG"


def png_size(response: httpx.Response) -> tuple[int, int]:
    """(width, height) of a PNG answer, read from its IHDR chunk."""
    assert response.status_code == 200 and response.content.startswith(b"\x89PNG")
    return (
        int.from_bytes(response.content[16:20], "big"),
        int.from_bytes(response.content[20:24], "big"),
    )


SCENE_OBJECT = """name => {
  const scene = window.graspPage.viewer.scene;
  scene.updateMatrixWorld(true);
  const o = scene.getObjectByName(name);
  if (!o) return null;
  const e = o.matrixWorld.elements; // column-major
  const R = [[e[0], e[4], e[8]], [e[1], e[5], e[9]], [e[2], e[6], e[10]]];
  const positions = o.geometry ? Array.from(o.geometry.attributes.position.array) : [];
  return { position: [e[12], e[13], e[14]], R, userData: o.userData, visible: o.visible,
    positions, coneY: o.cone ? o.cone.position.y : null };
}"""


def scene_object(page: Page, name: str) -> dict | None:
    """A named object of the page's three.js scene: its world matrix (position, 3x3 R with
    the scale in its columns), its userData and its geometry's positions."""
    return page.tab.evaluate(SCENE_OBJECT, name)


def test_the_3d_view_draws_the_task_ellipsoid_at_the_centre_of_mass(planned):
    page, _, _ = planned
    record = page.tab.evaluate("window.graspPage.record")
    entry = page.tab.evaluate("window.graspPage.tasks['lift_and_place'].entry")
    ellipsoid = scene_object(page, "task-ellipsoid")
    assert ellipsoid is not None and ellipsoid["visible"]
    per_newton = ellipsoid["userData"]["metresPerNewton"]
    R = np.array(ellipsoid["R"])
    radii = np.linalg.norm(R, axis=0) / per_newton  # the columns: semi-axes, in newtons
    np.testing.assert_allclose(radii, entry["wrench"]["radii"][:3], rtol=1e-6)
    np.testing.assert_allclose(R / np.linalg.norm(R, axis=0), np.eye(3), atol=1e-9)  # M's axes
    X_MO = np.array(record["X_MO"])
    np.testing.assert_allclose(ellipsoid["position"], X_MO[:3, 3], atol=1e-9)  # the COM in M
    arrow = scene_object(page, "task-centre")  # the centre c: the weight, held upwards
    weight = record["mass"] * entry["wrench"]["gravity"].get("acceleration", 9.81)
    assert arrow["coneY"] / per_newton == pytest.approx(weight, rel=1e-6)
    np.testing.assert_allclose(np.array(arrow["R"])[:, 1], [0, 0, 1], atol=1e-9)
    legend = page.tab.inner_text("#task-legend")
    assert "Task ellipsoid" in legend and "lift_and_place" in legend
    assert f"1 N = {1000 * per_newton:.3g} mm" in legend and "2, 2, 3 N" in legend


def test_the_task_ellipsoid_in_the_body_frame_is_turned_by_R_OM(planned):
    page, _, _ = planned
    record = page.tab.evaluate("window.graspPage.record")
    page.tab.select_option("#frame", "O")
    try:
        page.wait_scene("frame=O")
        ellipsoid = scene_object(page, "task-ellipsoid")
        R = np.array(ellipsoid["R"])
        R_MO = np.array(record["X_MO"])[:3, :3]
        np.testing.assert_allclose(R / np.linalg.norm(R, axis=0), R_MO.T, atol=1e-9)
        np.testing.assert_allclose(ellipsoid["position"], 0.0, atol=1e-12)  # O: at the COM
    finally:
        page.tab.select_option("#frame", "M")
        page.wait_scene("frame=M")


def test_a_task_in_the_principal_axes_is_turned_by_R_MO(browser, server, planned):
    """An inline task entry in ``principal_axes`` (the body frame O's axes): in M its
    ellipsoid is turned by R_MO (the plan's record as the API gives it, its task swapped for
    that entry by the browser's routing; the scene is the server's)."""
    record = planned[0].tab.evaluate("window.graspPage.record")
    entry = {**planned[0].tab.evaluate("window.graspPage.tasks['lift_and_place'].entry")}
    entry |= {"frame": "principal_axes", "wrench": {"radii": [1, 2, 4, 0.1, 0.1, 0.1]}}
    swapped = {**record, "request": {**record["request"], "task": entry}}
    page = Page(browser, server.url + "/")
    page.tab.route(f"**/v1/plans/{record['id']}", lambda route: route.fulfill(json=swapped))
    page.tab.goto(server.url + f"/?plan={record['id']}")
    page.tab.wait_for_selector("body[data-ready=true]", timeout=60_000)
    page.wait_scene("rank=0")
    ellipsoid = scene_object(page, "task-ellipsoid")
    R = np.array(ellipsoid["R"])
    per_newton = ellipsoid["userData"]["metresPerNewton"]
    np.testing.assert_allclose(np.linalg.norm(R, axis=0) / per_newton, [1, 2, 4], rtol=1e-6)
    X_MO = np.array(record["X_MO"])
    np.testing.assert_allclose(R / np.linalg.norm(R, axis=0), X_MO[:3, :3], atol=1e-9)
    np.testing.assert_allclose(ellipsoid["position"], X_MO[:3, 3], atol=1e-9)
    assert scene_object(page, "task-centre") is None  # no gravity block: centred at 0
    page.tab.close()


def test_the_task_is_described_in_words(planned):
    page, _, _ = planned
    words = page.tab.inner_text("#task-ellipsoids")
    assert "Wrench ellipsoid A" in words and "Twist ellipsoid B" in words
    assert "f_x 2 N, f_y 2 N, f_z 3 N, m_x 0.2 N m, m_y 0.2 N m, m_z 0.05 N m" in words
    assert "v_x 0.02 m/s" in words and "w_z 0.1 rad/s" in words
    assert "the weight" in words and "(0, 0, -1)" in words
    assert "the mesh file's axes at the object's centre of mass" in words
    assert "\N{GREEK SMALL LETTER GAMMA} = 0.25" in words
    page.tab.select_option("#task", "planar_unit")  # planar: three components each
    try:
        words = page.tab.inner_text("#task-ellipsoids")
        assert "f_x 1 N, f_y 1 N, m_z 1 N m" in words and "w_z 1 rad/s" in words
    finally:
        page.tab.select_option("#task", BOX_PLAN["task"])


def test_the_narrowed_friction_cones_and_the_approach_are_drawn(planned):
    page, _, _ = planned
    record = page.tab.evaluate("window.graspPage.record")
    grasp = record["top"][0]
    names = page.tab.evaluate(
        "() => { const n = []; window.graspPage.viewer.scene.traverse(o => n.push(o.name)); "
        "return n; }"
    )
    cones = sorted(n for n in names if re.fullmatch(r"cone\d+", n))  # cone[i], as three names it
    assert len(cones) == len(grasp["contacts"])
    for i, contact in enumerate(grasp["contacts"]):
        cone = scene_object(page, f"cone{i}")
        V = np.array(cone["positions"]).reshape(-1, 3)
        apex, ring, base = V[0], V[1:-1], V[-1]
        np.testing.assert_allclose(apex, contact["point_M"], atol=1e-6)
        height = np.linalg.norm(base - apex)
        radius = np.linalg.norm(ring - base, axis=1).max()  # the circumscribed ring
        # inscribed polygon of the cone of half-angle atan(mu_e): mu_e, not the nominal mu_0
        assert radius / height == pytest.approx(contact["mu_e"], rel=1e-4)
    assert "approach" in names and scene_object(page, "approach")["visible"]
    legend = page.tab.inner_text("#legend")
    assert "friction cones, narrowed" in legend and "approach" in legend


def test_the_page_offers_every_plan_option_of_the_api(browser, server):
    page = Page(browser, server.url + "/")
    shown = page.tab.eval_on_selector_all(
        "#options input, #options select", "es => es.map(e => e.id)"
    )
    assert shown == [f"option-{name}" for name in PlanOptionsModel.model_fields]
    sent = {}

    def refuse(route):
        sent.update(route.request.post_data_json)
        route.fulfill(status=422, json={"detail": "seen"}, content_type="application/json")

    page.tab.route("**/v1/plans", refuse)
    chosen = {"contact_model": "soft", "mu_torsion": 0.004, "cone_edges": 6,
              "clearance": 0.001, "mass": 0.4, "fingers": "thumb,finger1",
              "verify": "strict+dexgraspbench,dexgraspbench"}  # fmt: skip
    # the free-text options are text boxes offering the schema's examples
    for name in ("verify", "fingers"):
        selector = f"#option-{name}"
        assert page.tab.eval_on_selector(selector, "e => e.type") == "text"
        offered = page.tab.eval_on_selector_all(
            f"#examples-{name} option", "os => os.map(o => o.value)"
        )
        assert offered == PlanOptionsModel.model_json_schema()["properties"][name]["examples"]
    page.choose(BOX_PLAN, {**FAST, **chosen})
    page.tab.click("#plan-button")
    page.tab.wait_for_function("document.getElementById('error').textContent === 'seen'")
    assert sent["options"] == {**sent["options"], **FAST, **chosen}
    from api.models.plans import PlanRequest

    PlanRequest.model_validate(sent)  # what the API takes
    page.tab.close()


def test_a_plan_cancelled_from_the_page_is_cancelled(browser, server):
    page = Page(browser, server.url + "/")
    long = {"candidates": 4000, "refine": 4, "seed": 5, "time_budget": 30}
    page.choose(MUG_PLAN, long)
    assert page.tab.is_hidden("#cancel-button")
    page.tab.click("#plan-button")
    page.tab.wait_for_function(
        "document.getElementById('status').textContent.startsWith('running')", timeout=LOADED
    )
    page.tab.click("#cancel-button")
    page.tab.wait_for_function(
        "document.getElementById('status').textContent.startsWith('cancelled')", timeout=LOADED
    )
    assert page.tab.is_hidden("#cancel-button") and page.tab.inner_text("#error") == ""
    (line,) = [
        p
        for p in httpx.get(server.url + "/v1/plans", timeout=20).json()["plans"]
        if p["status"] == "cancelled"
    ]
    status = httpx.get(server.url + f"/v1/plans/{line['id']}", timeout=20).json()
    assert status["status"] == "cancelled" and status["finished"] is not None
    assert page.tab.evaluate("window.graspPage.record") is None  # nothing drawn
    page.tab.close()


def test_the_top_k_switcher_redraws_the_hand(planned):
    page, _, first_url = planned
    before = page.canvas()
    page.tab.click("#rank-1")
    second_url = page.wait_scene("rank=1")
    after = page.canvas()
    assert first_url != second_url
    assert np.abs(after - before).mean() > 0.001  # another grasp drawn
    assert "current" in page.tab.get_attribute("#rank-1", "class")
    page.tab.click("#rank-0")
    page.wait_scene("rank=0")


def answer_202(page: Page, record: dict, last: dict) -> dict:
    """Make the page's ``POST /v1/plans`` answer 202 and its polls answer progress until the
    test says so (``flags["finish"] = True``), then ``last``: the API as issue 17 changes it."""
    flags = {"finish": False, "polls": 0}
    location = f"/v1/plans/{record['id']}"
    progress = {"stage": "refine", "done": 1, "total": 3}

    def post(route):
        queued = {"id": record["id"], "status": "queued", "progress": None}
        route.fulfill(status=202, json=queued, headers={"Location": location})

    def poll(route):
        flags["polls"] += 1
        running = {"id": record["id"], "status": "running", "progress": progress}
        route.fulfill(status=200, json=last if flags["finish"] else running)

    page.tab.route("**/v1/plans", post)
    page.tab.route(f"**{location}", poll)
    return flags


@pytest.mark.parametrize("outcome", ["done", "failed"])
def test_a_plan_answered_202_is_polled_until_it_ends(browser, server, planned, outcome):
    record = planned[0].tab.evaluate("window.graspPage.record")
    last = (
        {**record, "status": "done", "progress": None}
        if outcome == "done"
        else {"id": record["id"], "status": "failed", "error": "the planner failed: no memory"}
    )
    page = Page(browser, server.url + "/")
    flags = answer_202(page, record, last)
    page.choose(BOX_PLAN, FAST)
    page.tab.click("#plan-button")
    page.tab.wait_for_function(
        "document.getElementById('status').textContent === 'running: refine 1/3'"
    )
    flags["finish"] = True
    if outcome == "done":
        page.wait_scene(f"/v1/plans/{record['id']}/scene.glb")
        assert page.tab.evaluate("window.graspPage.record")["top"] == record["top"]
    else:
        page.tab.wait_for_function("document.getElementById('error').textContent.length > 0")
        assert page.tab.inner_text("#error") == last["error"]
    assert flags["polls"] >= 2
    page.tab.close()


@pytest.mark.slow  # a browser test beyond the core ones (README)
@pytest.mark.parametrize(("unit", "scale"), [("m", 1.0), ("mm", 0.001)])
def test_an_upload_with_its_unit_becomes_the_mesh_to_plan(browser, server, unit, scale):
    from api.routers.meshes import mesh_id

    content = (ROOT / "meshes/box.stl").read_bytes()
    page = Page(browser, server.url + "/")
    page.tab.set_input_files(
        "#mesh-file", files=[{"name": "box.stl", "mimeType": "model/stl", "buffer": content}]
    )
    page.tab.select_option("#unit", label=unit)
    page.tab.click("#upload-button")
    page.tab.wait_for_function("document.getElementById('status').textContent.includes('box')")
    chosen = page.tab.eval_on_selector("#mesh", "e => e.value")
    assert chosen == mesh_id(content, "stl", scale)  # the service's id of that file and scale
    stored = httpx.get(server.url + f"/v1/meshes/{chosen}", timeout=20).json()
    assert stored["scale"] == scale and stored["filename"] == "box.stl"
    assert page.tab.inner_text("#error") == ""
    page.tab.close()


def test_an_invalid_upload_shows_the_services_problem_detail(browser, server):
    page = Page(browser, server.url + "/")
    content = b"solid nothing\nendsolid nothing\n"
    page.tab.set_input_files(
        "#mesh-file", files=[{"name": "broken.stl", "mimeType": "model/stl", "buffer": content}]
    )
    page.tab.click("#upload-button")
    page.tab.wait_for_function("document.getElementById('error').textContent.length > 0")
    shown = page.tab.inner_text("#error")
    answer = httpx.post(
        server.url + "/v1/meshes", files={"file": ("broken.stl", content)}, data={"scale": "1"}
    )
    assert answer.status_code == 422
    assert shown == answer.json()["detail"] and shown
    page.tab.close()


@pytest.mark.slow  # a browser test beyond the core ones (README)
def test_the_page_lists_the_batch_jobs_with_their_progress(browser, server):
    manifest = {"defaults": {"options": {"candidates": 32, "refine": 0}}, "items": [BOX_PLAN]}
    created = httpx.post(server.url + "/v1/jobs", json=manifest, timeout=30)
    assert created.status_code == 201, created.text
    job_id = created.json()["id"]
    page = Page(browser, server.url + "/")
    page.tab.wait_for_function(
        "id => document.getElementById('jobs-table').textContent.includes(id)",
        arg=job_id[:8],
        timeout=30_000,
    )
    row = page.tab.locator("#jobs-table tr", has_text=job_id[:8]).inner_text().split("\t")
    job = httpx.get(server.url + f"/v1/jobs/{job_id}", timeout=20).json()
    assert row[0] == job_id[:8] and row[1] in {"queued", "running", "done"}
    assert row[2].endswith(f"/{job['total']}") and row[5].endswith("%")
    page.tab.close()


API_KEY = "a-key-for-the-page"


@pytest.fixture
def keyed_server(tmp_path):
    """A real server that wants ``X-API-Key: API_KEY``; its URL."""
    port = free_port()
    url = f"http://{HOST}:{port}"
    env = os.environ | {
        "GRASP_PLANNER_STORAGE_DIR": str(tmp_path / "store"),
        "GRASP_PLANNER_API_KEY": API_KEY,
    }
    command = [*UVICORN, "--host", HOST, "--port", str(port), "--log-level", "warning"]
    with (tmp_path / "server.log").open("wb") as log:
        process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=log)
        try:
            wait_ready(process, url)
            yield url
        finally:
            stop(process)


@pytest.mark.slow  # a browser test beyond the core ones (README)
def test_with_the_servers_api_key_the_page_plans_and_draws(browser, keyed_server):
    page = Page(browser, keyed_server + "/")
    assert "X-API-Key" in page.tab.inner_text("#error")  # the service's 401, shown
    page.tab.fill("#api-key", API_KEY)
    page.tab.press("#api-key", "Enter")
    page.tab.wait_for_function("document.getElementById('hand').options.length > 0")
    assert page.tab.inner_text("#error") == ""
    page.choose(BOX_PLAN, FAST)
    page.tab.click("#plan-button")
    page.wait_scene("rank=0")  # the GLB fetched with the key too
    record = page.tab.evaluate("window.graspPage.record")
    with page.tab.expect_download() as download:
        page.tab.click("#downloads a >> nth=0")
    assert json.loads(Path(download.value.path()).read_text())["top"] == record["top"]
    page.tab.close()


@pytest.mark.slow  # a browser test beyond the core ones (README)
def test_the_view_commands_page_shows_its_plan(browser, tmp_path, saved_plan, mug_plan):
    process, url = start_view(saved_plan, tmp_path / "view.log")
    try:
        page = Page(browser, url)
        page.wait_scene("rank=0")
        record = page.tab.evaluate("window.graspPage.record")
        assert record["top"] == mug_plan["top"]
        shown = {f: page.tab.eval_on_selector(f"#{f}", "e => e.value") for f in MUG_PLAN}
        assert shown == MUG_PLAN  # the form as the plan was made
        assert page.tab.eval_on_selector("#option-seed", "e => e.value") == str(FAST["seed"])
        assert {urlparse(u).hostname for u in page.requests} == {HOST}
        keep_screenshot(page, "web-page.png")
        page.tab.close()
    finally:
        stop(process)
