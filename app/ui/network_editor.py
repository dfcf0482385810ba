"""The controls that change the network (in the control panel's *Network* tab), beside its own
panel (the live diagram, the quantities that show what an edit does, the CPG's phase plot:
:mod:`app.ui.network_panel`).

Every control turns into a request for the loop (``app.sim.requests``), validated like every other
GUI value; the loop builds the changed network and installs it at its next control period,
without a reset (``app.sim.network_edits``). The publisher thread calls
:meth:`NetworkEditor.publish`
a few times a second to show the installed network: the list of neurons and synapses, the
changes from the paper's network with a revert button each, the selected element's value.
"""

from __future__ import annotations

import html
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

import neuro
from app.deps import viser_private
from app.sim import controls as decl
from app.sim import network_edits as net
from app.sim.controls import MAX_NETWORK_BYTES, Field, parse_network
from app.sim.requests import InvalidRequest
from app.ui.network_panel import NetworkPanel

if TYPE_CHECKING:
    from app.sim.state import Snapshot
    from app.ui.context import PanelContext

log = logging.getLogger(__name__)

# After a page moves the value slider, the publisher leaves the slider alone this long: the
# loop's snapshot lags the page by a period or two, and writing it back would make the slider
# jump back while it is dragged.
SLIDER_QUIET_S = 1.0
FIRST_SHOWN = ("H1", "H1")  # the MRC's self-connection: what makes its memory
MAX_REVERT_BUTTONS = 24  # more changes than this are listed, and undone with "Revert all"
NETWORK_FILE = "trisphere_network.toml"
TAGS = {
    "S": "S: from a public source (the paper or Manoonpong's AMOSII code)",
    "R": "R: reconstructed here to reproduce what the paper describes",
    "user": "user: changed in this lab or in a network file",
}
NETWORK_DOWNLOAD = Field(
    "Download network (TOML)",
    "button",
    hint="Every neuron and synapse of the running network as a commented TOML file "
    "(neuro.load reads it; `trisphere serve --network FILE` starts with it).",
)
NETWORK_UPLOAD = Field(
    "Upload network (TOML)",
    "upload",
    hi=float(MAX_NETWORK_BYTES),
    hint="Run a network file from now on. A file that is not a valid network "
    f"(at most {MAX_NETWORK_BYTES // 1000} kB) changes nothing and says why.",
)
TEACHING_HINTS = {
    "MRC without self-connections": "H1 and H2 forget an obstacle at once: no hysteresis, the "
    "switching levels meet. Try the corner.",
    "MRC with weak cross inhibition": "H1 and H2 no longer suppress each other: in a corner "
    "both may turn on.",
    "MRC with strong self-connections": "A wider hysteresis: the robot keeps turning longer "
    "after the obstacle is gone.",
    "faster CPG (angle x1.5)": "The oscillator's rotation angle x1.5: the legs step about "
    "1.5 times as often (watch the CPG frequency).",
    "slower CPG (angle x0.8)": "The rotation angle x0.8: slower steps.",
    "CPG that dies out (gain x0.6)": "Gain below 1: the oscillation decays and the legs stop.",
    "rear wheel off (VRN output cut)": "The VRN's output to the rear wheel M2 is cut: turns "
    "lose their rear-wheel steering.",
}


def element_label(key: net.Key, module: str = "") -> str:
    """A neuron's bias or a synapse as the searchable list names it."""
    if key[0] == net.BIAS:
        return f"{key[1]} bias ({module})" if module else f"{key[1]} bias"
    return f"{key[0]} → {key[1]}"


def element_options(view: net.NetworkView) -> dict[str, net.Key]:
    """The list of what can be changed: every neuron's bias, then every synapse."""
    options = {
        element_label((net.BIAS, n.name), n.module): (net.BIAS, n.name) for n in view.neurons
    }
    for s in view.synapses:
        options[element_label((s.source, s.target))] = (s.source, s.target)
    return options


