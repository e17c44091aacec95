"""An interactive 3D view of a mesh and its AO, for notebooks and browsers.

:func:`show` builds one self-contained HTML page: the mesh and its vertex
colours embedded as base64 arrays, drawn by a few hundred lines of inline
WebGL written for it. Nothing is fetched from a network (it works offline,
and in a notebook saved and opened years later), no widget or server is
needed, and no GPU on the machine that runs Python. In Jupyter the returned
:class:`View` shows itself in an ``<iframe srcdoc>``; :meth:`View.save` writes
the page as a standalone ``.html`` file.

The colours are exactly what is asked: grey AO (as :func:`objao.save_ao`
writes it) or a matplotlib colormap over ``[vmin, vmax]``, drawn unlit so that
a pixel's colour is its vertex colour; a head light can be switched on in the
page (``L``) to read the shape.
"""
import base64
import html
import json
import os

import numpy as np

from .assets.common import grey
from .errors import InvalidMeshError, InvalidOptionError
from .geometry import as_vertices_faces, vertex_normals

__all__ = ["show", "View"]

# at or above this many vertices a view is still built, but it is heavy in a
# notebook (about 40 bytes per vertex and triangle pair)
_LARGE = 2_000_000


class View:
    """An interactive view built by :func:`show`.

    Attributes
    ----------
    html : str
        The standalone page.
    colors : (V, 3) uint8
        The vertex colours it draws.
    height : int
        Pixels of the notebook frame.
    """

    def __init__(self, page, colors, height):
        self.html = page
        self.colors = colors
        self.height = height

    def _repr_html_(self):
        # an iframe keeps the page's script and styles apart from the notebook's
        return (f'<iframe srcdoc="{html.escape(self.html, quote=True)}" width="100%" '
                f'height="{self.height}" style="border:1px solid #ddd" '
                f'title="objao 3D view"></iframe>')

    def save(self, path):
        """Write the page to ``path`` (``.html``), atomically."""
        from .assets.common import write_bytes

        path = os.fspath(path)
        write_bytes(path, self.html.encode("utf-8"))
        return path

    def __repr__(self):
        return f"View({len(self.colors)} vertices)"


def _b64(array):
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


def _colormap(colormap):
    import matplotlib

    if isinstance(colormap, str):
        try:
            return matplotlib.colormaps[colormap]
        except KeyError:
            raise InvalidOptionError(f"unknown colormap {colormap!r} (a matplotlib colormap "
                                     "name, or a Colormap)") from None
    if not callable(colormap):
        raise InvalidOptionError(f"colormap must be a matplotlib colormap or its name, got "
                                 f"{type(colormap).__name__}")
    return colormap


def vertex_colors(values, colormap=None, vmin=None, vmax=None):
    """The (V, 3) uint8 colours :func:`show` draws for ``values``, and the
    (vmin, vmax) they span (None without a colormap)."""
    values = np.asarray(values, dtype=np.float64)
    if colormap is None:
        if vmin is not None or vmax is not None:
            raise InvalidOptionError("vmin and vmax go with a colormap (grey AO spans 0 to 1)")
        return grey(values)[:, :3], None
    cmap = _colormap(colormap)
    lo = float(values.min()) if vmin is None else float(vmin)
    hi = float(values.max()) if vmax is None else float(vmax)
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
        raise InvalidOptionError(f"vmin {lo} and vmax {hi} do not make a range")
    t = np.clip((values - lo) / (hi - lo), 0.0, 1.0) if hi > lo else np.full(len(values), 0.5)
    rgba = np.asarray(cmap(t), dtype=np.float64)
    return np.round(rgba[:, :3] * 255).astype(np.uint8), (lo, hi)


