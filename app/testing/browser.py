"""Debian's chromium as the lab's tests and benchmarks drive it, and what they ask a page.

Headless, without a graphics card: WebGL runs in SwiftShader, as on a machine without one.
``TRISPHERE_CHROMIUM`` names another binary. Used by ``tests/conftest.py`` and
``scripts/bench_lab.py``.
"""

from __future__ import annotations

import os

CHROMIUM = os.environ.get("TRISPHERE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--enable-unsafe-swiftshader",
]

# Page probes, for playwright's page.evaluate.
FRAMES_JS = "() => window.__viserTestpoints.rendererInfo.render.frame"  # frames drawn so far
RENDERER_JS = """() => {
  const gl = document.createElement("canvas").getContext("webgl2");
  const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
  return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : "unknown";
}"""  # the WebGL renderer ("... SwiftShader ...")
ANTIALIAS_JS = """() => {
  const gl = document.querySelector("canvas").getContext("webgl2");
  return gl ? gl.getContextAttributes().antialias : null;
}"""  # whether the 3D view multisamples: viser's view is the page's first canvas, and asked
# again a canvas returns the context it has
