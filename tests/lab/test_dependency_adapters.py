"""The private parts of viser and mjviser the lab uses are where its adapters say.

``app/deps/viser_private.py`` and ``app/deps/mjviser_private.py`` are the only modules that
reach into viser's or mjviser's private attributes. An upgrade of either that moves one must
fail here, with the attribute named, not somewhere deep in a running lab.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import inspect

import mujoco
import numpy as np
import pytest
import viser
from mjviser import ViserMujocoScene

from app.deps import mjviser_private, viser_private

TINY_MODEL = """
<mujoco>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="ball" pos="0 0 0.1"><freejoint/><geom type="sphere" size="0.05"/></body>
  </worldbody>
</mujoco>
"""


def _missing(owner: object, names: tuple[str, ...]) -> list[str]:
    return [n for n in names if not hasattr(owner, n)]


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def test_the_pinned_versions_are_installed() -> None:
    assert viser.__version__ == viser_private.PINNED_VERSION, "viser is not the pinned version"
    assert importlib.metadata.version("mjviser") == mjviser_private.PINNED_VERSION, (
        "mjviser is not the pinned version"
    )


def test_viser_handles_keep_their_private_state(server) -> None:
    slider = server.gui.add_slider("x", min=0.0, max=1.0, step=0.1, initial_value=0.5)
    line = (np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    plot = server.gui.add_uplot(data=line, series=({"label": "t"}, {"label": "y"}))
    for handle in (slider, plot):
        assert hasattr(handle, "_impl"), f"{type(handle).__name__} has no _impl"
        missing = _missing(handle._impl, viser_private.HANDLE_STATE_FIELDS)
        assert not missing, f"viser's handle state lost {missing}"
        assert not _missing(handle._impl.gui_api, viser_private.GUI_API_ATTRIBUTES), (
            "viser's GuiApi lost _websock_interface"
        )
        gone = _missing(handle._impl.gui_api, viser_private.GUI_API_UPLOAD_ATTRIBUTES)
        assert not gone, f"viser's GuiApi lost {gone} (uploads per client)"
    assert viser_private.handle_uuid(slider) == slider._impl.uuid
    kept = (np.array([0.0, 2.0]), np.array([1.0, 3.0]))
    viser_private.queue_plot_data(plot, kept, tuple(a.astype(np.float32) for a in kept))
    assert tuple(plot.data[1]) == (1.0, 3.0)
    slider.remove()
    plot.remove()


def test_viser_server_and_client_keep_their_private_attributes(server) -> None:
    missing = _missing(server, viser_private.SERVER_ATTRIBUTES)
    assert not missing, f"ViserServer lost {missing}"
    websock = viser_private.websock_server(server)
    missing = _missing(websock, viser_private.WEBSOCK_SERVER_ATTRIBUTES)
    assert not missing, f"viser's websocket server lost {missing}"
    assert viser_private.live_connection(server, 12345) is None
    client_init = inspect.getsource(viser.ClientHandle.__init__)
    for name in viser_private.CLIENT_ATTRIBUTES:
        assert f"self.{name} =" in client_init, f"viser.ClientHandle no longer sets {name}"


def test_viser_still_builds_its_server_through_the_module_the_gate_replaces() -> None:
    import viser.infra._infra as infra

    missing = _missing(infra, viser_private.INFRA_ATTRIBUTES)
    assert not missing, f"viser.infra._infra lost {missing}"
    assert "websockets.asyncio.server.serve(" in viser_private.serving_source(), (
        "viser.infra._infra no longer calls websockets.asyncio.server.serve"
    )
    real = viser_private.websockets_module()
    with viser_private.websockets_replaced(object()):
        assert viser_private.websockets_module() is not real
    assert viser_private.websockets_module() is real


@pytest.mark.parametrize(
    ("message", "fields"),
    [
        (viser_private.CameraMessage, ("position", "wxyz")),
        (viser_private.GuiUpdateMessage, ("uuid", "updates")),
        (viser_private.UploadStartMessage, ("transfer_uuid", "part_count", "size_bytes")),
        (viser_private.DownloadStartMessage, ("transfer_uuid", "filename", "part_count")),
        (viser_private.FilePartMessage, ("transfer_uuid", "part_index", "content")),
    ],
)
def test_viser_messages_keep_their_fields(message, fields) -> None:
    names = {f.name for f in dataclasses.fields(message)}
    missing = [f for f in fields if f not in names]
    assert not missing, f"{message.__name__} lost {missing}"


def test_mjviser_scene_keeps_its_private_attributes(server) -> None:
    model = mujoco.MjModel.from_xml_string(TINY_MODEL)
    scene = ViserMujocoScene(server, model, num_envs=1)
    missing = _missing(scene, mjviser_private.SCENE_ATTRIBUTES)
    assert not missing, f"ViserMujocoScene lost {missing}"
    groups = mjviser_private.mesh_groups(scene)
    assert groups, "ViserMujocoScene._mesh_groups is empty for a model with a moving body"
    for group in groups:
        missing = _missing(group, mjviser_private.GROUP_ATTRIBUTES)
        assert not missing, f"mjviser's mesh group lost {missing}"
    assert len(mjviser_private.moving_meshes(scene)) == len(groups)
    mjviser_private.dispose(scene)


def test_viser_message_buffers_get_events_any_thread_may_set() -> None:
    import asyncio

    from viser.infra._async_message_buffer import AsyncMessageBuffer

    viser_private.wake_loops_safely()
    loop = asyncio.new_event_loop()
    try:
        buffer = AsyncMessageBuffer(loop, persistent_messages=False)
        assert not _missing(buffer, viser_private.BUFFER_FIELDS), "AsyncMessageBuffer moved"
        assert isinstance(buffer.message_event, viser_private.LoopEvent)
        assert isinstance(buffer.flush_event, viser_private.LoopEvent)
        buffer.message_event.set()  # from this thread, where the loop does not run: handed on
        assert not buffer.message_event.is_set()
        loop.run_until_complete(asyncio.sleep(0))
        assert buffer.message_event.is_set()
    finally:
        loop.close()