def show(mesh, ao=None, faces=None, *, colormap=None, vmin=None, vmax=None, height=480,
         lighting=False, up="y", title="objao"):
    """An interactive 3D view of a mesh coloured by its AO (or any per-vertex value).

    Drag to turn, wheel to zoom, shift-drag (or right-drag) to move,
    double-click to reset, ``L`` for a head light. Works offline: the page
    holds everything it needs.

    Parameters
    ----------
    mesh : trimesh.Trimesh or (V, 3) array_like
    ao : (V,) array_like, optional
        The values to show. Default: ``objao.ambient_occlusion(mesh)``.
    faces : (F, 3) array_like, optional
        Triangles, when ``mesh`` is a vertex array.
    colormap : str or matplotlib Colormap, optional
        Colour the values with it over ``[vmin, vmax]`` (for error maps, say
        ``"coolwarm"`` with a range centred on 0); a colour bar is drawn.
        Default: grey AO, 0 black and 1 white.
    vmin, vmax : float, optional
        The colormap's range; default the values' own.
    height : int
        Pixels of the frame in a notebook.
    lighting : bool
        Start with the head light on (colours times a diffuse term).
    up : {"y", "z"}
        The mesh's up axis (as for :class:`objao.render.Camera`).
    title : str

    Returns
    -------
    View
        Shown by Jupyter; ``.save(path)`` writes the page, ``.html`` is it.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    if ao is None:
        from .api import ambient_occlusion

        ao = ambient_occlusion(vertices, faces)
    values = np.asarray(ao, dtype=np.float64)
    if values.shape != (len(vertices),):
        raise InvalidMeshError(f"ao must have shape ({len(vertices)},), got {values.shape}")
    if not np.isfinite(values).all():
        raise InvalidMeshError("ao holds NaN or inf values")
    if up not in ("y", "z"):
        raise InvalidOptionError(f"up must be 'y' or 'z', got {up!r}")
    if isinstance(height, bool) or not isinstance(height, (int, np.integer)) or height < 50:
        raise InvalidOptionError(f"height must be a whole number of pixels >= 50, got {height!r}")
    colors, span = vertex_colors(values, colormap, vmin, vmax)
    normals = vertex_normals(vertices, faces)
    data = {
        "positions": _b64(vertices.astype("<f4")),
        "indices": _b64(faces.astype("<u4")),
        "colors": _b64(colors),
        "normals": _b64(np.round(np.clip(normals, -1, 1) * 127).astype("i1")),
        "vertexCount": int(len(vertices)),
        "up": up,
        "lighting": bool(lighting),
    }
    legend = ""
    if span is not None:
        stops = vertex_colors(np.linspace(0.0, 1.0, 17), colormap, 0.0, 1.0)[0]
        gradient = ", ".join(f"rgb({r},{g},{b})" for r, g, b in stops)
        legend = (f'<div id="legend"><span>{span[0]:.4g}</span><div class="bar" '
                  f'style="background:linear-gradient(to right, {gradient})"></div>'
                  f'<span>{span[1]:.4g}</span></div>')
    page = _PAGE.replace("__TITLE__", html.escape(str(title))) \
        .replace("__LEGEND__", legend) \
        .replace("__DATA__", json.dumps(data).replace("</", "<\\/"))
    return View(page, colors, int(height))


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
html, body { margin: 0; height: 100%; overflow: hidden; background: #fff;
  font: 12px sans-serif; color: #444; }
canvas { display: block; width: 100%; height: 100%; touch-action: none; outline: none; }
#help { position: absolute; left: 6px; bottom: 4px; padding: 1px 4px; user-select: none;
  background: rgba(255, 255, 255, 0.75); }
#legend { position: absolute; right: 8px; top: 8px; display: flex; align-items: center;
  gap: 4px; padding: 2px 4px; background: rgba(255, 255, 255, 0.75); }
#legend .bar { width: 140px; height: 10px; border: 1px solid #888; }
#message { position: absolute; left: 0; right: 0; top: 40%; text-align: center; }
</style></head>
<body>
<canvas id="view" tabindex="0"></canvas>
<div id="help">drag: turn &middot; wheel: zoom &middot; shift-drag: move &middot; L: light
&middot; double-click: reset</div>
__LEGEND__
<div id="message"></div>
<script type="application/json" id="objao-data">__DATA__</script>
<script>
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("objao-data").textContent);
  var canvas = document.getElementById("view");
  function fail(text) { document.getElementById("message").textContent = text; }
  function decode(text, Type) {
    var raw = atob(text), bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  var positions = decode(data.positions, Float32Array);
  var indices = decode(data.indices, Uint32Array);
  var colors = decode(data.colors, Uint8Array);
  var normals = decode(data.normals, Int8Array);
  var gl = canvas.getContext("webgl", {antialias: true, preserveDrawingBuffer: true}) ||
           canvas.getContext("experimental-webgl");
  if (!gl) { fail("This browser has no WebGL: the view cannot be drawn."); return; }
  var indexType = gl.UNSIGNED_SHORT;
  if (gl.getExtension("OES_element_index_uint")) {
    indexType = gl.UNSIGNED_INT;
  } else if (data.vertexCount > 65535) {
    fail("This browser's WebGL cannot index more than 65535 vertices."); return;
  } else {
    indices = new Uint16Array(indices);
  }

  // -- shaders: unlit vertex colours, times a head light when asked --------
  function shader(type, source) {
    var s = gl.createShader(type);
    gl.shaderSource(s, source);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  var program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER,
    "attribute vec3 position; attribute vec3 color; attribute vec3 normal;" +
    "uniform mat4 modelView; uniform mat4 projection;" +
    "varying vec3 vColor; varying vec3 vNormal;" +
    "void main() { vColor = color; vNormal = (modelView * vec4(normal, 0.0)).xyz;" +
    "  gl_Position = projection * modelView * vec4(position, 1.0); }"));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER,
    "#ifdef GL_FRAGMENT_PRECISION_HIGH\\nprecision highp float;\\n#else\\n" +
    "precision mediump float;\\n#endif\\n" +
    "varying vec3 vColor; varying vec3 vNormal; uniform float light;" +
    "void main() { float n = length(vNormal);" +
    "  float diffuse = n > 0.0 ? abs(vNormal.z) / n : 1.0;" +
    "  gl_FragColor = vec4(vColor * mix(1.0, 0.3 + 0.7 * diffuse, light), 1.0); }"));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
    fail("WebGL: " + gl.getProgramInfoLog(program)); return;
  }
  gl.useProgram(program);
  function attribute(name, array, size, type, normalized) {
    var buffer = gl.createBuffer(), where = gl.getAttribLocation(program, name);
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    gl.bufferData(gl.ARRAY_BUFFER, array, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(where);
    gl.vertexAttribPointer(where, size, type, normalized, 0, 0);
  }
  attribute("position", positions, 3, gl.FLOAT, false);
  attribute("color", colors, 3, gl.UNSIGNED_BYTE, true);
  attribute("normal", normals, 3, gl.BYTE, true);
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
  var uModelView = gl.getUniformLocation(program, "modelView");
  var uProjection = gl.getUniformLocation(program, "projection");
  var uLight = gl.getUniformLocation(program, "light");
  gl.enable(gl.DEPTH_TEST);
  gl.clearColor(1, 1, 1, 1);

  // -- the camera: an orbit about the bounding box's centre ---------------
  var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (var i = 0; i < positions.length; i += 3) {
    for (var k = 0; k < 3; k++) {
      lo[k] = Math.min(lo[k], positions[i + k]); hi[k] = Math.max(hi[k], positions[i + k]);
    }
  }
  var centre = [0, 1, 2].map(function (k) { return 0.5 * (lo[k] + hi[k]); });
  var radius = 0.5 * Math.max(Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]), 1e-12);
  var fov = 30 * Math.PI / 180;
  var state;
  function reset() {
    state = {azimuth: 35, elevation: 25, zoom: 1, target: centre.slice(),
             light: data.lighting ? 1 : 0};
  }
  reset();
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }
  function unit(a) {
    var n = Math.hypot(a[0], a[1], a[2]) || 1;
    return [a[0] / n, a[1] / n, a[2] / n];
  }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function frame() {
    // as objao.render.Camera: azimuth about the up axis, elevation above the horizon
    var az = state.azimuth * Math.PI / 180, el = state.elevation * Math.PI / 180;
    var d = [Math.cos(el) * Math.sin(az), Math.sin(el), Math.cos(el) * Math.cos(az)];
    var up = [0, 1, 0];
    if (data.up === "z") { d = [d[0], -d[2], d[1]]; up = [0, 0, 1]; }
    var right = unit(cross(up, d)), trueUp = cross(d, right);
    return {d: d, right: right, up: trueUp};
  }
  function draw() {
    var w = Math.max(1, Math.round(canvas.clientWidth * (window.devicePixelRatio || 1)));
    var h = Math.max(1, Math.round(canvas.clientHeight * (window.devicePixelRatio || 1)));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, w, h);
    var aspect = w / h, f = frame();
    var distance = radius / Math.sin(0.5 * fov) / Math.min(1, aspect) * 0.9 * state.zoom;
    var eye = [0, 1, 2].map(function (k) { return state.target[k] + distance * f.d[k]; });
    var r = f.right, u = f.up, b = f.d;
    var mv = new Float32Array([r[0], u[0], b[0], 0, r[1], u[1], b[1], 0, r[2], u[2], b[2], 0,
                               -dot(r, eye), -dot(u, eye), -dot(b, eye), 1]);
    var near = Math.max(distance - 2 * radius, distance * 1e-3), far = distance + 2 * radius;
    var t = 1 / Math.tan(0.5 * fov);
    var pr = new Float32Array([t / aspect, 0, 0, 0, 0, t, 0, 0,
                               0, 0, (far + near) / (near - far), -1,
                               0, 0, 2 * far * near / (near - far), 0]);
    gl.uniformMatrix4fv(uModelView, false, mv);
    gl.uniformMatrix4fv(uProjection, false, pr);
    gl.uniform1f(uLight, state.light);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.drawElements(gl.TRIANGLES, indices.length, indexType, 0);
  }
  var pending = false;
  function redraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(function () { pending = false; draw(); });
  }

  // -- the mouse, the wheel and the keys -----------------------------------
  var drag = null;
  canvas.addEventListener("pointerdown", function (e) {
    drag = {x: e.clientX, y: e.clientY, move: e.shiftKey || e.button === 2};
    canvas.setPointerCapture(e.pointerId);
    canvas.focus();
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) return;
    var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.move) {
      var f = frame(), s = 2 * radius * state.zoom / Math.max(canvas.clientHeight, 1);
      for (var k = 0; k < 3; k++) state.target[k] += s * (-dx * f.right[k] + dy * f.up[k]);
    } else {
      state.azimuth -= 0.4 * dx;
      state.elevation = Math.max(-89, Math.min(89, state.elevation + 0.4 * dy));
    }
    redraw();
  });
  canvas.addEventListener("pointerup", function () { drag = null; });
  canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    state.zoom = Math.max(0.02, Math.min(50, state.zoom * Math.exp(0.001 * e.deltaY)));
    redraw();
  }, {passive: false});
  canvas.addEventListener("dblclick", function () { reset(); redraw(); });
  canvas.addEventListener("keydown", function (e) {
    if (e.key === "l" || e.key === "L") { state.light = 1 - state.light; redraw(); }
  });
  window.addEventListener("resize", redraw);
  draw();
})();
</script>
</body></html>
"""
