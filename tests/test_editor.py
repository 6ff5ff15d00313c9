"""``facetex edit``: the browser editor, driven by a real headless Chromium, and its HTTP security.

The browser tests need Debian's ``chromium`` and ``chromium-driver`` (``.ci/run``
installs them). Without them they skip with a one-line reason, unless
``FACETEX_REQUIRE_BROWSER=1`` (set by CI), which makes them fail.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import training_templates
from facetex.editor.server import collect_faces, serve
from facetex.io.tem import read_tem

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


def _need_browser():
    if CHROMIUM and DRIVER:
        try:
            import selenium  # noqa: F401
            return
        except ImportError:
            msg = "selenium is not installed (pip install '.[test]')"
    else:
        msg = "no chromium/chromedriver on this machine (apt-get install chromium chromium-driver)"
    if os.environ.get("FACETEX_REQUIRE_BROWSER") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture
def faces(tmp_path, london):
    d = tmp_path / "faces"
    d.mkdir()
    for name in ("001_03", "002_03"):
        for ext in ("jpg", "tem"):
            shutil.copy(london / f"{name}.{ext}", d / f"{name}.{ext}")
    return d


@pytest.fixture
def server(faces):
    s = serve([faces], open_browser=False)
    yield s
    s.shutdown()
    s.server_close()


def _get(server, path, token=True, data=None, headers=None):
    base = f"http://127.0.0.1:{server.server_address[1]}"
    sep = "&" if "?" in path else "?"
    url = base + path + (f"{sep}token={server.token}" if token else "")
    req = urllib.request.Request(url, data=data, headers=headers or {}, method="POST" if data is not None else "GET")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


# --------------------------------------------------------------------------- security over HTTP

def test_the_server_listens_on_loopback_only(server):
    assert server.server_address[0] == "127.0.0.1"


def test_every_request_needs_the_token(server):
    for path in ("/", "/api/faces", "/api/face/0", "/image/0", "/thumb/0", "/static/editor.js"):
        assert _get(server, path, token=False)[0] == 403, path
        assert _get(server, path + "?token=wrong", token=False)[0] == 403, path
    assert _get(server, "/api/faces")[0] == 200
    code, thumb = _get(server, "/thumb/1")
    assert code == 200 and thumb[:2] == b"\xff\xd8"  # a JPEG for the face list


def test_paths_outside_the_faces_are_refused(server, faces):
    for path in ("/../etc/passwd", "/image/../../etc/passwd", "/image/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
                 "//etc/passwd", "/image//etc/passwd", "/image/-1", "/image/99", "/api/face/1e3",
                 "/static/../editor.py", "/static/secret.txt"):
        code, body = _get(server, path)
        assert 400 <= code < 500, (path, code)
        assert b"root:" not in body


def test_a_symlink_out_of_the_folder_is_refused(tmp_path, faces):
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(faces / "001_03.jpg", outside / "x.jpg")
    shutil.copy(faces / "001_03.tem", outside / "x.tem")
    (faces / "linked.jpg").symlink_to(outside / "x.jpg")
    (faces / "linked.tem").symlink_to(outside / "x.tem")
    warnings = []
    found = collect_faces([faces], warn=warnings.append)
    assert [f.image.name for f in found] == ["001_03.jpg", "002_03.jpg"] and "linked.jpg" in warnings[0]
    # A link swapped in after start-up is refused when used.
    s = serve([faces], open_browser=False)
    try:
        tem = faces / "002_03.tem"
        before = (outside / "x.tem").read_bytes()
        tem.unlink()
        tem.symlink_to(outside / "x.tem")
        code, _ = _get(s, "/api/save/1", data=json.dumps({"points": [[0, 0]] * 189}).encode())
        assert code == 403 and (outside / "x.tem").read_bytes() == before
    finally:
        s.shutdown()
        s.server_close()


@pytest.mark.parametrize("headers", [{"Host": "evil.example"}, {"Host": "evil.example:80"},
                                     {"Origin": "http://evil.example"}, {"Origin": "null"},
                                     {"Origin": "http://127.0.0.1:1"}])
def test_a_foreign_host_or_origin_is_refused_and_changes_nothing(server, faces, headers):
    # a page elsewhere that learned the token (DNS rebinding) must not read or save
    before = (faces / "001_03.tem").read_bytes()
    pts = read_tem(faces / "001_03.tem").points.tolist()
    for path, data in (("/api/faces", None), ("/api/save/0", json.dumps({"points": pts}).encode())):
        code, _ = _get(server, path, data=data, headers=headers)
        assert code == 403, (headers, path)
    assert (faces / "001_03.tem").read_bytes() == before and not (faces / "001_03.tem~").exists()
    port = server.server_address[1]
    ok = {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}
    assert _get(server, "/api/faces", headers=ok)[0] == 200


def test_a_point_no_reader_would_accept_is_not_saved(server, faces):
    before = (faces / "001_03.tem").read_bytes()
    pts = read_tem(faces / "001_03.tem").points.tolist()
    pts[5] = [900000.0, 900000.0]
    code, reply = _get(server, "/api/save/0", data=json.dumps({"points": pts}).encode())
    assert code == 422 and b"outside" in reply
    assert (faces / "001_03.tem").read_bytes() == before


def test_a_planted_backup_link_is_replaced_not_written_through(server, faces, tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    (faces / "001_03.tem~").symlink_to(target)
    pts = read_tem(faces / "001_03.tem").points.tolist()
    pts[3] = [pts[3][0] + 1, pts[3][1]]
    code, _ = _get(server, "/api/save/0", data=json.dumps({"points": pts}).encode())
    assert code == 200
    assert target.read_text() == "keep me"
    backup = faces / "001_03.tem~"
    assert not backup.is_symlink() and backup.read_bytes()[:4] == (faces / "001_03.tem").read_bytes()[:4]


@pytest.mark.parametrize("body", [b"not json", b"[1, 2]", b'{"points": 5}', b'{"points": [[1, 2]]}',
                                  json.dumps({"points": [["a", 1]] * 189}).encode(),
                                  json.dumps({"points": [[float("nan"), 1]] * 189}).encode(), b""])
def test_a_malformed_save_is_a_400_and_changes_nothing(server, faces, body):
    before = (faces / "001_03.tem").read_bytes()
    code, reply = _get(server, "/api/save/0", data=body, headers={"Content-Type": "application/json"})
    assert code == 400, reply
    assert "error" in json.loads(reply)
    assert (faces / "001_03.tem").read_bytes() == before and not (faces / "001_03.tem~").exists()


def test_save_over_http_changes_only_the_moved_point_and_keeps_a_backup(server, faces):
    original = (faces / "001_03.tem").read_bytes()
    pts = read_tem(faces / "001_03.tem").points.tolist()
    pts[12] = [pts[12][0] + 3.5, pts[12][1] - 2.25]
    code, _ = _get(server, "/api/save/0", data=json.dumps({"points": pts}).encode())
    assert code == 200
    assert (faces / "001_03.tem~").read_bytes() == original
    before, after = original.decode().splitlines(), (faces / "001_03.tem").read_text().splitlines()
    assert [k for k, (a, b) in enumerate(zip(before, after)) if a != b] == [13]  # row 13 = point 12


# --------------------------------------------------------------------------- the page in a real browser

@pytest.fixture
def browser():
    _need_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000",
              "--force-device-scale-factor=1", "--disable-dev-shm-usage"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_script_timeout(20)
    yield driver
    driver.quit()


def _open(browser, server):
    browser.get(server.url)
    deadline = time.time() + 20
    while time.time() < deadline and browser.execute_script("return document.body.dataset.ready") != "1":
        time.sleep(0.05)
    assert browser.execute_script("return editor.face && editor.face.points.length") == 189


def _drag(browser, image_xy, dx, dy):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = browser.find_element(By.ID, "canvas")
    x, y = browser.execute_script("return editor.imageToScreen(arguments[0], arguments[1])", *map(float, image_xy))
    w, h = canvas.size["width"], canvas.size["height"]
    # W3C actions: offsets from the element's centre, in whole CSS pixels.
    ActionChains(browser).move_to_element_with_offset(canvas, round(x - w / 2), round(y - h / 2)) \
        .click_and_hold().move_by_offset(dx, dy).release().perform()


def _wait_status(browser, text):
    deadline = time.time() + 10
    while time.time() < deadline:
        if text in browser.execute_script("return document.getElementById('status').textContent"):
            return
        time.sleep(0.05)
    raise AssertionError(browser.execute_script("return document.getElementById('status').textContent"))


def test_drag_a_point_save_undo_in_the_browser(server, faces, browser):
    from selenium.webdriver.common.keys import Keys

    _open(browser, server)
    original = (faces / "001_03.tem").read_bytes()
    start = read_tem(faces / "001_03.tem").points
    zoom = 0.5
    browser.execute_script("editor.setView(arguments[0], 20, 10)", zoom)
    _drag(browser, start[12], 15, -7)
    browser.find_element("id", "save").click()
    _wait_status(browser, "saved")
    now = read_tem(faces / "001_03.tem").points
    moved = np.flatnonzero(np.abs(now - start).max(axis=1) > 0)
    assert moved.tolist() == [12]
    assert np.allclose(now[12] - start[12], [15 / zoom, -7 / zoom], atol=1e-6)
    before, after = original.decode().splitlines(), (faces / "001_03.tem").read_text().splitlines()
    assert [k for k, (a, b) in enumerate(zip(before, after)) if a != b] == [13]  # every other byte unchanged
    # Undo restores the point; saving then gives back the original file exactly.
    browser.find_element("tag name", "body").send_keys(Keys.CONTROL, "z")
    assert np.allclose(browser.execute_script("return editor.points[12]"), start[12])
    browser.find_element("tag name", "body").send_keys(Keys.CONTROL, "s")
    _wait_status(browser, "saved")
    deadline = time.time() + 5
    while time.time() < deadline and (faces / "001_03.tem").read_bytes() != original:
        time.sleep(0.05)
    assert (faces / "001_03.tem").read_bytes() == original


def test_refit_the_rest_keeps_the_moved_points(server, faces, browser):
    _open(browser, server)
    start = np.array(browser.execute_script("return editor.points"))
    browser.execute_script("editor.setView(0.6, 0, 0)")
    for i, (dx, dy) in zip((71, 112, 129), ((6, 4), (-5, 3), (0, 9))):  # well apart on screen
        _drag(browser, start[i], dx, dy)
    dragged = np.array(browser.execute_script("return editor.points"))
    assert sorted(browser.execute_script("return [...editor.moved]")) == [71, 112, 129]
    browser.find_element("id", "refit").click()
    _wait_status(browser, "re-fitted")
    after = np.array(browser.execute_script("return editor.points"))
    for i in (71, 112, 129):
        assert np.array_equal(after[i], dragged[i])  # exactly where the user put them
    others = np.setdiff1d(np.arange(189), [71, 112, 129])
    assert (np.hypot(*(after[others] - dragged[others]).T) > 0.5).sum() > 50  # the rest followed


def test_editor_screenshot(tmp_path, browser):
    """The README's screenshot: the shipped prototypes (not the shared data), taken by this browser."""
    d = tmp_path / "demo"
    d.mkdir()
    for name in ("young", "old"):
        for ext in ("png", "tem"):
            shutil.copy(training_templates.path(f"demo/{name}.{ext}"), d / f"{name}.{ext}")
    s = serve([d], open_browser=False)
    try:
        _open(browser, s)
        # A brow selected (yellow), as after a double-click on it.
        browser.execute_script("editor.selected = new Set([71, 72, 73, 74, 75, 76, 83, 84]);"
                               "window.dispatchEvent(new Event('resize'));")
        out = Path(os.environ.get("FACETEX_SCREENSHOT_DIR", tmp_path)) / "editor.png"
        browser.save_screenshot(str(out))
        from facetex.io.images import read_image

        shot = read_image(out)
        assert shot.shape[0] > 500 and shot[:, :, :3].std() > 0.05  # a real page, not a blank one
    finally:
        s.shutdown()
        s.server_close()


