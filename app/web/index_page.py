"""One addition to viser's index page: a cheaper 3D view under software WebGL.

A page without a graphics card draws WebGL in software (SwiftShader, llvmpipe), where the cost
of a frame grows with the pixels it shades. A short inline script, run before viser's client,
asks WebGL for its renderer; when it is a software one and the URL does not choose a
resolution itself, it

* adds viser's own ``fixedDpr`` URL parameter (:data:`SOFTWARE_DPR`), so the 3D view renders
  at half the pixels per side and is scaled up, and
* asks for WebGL contexts without multisampling (``antialias: false`` in the context
  attributes), which viser's view otherwise takes at four samples a pixel.

A URL that sets ``fixedDpr`` (``?fixedDpr=1``) keeps both as viser has them: its resolution and
viser's antialiasing. The lab's gate applies :func:`rewrite` to what viser's HTTP server sends.
"""

from __future__ import annotations

import gzip
import http
import json
import threading

from websockets.datastructures import Headers
from websockets.http11 import Response

SOFTWARE_DPR = 0.5
SOFTWARE_RENDERERS = "swiftshader|llvmpipe|softpipe|software"  # matched case-blind
INDEX_PATHS = frozenset({"/", "/index.html"})
HEAD = b"<head>"

SCRIPT = f"""<script>(function () {{
  try {{
    var query = new URLSearchParams(window.location.search);
    if (query.has("fixedDpr")) return;
    var canvas = document.createElement("canvas");
    var gl = canvas.getContext("webgl2") || canvas.getContext("webgl");
    var info = gl && gl.getExtension("WEBGL_debug_renderer_info");
    var renderer = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
    var lose = gl && gl.getExtension("WEBGL_lose_context");
    if (lose) lose.loseContext();
    if (!/{SOFTWARE_RENDERERS}/i.test(renderer)) return;
    var getContext = HTMLCanvasElement.prototype.getContext;
    HTMLCanvasElement.prototype.getContext = function (kind, attributes) {{
      if (kind === "webgl2" || kind === "webgl")
        attributes = Object.assign({{}}, attributes, {{antialias: false}});
      return getContext.call(this, kind, attributes);
    }};
    query.set("fixedDpr", "{SOFTWARE_DPR}");
    window.history.replaceState(
      null, "", window.location.pathname + "?" + query.toString() + window.location.hash);
  }} catch (e) {{}}
}})();</script>""".encode()

_cache: dict[bytes, bytes] = {}  # viser's index page (as sent, maybe gzipped) -> with the script
_cache_lock = threading.Lock()


def _is_index(path: str, response: Response | None) -> bool:
    return (
        response is not None
        and response.status_code == http.HTTPStatus.OK
        and path.split("?", 1)[0] in INDEX_PATHS
        and response.headers.get("Content-Type", "").startswith("text/html")
    )


def _with_script(response: Response, script: bytes, cache: dict[bytes, bytes] | None) -> Response:
    """``response`` (viser's index page, maybe gzipped) with ``script`` first in its head."""
    zipped = response.headers.get("Content-Encoding") == "gzip"
    sent = bytes(response.body)
    with _cache_lock:
        body = cache.get(sent) if cache is not None else None
        if body is None:
            page = gzip.decompress(sent) if zipped else sent
            if HEAD not in page:
                return response  # not a page this module knows how to extend
            page = page.replace(HEAD, HEAD + script, 1)
            body = gzip.compress(page) if zipped else page
            if cache is not None:
                cache[sent] = body
    headers = Headers(response.headers)
    del headers["Content-Length"]  # a Headers item set twice holds both values
    headers["Content-Length"] = str(len(body))
    return Response(response.status_code, response.reason_phrase, headers, body)


def rewrite(path: str, response: Response | None) -> Response | None:
    """``response`` with the script in its page when it is viser's index page; else as it is."""
    if response is None or not _is_index(path, response):
        return response
    return _with_script(response, SCRIPT, _cache)


def embedded(path: str, response: Response | None, token: str | None) -> Response | None:
    """The index page for a framed view (``Lab.show()``): its websocket is opened with the
    run's token in its URL (viser's ``?websocket=`` parameter), since a frame inside another
    site's page is not sent the lab's ``SameSite=Strict`` cookie; the spent embed ticket is
    taken out of the frame's URL. The token travels only inside the frame, whose URL the
    framing page cannot read (another origin)."""
    if response is None or token is None or not _is_index(path, response):
        return response
    script = f"""<script>(function () {{
  try {{
    var query = new URLSearchParams(window.location.search);
    query.delete("embed");
    var scheme = window.location.protocol === "https:" ? "wss://" : "ws://";
    query.set("websocket", scheme + window.location.host + "/?token=" +
              encodeURIComponent({json.dumps(token)}));
    window.history.replaceState(
      null, "", window.location.pathname + "?" + query.toString() + window.location.hash);
  }} catch (e) {{}}
}})();</script>""".encode()
    return _with_script(response, script, None)
