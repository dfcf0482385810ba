"""The second robot in the page (see ``app.compare``): a translucent ghost with its own trail
in the scene, dashed lines in the plots, a line in the status, and the "Compare side by side"
controls that choose it.

The ghost is drawn from the snapshots' :class:`app.compare.CompareView`, with the geoms of its
own model (merged per body by mjviser's converter), one batched mesh per distinct body shape.
It shows the live run only: while the timeline shows a recorded row, the ghost, its trail and
its plot lines are hidden (the comparison pauses with the live run).
"""

from __future__ import annotations

import html
import logging
import threading
from typing import Any

import numpy as np
import viser

import neuro
from app import detail, pacing, viser_private
from app.editor import read_network_upload
from app.requests import COMPARE_OFF, COMPARE_SAME

log = logging.getLogger(__name__)

GHOST_COLOR = (235, 130, 20)  # orange, far from the robot's own colours and its blue trail
GHOST_OPACITY = 0.35
TRAIL_COLOR = (235, 130, 20)
TRAIL_SPACING_M = 0.01  # as the first robot's trail (app.scene)
TRAIL_MAX_POINTS = 2000
TRAIL_PUSH_HZ = 4.0
VISIBLE_GROUPS = 3  # geom groups 0..2, the ones mjviser shows by default
DASH = (6.0, 4.0)  # px on, px off: the second robot's plot lines
SECOND = " (2nd)"  # legend suffix of the second robot's lines
FILE_PREFIX = "network file: "
# "Compare with" labels -> the kind sent to the loop (a file's label is added when one is read).
CHOICES = {"off": COMPARE_OFF, **{label: kind for kind, label in neuro.KINDS.items()}}


class Ghost:
    """The second robot in the scene: translucent bodies and an orange trail."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._generation: int | None = None
        self._groups: list[tuple[Any, np.ndarray]] = []  # (batched mesh, body ids)
        self._lods: list[detail.Lod] = []  # each mesh's level at app.detail's budget
        self._detailed = False
        self._body = 0
        self._visible = False
        self._trail: list[np.ndarray] = []
        self._trail_key: tuple[int, int] | None = None
        self._trail_dirty = False
        self._trail_handle: Any = None
        self._trail_throttle = pacing.Throttle(TRAIL_PUSH_HZ)

    def detailed(self, detailed: bool) -> None:
        """Draw the meshes whole, or at app.detail's triangle budget (the scene thread)."""
        self._detailed = detailed
        for (handle, _), lod in zip(self._groups, self._lods, strict=True):
            handle.lod = "off" if detailed else lod

    def _build(self, view: Any) -> None:
        """Meshes for the bodies of ``view.model`` (one per distinct body shape)."""
        from mjviser.conversions import merge_geoms

        from app.scene import robot_body

        for handle, _ in self._groups:
            handle.remove()
        self._groups, self._lods = [], []
        model = view.model
        shapes: dict[bytes, tuple[Any, list[int]]] = {}
        for body in range(1, model.nbody):
            if model.body_weldid[body] == 0:
                continue  # fixed to the world: the arena, drawn once already
            geoms = [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == body
                and model.geom_group[g] < VISIBLE_GROUPS
                and model.geom_rgba[g, 3] > 0
            ]
            if not geoms:
                continue
            mesh = merge_geoms(model, geoms)
            key = mesh.vertices.tobytes() + mesh.faces.tobytes()
            shapes.setdefault(key, (mesh, []))[1].append(body)
        for i, (mesh, bodies) in enumerate(shapes.values()):
            n = len(bodies)
            lod = detail.level_of_detail(mesh)
            handle = self.server.scene.add_batched_meshes_simple(
                f"/lab/ghost/shape{i}",
                np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32),
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                batched_positions=np.zeros((n, 3)),
                batched_colors=GHOST_COLOR,
                opacity=GHOST_OPACITY,
                lod="off" if self._detailed else lod,
                cast_shadow=False,
                receive_shadow=False,
            )
            self._groups.append((handle, np.array(bodies, dtype=int)))
            self._lods.append(lod)
        self._body = robot_body(model)
        self._generation = view.generation
        self._visible = True

    def update(
        self, prev: Any, cur: Any, alpha: float, moving: bool, show_trail: bool, now: float
    ) -> None:
        """Pose the ghost between the second robot of snapshots ``prev`` and ``cur`` (as the
        first robot is posed); hide it when there is none or a recorded row is shown."""
        view = cur.compare if cur.view == "live" else None
        if view is None:
            self._hide()
            return
        if view.generation != self._generation:
            self._build(view)
        before = prev.compare if prev is not None and prev.view == "live" else None
        xpos, xquat = view.xpos, view.xquat
        if moving and before is not None and before.generation == view.generation:
            from app.scene import interpolate_poses

            xpos, xquat = interpolate_poses(before.xpos, before.xquat, xpos, xquat, alpha)
        for handle, bodies in self._groups:
            handle.batched_positions = xpos[bodies].astype(np.float32)
            handle.batched_wxyzs = xquat[bodies].astype(np.float32)
            if not self._visible:
                handle.visible = True
        self._visible = True
        self._update_trail(view, xpos[self._body], show_trail, now)

    def _hide(self) -> None:
        if not self._visible:
            return
        self._visible = False
        for handle, _ in self._groups:
            handle.visible = False
        if self._trail_handle is not None:
            self._trail_handle.visible = False
        self._trail_dirty = True  # shown again in full when the ghost comes back

    def _update_trail(self, view: Any, pos: np.ndarray, show: bool, now: float) -> None:
        key = (view.run, view.generation)
        if key != self._trail_key:
            self._trail, self._trail_key, self._trail_dirty = [], key, True
        p = np.array([pos[0], pos[1], 0.003])
        if not self._trail or np.linalg.norm(p - self._trail[-1]) >= TRAIL_SPACING_M:
            self._trail.append(p)
            del self._trail[:-TRAIL_MAX_POINTS]
            self._trail_dirty = True
        if self._trail_handle is not None and self._trail_handle.visible != show:
            self._trail_handle.visible = show
        if not (self._trail_dirty and self._trail_throttle.due(now)):
            return
        self._trail_dirty = False
        arr = np.array(self._trail, dtype=np.float32).reshape(-1, 3)
        pts = np.stack([arr[:-1], arr[1:]], axis=1) if len(arr) >= 2 else np.zeros((1, 2, 3))
        if self._trail_handle is not None:
            self._trail_handle.remove()
        self._trail_handle = self.server.scene.add_line_segments(
            "/lab/ghost_trail",
            pts.astype(np.float32),
            TRAIL_COLOR,
            thickness=3.0,
            thickness_units="screen",
            visible=show,
        )