# --------------------------------------------------------------------------- delineate's per-point scores

def _scored(faces, unsure=(12, 40)):
    """A delineation.csv beside the faces, as delineate writes it, with two unsure points on 001_03."""
    scores = ["0.010"] * 189
    for i in unsure:
        scores[i] = "0.120"
    (faces / "delineation.csv").write_text(
        "image,face,template,expected_nme,flagged,worst_points,point_scores\n"
        f"001_03.jpg,1,001_03.tem,0.0500,,12;40,{';'.join(scores)}\n")
    future = time.time() + 5  # the table written after the templates, as delineate does
    os.utime(faces / "delineation.csv", (future, future))


def test_the_editor_is_given_delineates_point_scores_until_the_template_changes(faces):
    _scored(faces)
    s = serve([faces], open_browser=False)
    try:
        got = json.loads(_get(s, "/api/face/0")[1])
        assert got["name"] == "001_03.jpg" and len(got["point_scores"]) == 189
        assert [i for i, v in enumerate(got["point_scores"]) if v > 0.05] == [12, 40]
        assert json.loads(_get(s, "/api/face/1")[1])["point_scores"] is None  # not in the table
    finally:
        s.shutdown()
        s.server_close()
    later = time.time() + 60  # the template edited after delineate scored it: its scores no longer apply
    os.utime(faces / "001_03.tem", (later, later))
    s = serve([faces], open_browser=False)
    try:
        assert json.loads(_get(s, "/api/face/0")[1])["point_scores"] is None
    finally:
        s.shutdown()
        s.server_close()


def test_unsure_points_stand_out_in_the_browser(faces, browser):
    _scored(faces)
    s = serve([faces], open_browser=False)
    try:
        _open(browser, s)
        colours = browser.execute_script("return editor.points.map((p, i) => editor.pointColour(i))")
        assert {i for i, c in enumerate(colours) if c != colours[0]} == {12, 40}
        _wait_status(browser, "2 unsure")
    finally:
        s.shutdown()
        s.server_close()
