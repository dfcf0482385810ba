"""What the page costs to draw: the robot's triangle budget, and half resolution without
multisampling under software WebGL (app.scene.mesh_detail, app.web.index_page). The frames
per second they buy are measured by scripts/bench_lab.py, not here."""

from __future__ import annotations

import gzip
import http
import io

import trimesh
from websockets.datastructures import Headers
from websockets.http11 import Response

from app import Lab
from app.deps import mjviser_private
from app.scene import mesh_detail
from app.testing.wsclient import wait_for
from app.web import index_page
from tests.support.http import get


def page_response(body: bytes, zipped: bool, status: int = 200) -> Response:
    payload = gzip.compress(body) if zipped else body
    headers = Headers(
        **{
            "Content-Type": "text/html; charset=utf-8",
            "Content-Length": str(len(payload)),
            "Content-Encoding": "gzip" if zipped else "identity",
        }
    )
    return Response(status, http.HTTPStatus(status).phrase, headers, payload)


def test_the_index_page_gets_the_renderer_check_once_before_viser_s_client() -> None:
    page = b"<!doctype html><html><head><title>Viser</title><script type=module></script>"
    for zipped in (False, True):
        out = index_page.rewrite("/?token=abc", page_response(page, zipped))
        assert out is not None
        body = gzip.decompress(out.body) if zipped else out.body
        assert body.count(index_page.SCRIPT) == 1
        assert body.index(index_page.SCRIPT) < body.index(b"<script type=module>")
        assert out.headers.get_all("Content-Length") == [str(len(out.body))]
        assert out.headers["Content-Encoding"] == ("gzip" if zipped else "identity")
    assert b'"fixedDpr", "0.5"' in index_page.SCRIPT
    assert b'query.has("fixedDpr")' in index_page.SCRIPT  # a URL's own choice is kept
    assert b"antialias: false" in index_page.SCRIPT


def test_other_files_and_refusals_pass_unchanged() -> None:
    page = b"<html><head></head></html>"
    for path, response in (
        ("/assets/index.js", page_response(page, False)),
        ("/", page_response(page, False, status=404)),
        ("/", page_response(b"<html>no head here</html>", False)),
    ):
        assert index_page.rewrite(path, response) is response
    assert index_page.rewrite("/", None) is None


def test_the_lab_serves_its_page_with_the_check(lab: Lab) -> None:
    cookie = f"trisphere-token-{lab.port}={lab.token}"  # the page as a browser gets it
    for encoding in ("identity", "gzip"):
        response = get(lab, "/", {"Accept-Encoding": encoding, "Cookie": cookie})
        assert response.status == 200
        body = response.body  # type: ignore[attr-defined]
        if response.getheader("Content-Encoding") == "gzip":
            body = gzip.decompress(body)
        assert int(response.getheader("Content-Length")) == len(response.body)  # type: ignore[attr-defined]
        assert body.count(index_page.SCRIPT) == 1
    assert get(lab, "/").status == 403  # the token is still needed first


def test_a_thin_leg_gets_few_triangles_and_a_small_box_all_of_its_own() -> None:
    leg = trimesh.creation.capsule(radius=0.006, height=0.1)  # mjviser's capsule: 4,096
    lod = mesh_detail.level_of_detail(leg)
    assert lod != "off"
    (start, ratio), *more = lod
    assert not more and 0 < start < 0.05
    assert round(ratio * len(leg.faces)) == mesh_detail.MIN_TRIANGLES
    assert mesh_detail.level_of_detail(trimesh.creation.box((0.02, 0.02, 0.01))) == "off"
    shell = trimesh.creation.icosphere(subdivisions=5, radius=0.1)  # 0.126 m², 20,480 faces
    (_, ratio), *_ = mesh_detail.level_of_detail(shell)
    assert abs(ratio * len(shell.faces) - 0.1257 * mesh_detail.TRIANGLES_PER_M2) < 5


def test_the_page_draws_the_robot_with_7_percent_of_its_triangles_unless_detailed() -> None:
    """The real robot's meshes: 28,428 triangles, of which the budget keeps 1,926 (6.8 %); the
    *Detailed meshes* box draws them whole and back."""
    lab = Lab(port=0).start()
    try:
        handles = mjviser_private.moving_meshes(lab.scene._scene)
        total = drawn = 0
        for handle in handles:
            if not handle.visible:
                continue
            mesh = trimesh.load(io.BytesIO(handle.glb_data), file_type="glb", force="mesh")
            n, copies = len(mesh.faces), len(handle.batched_positions)  # the legs: one shape
            total += copies * n
            drawn += copies * (n if handle.lod == "off" else round(handle.lod[0][1] * n))
        assert total == 28_428  # shells 15,756 with battery and hips, legs 3 x 4,096, wheels
        assert drawn < 0.1 * total, drawn
        lab.gui.simulation.detailed.value = True
        assert wait_for(lambda: all(h.lod == "off" for h in handles))
        lab.gui.simulation.detailed.value = False
        assert wait_for(lambda: all(h.lod != "off" for h in handles if h.visible))
    finally:
        lab.stop()


def test_a_rebuilt_arena_reuses_the_levels_of_the_same_robot_meshes() -> None:
    """An arena flood rebuilds the scene many times a second; the robot's meshes are the same
    each time, so their levels are worked out once (parsing them took about 27 ms a build)."""
    lab = Lab(port=0).start()
    try:
        handles = mjviser_private.moving_meshes(lab.scene._scene)
        levels = [mesh_detail.glb_level_of_detail(h) for h in handles]
        known = len(mesh_detail._KNOWN)
        lab.gui.simulation.arena.value = "corner"
        assert wait_for(lambda: lab.loop.latest.settings.arena == "corner", 20.0)
        assert wait_for(lambda: lab.scene._generation == lab.loop.latest.clock.generation, 10.0)
        rebuilt = mjviser_private.moving_meshes(lab.scene._scene)
        assert [mesh_detail.glb_level_of_detail(h) for h in rebuilt] == levels
        assert len(mesh_detail._KNOWN) == known
    finally:
        lab.stop()