def status_line(snap: Any) -> str:
    """The status's line about the second robot ("" without one, or for a recorded row)."""
    view = snap.compare
    if view is None or snap.view != "live":
        return ""
    from app.gui import MODE_COLORS

    color = MODE_COLORS.get(view.mode, "#444")
    inputs = " (I1/I2 from its own IR)" if view.autonomous else ""
    return (
        f'<br/><b>Second robot</b> (orange ghost): <span id="lab-compare-mode" '
        f'data-mode="{html.escape(view.mode)}" style="background:{color};color:white;'
        f'padding:1px 6px;border-radius:4px">{html.escape(view.mode)}</span> '
        f"{html.escape(view.label)}; wheels {html.escape(view.wheels)}, mechanics "
        f"{html.escape(view.mechanics)}{inputs}"
    )


def dashed(series: dict[str, Any]) -> dict[str, Any]:
    """The second robot's line of a plot series: the same colour, dashed."""
    return {**series, "label": f"{series.get('label', '')}{SECOND}", "dash": DASH}


class CompareControls:
    """The "Compare side by side" folder: what the second robot is, its network file and the
    download of its traces; and its dashed lines in the plots."""

    def __init__(self, gui: Any, *, order: float) -> None:
        self.gui = gui
        self.loop = gui.loop
        api = gui.server.gui
        self._reading = threading.Lock()
        self._file: tuple[str, Any] | None = None  # (name, controller) of the last file read
        self._mirrored: Any = object()  # the settings.compare shown last
        self._plot: tuple[np.ndarray, float, frozenset[str]] | None = None
        self._lines: dict[str, tuple[str, ...]] = {}  # plot uuid -> names drawn dashed
        spec = self.loop.latest.settings.compare
        if spec is not None and spec.controller == "file":
            self._file = (spec.source, spec.network)
        with api.add_folder("Compare side by side", order=order, expand_by_default=False):
            self.what = api.add_dropdown(
                "Compare with",
                self._choices(),
                initial_value="off",
                hint="A second robot in the same arena, from the same start, shown as an orange "
                "ghost: another controller, or the same one with other wheels or mechanics. "
                "The two never touch; the inputs drive both, and in autonomous mode each "
                "uses its own IR sensors. Changing it starts both robots again.",
            )
            self.wheels = api.add_dropdown(
                "Its wheel model", (COMPARE_SAME, *gui.wheel_models), initial_value=COMPARE_SAME
            )
            self.mechanics = api.add_dropdown(
                "Its mechanics", (COMPARE_SAME, *gui.mechanics), initial_value=COMPARE_SAME
            )
            self.upload = api.add_upload_button(
                "Its network file (TOML)",
                icon=viser.Icon.UPLOAD,
                mime_type=".toml",
                hint="Run the second robot with a network file (the Network tab's download).",
            )
            self.download = api.add_button(
                "Download its traces (CSV)",
                icon=viser.Icon.DOWNLOAD,
                hint="The second robot's rows, numbered with the first robot's runs.",
            )
        self._connect()

    def _choices(self) -> tuple[str, ...]:
        extra = (f"{FILE_PREFIX}{self._file[0]}",) if self._file is not None else ()
        return (*CHOICES, *extra)

    def _connect(self) -> None:
        from app.requests import MAX_NETWORK_BYTES

        gui = self.gui
        gui.spec(self.what, "choice", choices=self._choices())
        gui.spec(self.wheels, "choice", choices=(COMPARE_SAME, *gui.wheel_models))
        gui.spec(self.mechanics, "choice", choices=(COMPARE_SAME, *gui.mechanics))
        gui.spec(self.upload, "upload", hi=float(MAX_NETWORK_BYTES))
        gui.spec(self.download, "button")
        for handle in (self.what, self.wheels, self.mechanics):
            gui.accepted(handle, handle.value)
            handle.on_update(gui.forward("compare", self.value))
        self.upload.on_upload(self._uploaded)
        self.download.on_click(self._send_csv)

    def value(self) -> tuple[Any, ...]:
        """What the controls ask for, as ``requests.sanitize("compare", ...)`` takes it."""
        now = self.gui.current  # the changed control's value is its event's
        label, wheels, mechanics = now(self.what), now(self.wheels), now(self.mechanics)
        if label.startswith(FILE_PREFIX) and self._file is not None:
            name, controller = self._file
            return ("file", wheels, mechanics, controller, name)
        kind = CHOICES.get(label, label)
        return (kind, wheels, mechanics, None, "")

    def _uploaded(self, event: Any) -> None:
        """A network file for the second robot: read (one at a time), offered and chosen."""
        client = getattr(event, "client", None)
        uploaded = viser_private.uploaded(event, self.upload)
        controller = read_network_upload(
            self.gui, client, uploaded, self._reading, " for the second robot"
        )
        if controller is None:
            return
        self._file = (uploaded.name, controller)
        choices = self._choices()
        self.gui.spec(self.what, "choice", choices=choices)
        with self.gui.mirrored():
            self.what.options = choices
            self.what.value = choices[-1]
        self.gui.accepted(self.what, self.what.value)
        self.gui.submit("compare", self.value(), client=client)

    def _send_csv(self, event: Any) -> None:
        client = getattr(event, "client", None)
        targets = [client] if client is not None else list(self.gui.server.get_clients().values())
        for target in targets:
            refused = self.gui.downloads.start(
                target, "trisphere_second_robot.csv", self.loop.compare.spool.stream_csv
            )
            if refused is not None:
                self.gui.tell_once(target, "Download not started", refused)

    # -- publishing (panel thread) ---------------------------------------------------------

    def publish(self, snap: Any) -> None:
        """Show the second robot the loop runs (a command line, a failed build turning it
        off), written only when that changed."""
        spec = snap.settings.compare
        if spec == self._mirrored:
            return
        self._mirrored = spec
        if spec is not None and spec.controller == "file":
            self._file = (spec.source, spec.network)
        label = "off"
        if spec is not None:
            label = (
                f"{FILE_PREFIX}{spec.source}"
                if spec.controller == "file"
                else neuro.KINDS.get(spec.controller or "", "off")
            )
        choices = self._choices()
        self.gui.spec(self.what, "choice", choices=choices)
        with self.gui.mirrored():
            if tuple(self.what.options) != choices:
                self.what.options = choices
            self.what.value = label
            self.wheels.value = (spec.wheels if spec else None) or COMPARE_SAME
            self.mechanics.value = (spec.mechanics if spec else None) or COMPARE_SAME
        for handle in (self.what, self.wheels, self.mechanics):
            self.gui.accepted(handle, handle.value)

    def plot_key(self, live: bool) -> Any:
        """Read the second robot's plot rows for this push (none unless the page shows the
        live run); returns what changes whenever they do."""
        view = self.loop.latest.compare if live else None
        if view is None:
            self._plot = None
            return None
        count, rows = self.loop.compare.window.arrays()
        self._plot = (rows, view.sim_time, view.columns)
        return (view.generation, count)

    def extend(
        self, handle: Any, names: tuple[str, ...], arrays: tuple[np.ndarray, ...], dt: float
    ):
        """A plot's arrays with the second robot's dashed lines added (and its series changed
        when those lines changed)."""
        from app.gui import plot_data

        plot = self._plot
        wanted = () if plot is None else tuple(n for n in names if n in plot[2])
        uuid = viser_private.handle_uuid(handle)
        if self._lines.get(uuid, ()) != wanted:
            base = tuple(handle.series)[: 1 + len(names)]
            by_name = {s.get("label"): s for s in base[1:]}
            extra = tuple(dashed(by_name.get(n, {"label": n})) for n in wanted)
            handle.series = (*base, *extra)
            self._lines[uuid] = wanted
        if not wanted or plot is None:
            return arrays
        rows, t, _ = plot
        second = plot_data(rows, self.loop.compare.window.columns, wanted, t, dt=dt)
        return (*arrays, *second[1:])