def element_html(view: net.NetworkView, key: net.Key | None) -> str:
    """What the selected neuron or synapse is: its value, the paper's, its tag and modules."""
    if key is None or not view.editable:
        text = (
            "This controller has no weights to change; choose the network above."
            if not view.editable
            else "Choose a neuron or a synapse."
        )
        return f'<div id="lab-element" style="font-size:0.85em">{text}</div>'
    modules = {n.name: n for n in view.neurons}
    paper = view.paper_value(key)

    def who(name: str) -> str:
        n = modules.get(name)
        if n is None:
            return f"input {html.escape(name)}"
        return f"{html.escape(n.module)} neuron {html.escape(name)} ({html.escape(n.role)})"

    if key[0] == net.BIAS:
        n = modules.get(key[1])
        if n is None:
            return '<div id="lab-element">no such neuron</div>'
        value, tag, note = n.bias, n.origin, f"transfer {n.transfer}"
        head = f"<b>{html.escape(key[1])}</b> bias"
        where = who(key[1])
    else:
        syn = next((s for s in view.synapses if (s.source, s.target) == key), None)
        if syn is None:
            return '<div id="lab-element">no such synapse</div>'
        value, tag, note = syn.weight, syn.origin, syn.note
        head = f"<b>{html.escape(key[0])} → {html.escape(key[1])}</b> weight"
        where = f"from {who(key[0])} to {who(key[1])}"
    paper_text = "not in the paper's network" if paper is None else f"paper's {paper:.4g}"
    return (
        f'<div id="lab-element" data-value="{value:.6g}" data-tag="{html.escape(tag)}" '
        'style="font-size:0.85em;line-height:1.45">'
        f"{head} <b>{value:.4g}</b> ({paper_text}); tag {html.escape(TAGS.get(tag, tag))}"
        f"<br/>{where}" + (f"; {html.escape(note)}" if note else "") + "</div>"
    )


def changes_html(view: net.NetworkView) -> str:
    count = len(view.changes)
    if not view.editable:
        text = "This controller has no weights."
    elif not count:
        text = "None: this is the paper's network."
    else:
        more = count - MAX_REVERT_BUTTONS
        text = (
            f"{count} change{'s' if count != 1 else ''} from the paper's network"
            + (f" ({more} more than the buttons below; Revert all undoes them)" if more > 0 else "")
            + ". Press one to undo it."
        )
    return f'<div id="lab-changes" data-count="{count}" style="font-size:0.85em">{text}</div>'


def read_network_upload(
    ctx: Any, client: Any, uploaded: Any, reading: threading.Lock, whose: str
) -> Any:
    """The controller of an uploaded network file, or None after telling the page why not
    (``whose``: for which robot, in the log). One file is read at a time (a large one takes a
    second of CPU): a page uploading while another file is read is told to try again."""
    if not reading.acquire(blocking=False):
        if client is not None:
            ctx.tell_once(
                client,
                "Network file not read",
                "Another file is being read; upload it again in a moment.",
            )
        return None
    try:
        return parse_network(uploaded.name, uploaded.content)
    except InvalidRequest as exc:
        log.warning("refused a network file%s: %s", whose, exc)
        if client is not None:
            client.add_notification(
                "Network file refused", str(exc), auto_close_seconds=12.0, color="red"
            )
        return None
    finally:
        reading.release()


