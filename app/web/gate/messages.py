"""The messages a page may send, as viser 1.1.1's wire format has them: one strict schema each
(unknown fields dropped, types checked), the checks of their numbers, and the decoders.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import msgspec


# forbid_unknown_fields: viser itself fails on a field it does not know (a traceback).
class _Camera(
    msgspec.Struct, tag="ViewerCameraMessage", tag_field="type", forbid_unknown_fields=True
):
    wxyz: tuple[float, float, float, float]
    position: tuple[float, float, float]
    fov: float
    near: float
    far: float
    image_height: int
    image_width: int
    look_at: tuple[float, float, float]
    up_direction: tuple[float, float, float]


class _GuiUpdate(
    msgspec.Struct, tag="GuiUpdateMessage", tag_field="type", forbid_unknown_fields=True
):
    uuid: str
    # Scalars only: a control's value is a number, a bool or a string, and a nested value
    # is refused before it is parsed any deeper (2 KB of nested lists would otherwise exhaust
    # the decoder's recursion).
    updates: dict[str, bool | int | float | str | None]


class _UploadStart(
    msgspec.Struct, tag="FileTransferStartUpload", tag_field="type", forbid_unknown_fields=True
):
    source_component_uuid: str
    transfer_uuid: str
    filename: str
    mime_type: str
    part_count: int
    size_bytes: int


class _UploadPart(
    msgspec.Struct, tag="FileTransferPart", tag_field="type", forbid_unknown_fields=True
):
    source_component_uuid: str | None
    transfer_uuid: str
    part_index: int
    content: bytes


class _CommandTrigger(
    msgspec.Struct, tag="CommandTriggerMessage", tag_field="type", forbid_unknown_fields=True
):
    uuid: str


class _RenderResponse(
    msgspec.Struct, tag="GetRenderResponseMessage", tag_field="type", forbid_unknown_fields=True
):
    payload: bytes
    render_uuid: str


Vec3 = tuple[float, float, float]


Modifier = Literal[
    "cmd/ctrl", "alt", "shift", "cmd/ctrl+alt", "cmd/ctrl+shift", "alt+shift",
    "cmd/ctrl+alt+shift",
]  # fmt: skip


# Scene coordinates a page may send (m): far beyond any arena, small enough to square.
MAX_SCENE_COORD = 1e4


class _ScenePointer(
    msgspec.Struct, tag="ScenePointerMessage", tag_field="type", forbid_unknown_fields=True
):
    event_type: Literal["click", "rect-select"]
    ray_origin: Vec3 | None
    ray_direction: Vec3 | None
    screen_pos: tuple[tuple[float, float], ...]
    modifier: Modifier | None


class _NodeDrag(
    msgspec.Struct, tag="SceneNodeDragMessage", tag_field="type", forbid_unknown_fields=True
):
    phase: Literal["start", "update", "end"]
    name: str
    instance_index: int | None
    start_position: Vec3
    start_screen_pos: tuple[float, float]
    end_position: Vec3
    end_screen_pos: tuple[float, float]
    button: Literal["left", "middle", "right"]
    modifier: Modifier | None
    owner: str = ""


class _NodeClick(
    msgspec.Struct, tag="SceneNodeClickMessage", tag_field="type", forbid_unknown_fields=True
):
    name: str
    instance_index: int | None
    ray_origin: Vec3
    ray_direction: Vec3
    screen_pos: tuple[float, float]
    modifier: Modifier | None
    owner: str = ""


class _GizmoUpdate(
    msgspec.Struct,
    tag="TransformControlsUpdateMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    wxyz: tuple[float, float, float, float]
    position: Vec3
    owner: str = ""


class _GizmoStart(
    msgspec.Struct,
    tag="TransformControlsDragStartMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    owner: str = ""


class _GizmoEnd(
    msgspec.Struct,
    tag="TransformControlsDragEndMessage",
    tag_field="type",
    forbid_unknown_fields=True,
):
    name: str
    owner: str = ""


_SCENE_MESSAGES = (_ScenePointer, _NodeDrag, _NodeClick, _GizmoUpdate, _GizmoStart, _GizmoEnd)


# The gesture a scene validator is asked about, by message.
_GESTURES: dict[type, str] = {
    _NodeDrag: "drag",
    _NodeClick: "click",
    _GizmoUpdate: "gizmo",
    _GizmoStart: "gizmo",
    _GizmoEnd: "gizmo",
}


def _scene_problem(m: Any) -> str | None:
    """What is wrong with a scene gesture's numbers and shape, or None."""
    numbers: list[float] = []
    for name in ("ray_origin", "ray_direction", "start_position", "end_position", "position",
                 "wxyz", "start_screen_pos", "end_screen_pos"):  # fmt: skip
        value = getattr(m, name, None)
        if value is not None:
            numbers.extend(value)
    screen = getattr(m, "screen_pos", None)
    if screen is not None:
        numbers.extend(screen if isinstance(m, _NodeClick) else [x for p in screen for x in p])
    if not all(math.isfinite(x) and abs(x) <= MAX_SCENE_COORD for x in numbers):
        return f"{type(m).__name__[1:]} with a non-finite or huge number"
    if isinstance(m, _ScenePointer):
        if m.event_type == "click" and (
            m.ray_origin is None or m.ray_direction is None or len(m.screen_pos) != 1
        ):
            return "scene click without its ray"
        if m.event_type == "rect-select" and len(m.screen_pos) != 2:
            return "rect-select without its two corners"
    if len(getattr(m, "name", "")) > MAX_NAME_CHARS or len(getattr(m, "owner", "")) > 40:
        return "scene gesture with an overlong name"
    return None


_DECODER = msgspec.msgpack.Decoder(
    _Camera
    | _GuiUpdate
    | _UploadStart
    | _UploadPart
    | _CommandTrigger
    | _RenderResponse
    | _ScenePointer
    | _NodeDrag
    | _NodeClick
    | _GizmoUpdate
    | _GizmoStart
    | _GizmoEnd
)


# The messages that may be large: an upload's part, and a render the lab asked the page for.
_PART_DECODER = msgspec.msgpack.Decoder(_UploadPart | _RenderResponse)


_ENCODER = msgspec.msgpack.Encoder()


MAX_NAME_CHARS = 255  # an uploaded file's name, its MIME type, a transfer's id


def _camera_problem(m: _Camera) -> str | None:
    numbers = (*m.wxyz, *m.position, m.fov, m.near, m.far, *m.look_at, *m.up_direction)
    if not all(math.isfinite(x) for x in numbers):
        return "camera message with a non-finite number"
    if not (0 < m.fov < math.pi and 0 < m.near < m.far):
        return "camera message with an impossible field of view or clipping range"
    if not (0 < m.image_width <= 16384 and 0 < m.image_height <= 16384):
        return "camera message with an impossible image size"
    return None


def _message_type(raw: bytes) -> str:
    """The ``type`` of a message that failed validation, for the log."""
    try:
        decoded = msgspec.msgpack.decode(raw)
    except Exception:  # undecodable or too deeply nested: nothing to name
        return "undecodable"
    if isinstance(decoded, dict) and isinstance(decoded.get("type"), str):
        return decoded["type"][:40]
    return type(decoded).__name__
