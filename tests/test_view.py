"""The interactive view: what the page embeds (parsed back here), that it is
whole offline, and, where Chromium is installed, what a real browser draws."""
import base64
import html
import json
import re
import shutil
import subprocess
import tempfile

import numpy as np
import pytest
import trimesh

import objao
from objao.errors import InvalidMeshError, InvalidOptionError


def embedded(page):
    """The data block of a view's page, its arrays decoded."""
    match = re.search(r'<script type="application/json" id="objao-data">(.*?)</script>', page,
                      re.S)
    data = json.loads(match.group(1).replace("<\\/", "</"))
    decode = {"positions": "<f4", "indices": "<u4", "colors": "u1", "normals": "i1"}
    for key, dtype in decode.items():
        data[key] = np.frombuffer(base64.b64decode(data[key]), dtype).reshape(-1, 3)
    return data


def test_view_embeds_the_mesh_and_grey_ao():
    m = trimesh.creation.icosphere(subdivisions=2)
    ao = np.linspace(0.0, 1.0, len(m.vertices))
    view = objao.show(m, ao)
    data = embedded(view.html)
    np.testing.assert_array_equal(data["positions"], np.asarray(m.vertices, np.float32))
    np.testing.assert_array_equal(data["indices"], m.faces)
    # grey AO, as save_ao writes it: 0 black, 1 white, rounded to 8 bits
    grey = np.round(ao * 255).astype(np.uint8)
    np.testing.assert_array_equal(data["colors"], np.column_stack([grey, grey, grey]))
    assert data["colors"][0].tolist() == [0, 0, 0] and data["colors"][-1].tolist() == [255] * 3
    np.testing.assert_array_equal(view.colors, data["colors"])
    # unit normals to 1/127
    n = data["normals"] / 127.0
    np.testing.assert_allclose(n, objao.vertex_normals(m.vertices, m.faces), atol=0.5 / 127)


def test_view_with_a_colormap_and_its_range():
    import matplotlib

    m = trimesh.creation.icosphere(subdivisions=1)
    values = np.linspace(-0.2, 0.3, len(m.vertices))
    view = objao.show(m, values, colormap="coolwarm", vmin=-0.1, vmax=0.1)
    data = embedded(view.html)
    # matplotlib's colours of the values scaled to [vmin, vmax], clipped outside
    cmap = matplotlib.colormaps["coolwarm"]
    expected = np.round(np.asarray(cmap(np.clip((values + 0.1) / 0.2, 0, 1)))[:, :3] * 255)
    np.testing.assert_array_equal(data["colors"], expected.astype(np.uint8))
    assert 'id="legend"' in view.html and "-0.1" in view.html
    # the default range is the values' own
    auto = embedded(objao.show(m, values, colormap="viridis").html)["colors"]
    ends = np.round(np.asarray(matplotlib.colormaps["viridis"]([0.0, 1.0]))[:, :3] * 255)
    np.testing.assert_array_equal(auto[[0, -1]], ends.astype(np.uint8))


def test_view_is_whole_offline_and_shows_in_a_notebook(tmp_path):
    m = trimesh.creation.box()
    view = objao.show(m)  # the AO computed when none is given
    data = embedded(view.html)
    assert data["colors"].min() > 240  # a lone convex box is open everywhere
    # nothing is fetched: no script, style or image from elsewhere
    assert not re.search(r"(src|href)\s*=", view.html)
    assert "http://" not in view.html and "https://" not in view.html
    frame = view._repr_html_()
    assert frame.startswith("<iframe srcdoc=") and 'height="480"' in frame
    srcdoc = re.search(r'srcdoc="(.*?)" width', frame, re.S).group(1)
    assert html.unescape(srcdoc) == view.html
    path = view.save(tmp_path / "box.html")
    assert (tmp_path / "box.html").read_text(encoding="utf-8") == view.html
    assert path == str(tmp_path / "box.html")


@pytest.mark.parametrize("call, exc, words", [
    (lambda m: objao.show(m, np.zeros(3)), InvalidMeshError, "shape"),
    (lambda m: objao.show(m, np.full(len(m.vertices), np.nan)), InvalidMeshError, "NaN"),
    (lambda m: objao.show(m, np.zeros(len(m.vertices)), colormap="nope"), InvalidOptionError,
     "unknown colormap"),
    (lambda m: objao.show(m, np.zeros(len(m.vertices)), vmin=0), InvalidOptionError,
     "colormap"),
    (lambda m: objao.show(m, np.zeros(len(m.vertices)), colormap="gray", vmin=1, vmax=0),
     InvalidOptionError, "range"),
    (lambda m: objao.show(m, np.zeros(len(m.vertices)), up="x"), InvalidOptionError, "up"),
    (lambda m: objao.show(m, np.zeros(len(m.vertices)), height=10), InvalidOptionError,
     "height"),
])
def test_bad_view_input(call, exc, words):
    with pytest.raises(exc, match=words):
        call(trimesh.creation.box())


def _screenshot(page, tmp_path, name):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium is not installed: the page is not drawn by a browser here")
    (tmp_path / f"{name}.html").write_text(page, encoding="utf-8")
    png = tmp_path / f"{name}.png"
    profile = tempfile.mkdtemp(dir=tmp_path)
    r = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                        "--enable-unsafe-swiftshader", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync", "--no-first-run",
                        f"--user-data-dir={profile}", "--window-size=400,300",
                        "--virtual-time-budget=5000", f"--screenshot={png}",
                        (tmp_path / f"{name}.html").as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert png.exists(), r.stderr[-2000:]
    from matplotlib.image import imread
    return np.round(imread(png)[..., :3] * 255).astype(int)


def test_a_browser_draws_the_colours(tmp_path):
    """Chromium (headless, software WebGL) draws the page: the mesh's pixels
    are its vertex colours exactly (unlit), the rest is the white page."""
    m = trimesh.creation.icosphere(subdivisions=3)
    img = _screenshot(objao.show(m, np.full(len(m.vertices), 0.5)).html, tmp_path, "grey")
    centre = img[img.shape[0] // 2 - 5:img.shape[0] // 2 + 5,
                 img.shape[1] // 2 - 5:img.shape[1] // 2 + 5]
    assert (centre == 128).all(), np.unique(centre)  # round(0.5 * 255)
    assert (img[2, 2] == 255).all()
    # a colormap: the same sphere at the colormap's low end
    import matplotlib
    blue = np.round(np.asarray(matplotlib.colormaps["coolwarm"](0.0))[:3] * 255).astype(int)
    img = _screenshot(objao.show(m, np.zeros(len(m.vertices)), colormap="coolwarm", vmin=0,
                                 vmax=1).html, tmp_path, "map")
    centre = img[img.shape[0] // 2, img.shape[1] // 2]
    np.testing.assert_array_equal(centre, blue)
    # and with the head light on, the middle (facing the camera) is brightest
    img = _screenshot(objao.show(m, np.ones(len(m.vertices)), lighting=True).html, tmp_path,
                      "lit")
    row = img[img.shape[0] // 2, :, 0]
    inside = np.flatnonzero(row < 255)
    assert len(inside) > 50
    assert row[inside[len(inside) // 2]] > row[inside[3]] + 40