class NetworkEditor:
    """The editing controls of the *Network* tab (built inside it) and the network panel
    (:class:`~app.ui.network_panel.NetworkPanel`) they mark their choice in."""

    def __init__(
        self,
        ctx: PanelContext,
        snap: Snapshot,
        plot_rows: Callable[[], tuple[Any, np.ndarray, dict[str, int], float]],
    ) -> None:
        self.ctx = ctx
        self.server = ctx.server
        self._reading = threading.Lock()
        api = self.server.gui
        view = snap.network.view
        self._options = element_options(view)
        first = element_label(FIRST_SHOWN)
        if first not in self._options:
            first = next(iter(self._options))
        self._selected: net.Key = self._options[first]
        self._shown_version = -1
        self._slider_touched = -math.inf
        self._revert_buttons: dict[net.Key, viser.GuiButtonHandle] = {}

        with api.add_folder("Change a weight or bias"):
            self._build_weight(api, view, first)
        with api.add_folder("Add a synapse", expand_by_default=False):
            self._build_add(api, view)
        with api.add_folder("Teaching presets"):
            self._build_teaching(api)
        with api.add_folder("Changes from the paper's network") as self.changes_folder:
            self._build_changes(api, view)
        with api.add_folder("Network file"):
            self._build_file(api)

        self.network_panel = NetworkPanel(api, snap, plot_rows, self._selected)
        self._connect()

    def _build_weight(self, api: viser.GuiApi, view: net.NetworkView, first: str) -> None:
        """The chosen neuron or synapse: its value, undo, remove."""
        ctx = self.ctx
        self.element = ctx.add(api, decl.ELEMENT, choices=tuple(self._options), value=first)
        self.info = api.add_html(element_html(view, self._selected))
        self.value = ctx.add(api, decl.WEIGHT, value=self._value_of(view, self._selected))
        self.revert_one = ctx.add(api, decl.REVERT_ONE, icon=viser.Icon.ARROW_BACK_UP)
        self.remove_synapse = ctx.add(api, decl.REMOVE_SYNAPSE, icon=viser.Icon.TRASH, color="red")

    def _build_add(self, api: viser.GuiApi, view: net.NetworkView) -> None:
        """A new synapse: from, to, weight."""
        ctx = self.ctx
        names = view.names
        targets = tuple(n for n in names if n not in view.inputs)
        self.add_source = ctx.add(api, decl.ADD_SOURCE, choices=names, value=names[0])
        self.add_target = ctx.add(api, decl.ADD_TARGET, choices=targets, value=targets[-1])
        self.add_weight = ctx.add(api, decl.ADD_WEIGHT)
        self.add = ctx.add(api, decl.ADD_SYNAPSE, icon=viser.Icon.PLUS)

    def _build_teaching(self, api: viser.GuiApi) -> None:
        """One button per named edit of neuro.TEACHING."""
        self.teaching: dict[str, viser.GuiButtonHandle] = {
            name: self.ctx.add(
                api, decl.TEACHING, label=name, hint=TEACHING_HINTS.get(name, "A named edit.")
            )
            for name in neuro.TEACHING
        }

    def _build_changes(self, api: viser.GuiApi, view: net.NetworkView) -> None:
        """What differs from the paper's network, and Revert all."""
        self.changes = api.add_html(changes_html(view), order=0.0)
        self.revert_all = self.ctx.add(
            api, decl.REVERT_ALL, icon=viser.Icon.ARROW_BACK_UP, order=1000.0
        )

    def _build_file(self, api: viser.GuiApi) -> None:
        """Download and upload of the network as a TOML file."""
        self.download = self.ctx.add(api, NETWORK_DOWNLOAD, icon=viser.Icon.DOWNLOAD)
        self.upload = self.ctx.add(
            api, NETWORK_UPLOAD, icon=viser.Icon.UPLOAD, mime_type=".toml,text/plain"
        )

    # -- controls --------------------------------------------------------------------------

    def _connect(self) -> None:
        ctx = self.ctx
        forward_weight = ctx.forward("weight", self._weight_value)

        def weight(event: Any) -> None:
            if ctx.mirroring:
                return
            self._slider_touched = time.monotonic()
            forward_weight(event)

        self.value.on_update(weight)
        self.element.on_update(self._select)
        self.revert_one.on_click(ctx.forward("revert", lambda: self._selected))
        self.remove_synapse.on_click(ctx.forward("remove_synapse", lambda: self._selected))
        self.add.on_click(
            ctx.forward(
                "add_synapse",
                lambda: (self.add_source.value, self.add_target.value, self.add_weight.value),
            )
        )
        for name, button in self.teaching.items():
            button.on_click(ctx.forward("teaching", lambda n=name: n))
        self.revert_all.on_click(ctx.forward("revert_all", lambda: None))
        self.download.on_click(self._send_file)
        self.upload.on_upload(self._uploaded)
        self._describe()

    def _describe(self) -> None:
        """The gate's checks of the controls again, with their labels and options now."""
        respec = self.ctx.controls.respec
        respec(self.element, tuple(self._options))
        respec(self.add_source, tuple(self.add_source.options))
        respec(self.add_target, tuple(self.add_target.options))
        for handle in (
            self.value,
            self.add_weight,
            self.revert_one,
            self.remove_synapse,
            self.add,
            self.revert_all,
            self.download,
            *self.teaching.values(),
            *self._revert_buttons.values(),
            self.upload,
        ):
            respec(handle)

    def _weight_value(self) -> tuple[str, str, float]:
        source, target = self._selected
        return (source, target, self.ctx.current(self.value))

    def _select(self, event: Any) -> None:
        """A page chose another neuron or synapse: show it (nothing is requested)."""
        key = self._options.get(self.ctx.controls.event_value(event))
        if key is None:
            return
        self._selected = key
        self._show_selection(self.ctx.loop.latest.network.view, force=True)

    def _show_selection(self, view: net.NetworkView, force: bool = False) -> None:
        key = self._selected
        self.info.content = element_html(view, key)
        bias = key[0] == net.BIAS
        label = "Bias" if bias else "Weight"
        if self.value.label != label:
            self.value.label = label
        self.remove_synapse.disabled = bias or not view.editable
        self.revert_one.disabled = key not in view.changed
        value = self._value_of(view, key)
        quiet = time.monotonic() - self._slider_touched > SLIDER_QUIET_S
        if (force or quiet) and value is not None and self.value.value != round(value, 2):
            self.ctx.show(
                self.value, round(float(np.clip(value, decl.WEIGHT.lo, decl.WEIGHT.hi)), 2)
            )

    @staticmethod
    def _value_of(view: net.NetworkView, key: net.Key) -> float:
        if key[0] == net.BIAS:
            return next((float(n.bias) for n in view.neurons if n.name == key[1]), 0.0)
        w = view.weight(*key)
        return 0.0 if w is None else w

    def _send_file(self, event: Any) -> None:
        """The running network as a TOML file, to the page that asked."""
        view = self.ctx.loop.latest.network.view
        client = getattr(event, "client", None)
        if client is None or not view.editable:
            return
        data = neuro.files.dumps(view.controller).encode()
        refused = self.ctx.downloads.start(client, NETWORK_FILE, lambda: (len(data), iter([data])))
        if refused is not None:
            self.ctx.tell_once(client, "Download not started", refused)

    def _uploaded(self, event: Any) -> None:
        """A network file arrived (through the gate, within its size): read it, and run it or
        say in one line why not. Nothing changes for a bad file."""
        client = getattr(event, "client", None)
        target = getattr(event, "target", self.upload)
        uploaded = viser_private.uploaded(event, target)  # this page's, within MAX_NETWORK_BYTES
        controller = read_network_upload(self.ctx, client, uploaded, self._reading, "")
        if controller is None:
            return
        self.ctx.queue_network(controller, uploaded.name)

    # -- publishing ------------------------------------------------------------------------

    def publish(self, snap: Snapshot) -> None:
        """Show the installed network (rebuilt lists only when it changed), the live
        quantities and the diagram."""
        view = snap.network.view
        if view.version != self._shown_version:
            self._shown_version = view.version
            self._show_network(view)
        else:
            self._show_selection(view)
        self.network_panel.publish(snap, self._selected)

    def _show_network(self, view: net.NetworkView) -> None:
        ctx = self.ctx
        options = element_options(view)
        with ctx.mirrored():
            if tuple(options) != tuple(self._options):
                self._options = options
                if self._selected not in options.values():
                    self._selected = next(iter(options.values()))
                self.element.options = tuple(options)
                wanted = next(k for k, v in options.items() if v == self._selected)
                self.element.value = wanted
                names = view.names
                targets = tuple(n for n in names if n not in view.inputs)
                if tuple(self.add_source.options) != names:
                    self.add_source.options = names
                if tuple(self.add_target.options) != targets:
                    self.add_target.options = targets
            editing = (
                self.element,
                self.value,
                self.revert_one,
                self.add,
                self.add_source,
                self.add_target,
                self.add_weight,
                self.revert_all,
                self.download,
                *self.teaching.values(),
            )
            for handle in editing:
                handle.disabled = not view.editable
            self.revert_all.disabled = not view.changes
            self.changes.content = changes_html(view)
            self._show_revert_buttons(view)
        self._show_selection(view, force=True)
        self._describe()

    def _show_revert_buttons(self, view: net.NetworkView) -> None:
        """One button per change (the first MAX_REVERT_BUTTONS), labelled with the change;
        buttons are kept while their change lasts and relabelled when it changes."""
        wanted = {net.key_of(c): c for c in view.changes[:MAX_REVERT_BUTTONS]}
        for key in [k for k in self._revert_buttons if k not in wanted]:
            gone = self._revert_buttons.pop(key)
            self.ctx.controls.forget(gone)
            gone.remove()
        api = self.server.gui
        for i, (key, change) in enumerate(wanted.items()):
            label = "Undo " + net.change_text(change)
            button = self._revert_buttons.get(key)
            if button is None:
                with self.changes_folder:
                    button = self.ctx.add(
                        api,
                        decl.REVERT_CHANGE,
                        label=label,
                        icon=viser.Icon.ARROW_BACK_UP,
                        order=1.0 + i,
                    )
                button.on_click(self.ctx.forward("revert", lambda k=key: k))
                self._revert_buttons[key] = button
            elif button.label != label:
                button.label = label
            button.order = 1.0 + i

    def close(self) -> None:
        self.network_panel.close()
