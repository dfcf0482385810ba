"""The lab server: a viser server, the simulation loop and the publishers, started and stopped
together.

``Lab`` is what tests start on port 0 and stop; ``serve`` is what ``trisphere serve`` runs.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import signal
import sys
import threading
import webbrowser
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import viser

from app.deps import libc, viser_private
from app.scene.publisher import SCENE_HZ, ScenePublisher
from app.sim.loop import SimulationLoop
from app.sim.requests import SetCompare, SetNetwork
from app.sim.state import ControllerFactory, SimSettings, SimulationFactory
from app.sim.timeline import Timeline
from app.ui.context import ControlRegistry
from app.ui.gui import PLOT_HZ, STATUS_HZ, LabGui, PanelPublisher
from app.web import addresses
from app.web.gate.admission import Admission
from app.web.gate.hook import start_viser
from app.web.gate.limits import MAX_CONNECTIONS, TOKEN_PARAM
from app.web.gate.policy import Gate

log = logging.getLogger(__name__)

# How long a thread may hold the interpreter before another one gets its turn (Python's
# default is 5 ms). Under a flood the event loop and the GUI threads are busy; with 1 ms the
# simulation thread gets the interpreter back sooner and its periods run at most ~10 ms late
# instead of ~35 ms (scripts/attack.py, slider flood).
GIL_SWITCH_S = 0.001


class LocalViserServer(viser.ViserServer):
    """A viser server that refuses the share tunnel.

    viser honours a share request from any connected page, even with the Share button hidden;
    the lab controls a simulation on the user's machine and must not be published to an outside
    relay, so the request is refused here, on the server.
    """

    def request_share_url(self, verbose: bool = True) -> str | None:
        log.warning("refused a request to open a public share tunnel; the lab is served locally")
        return None


def default_controller(network: SetNetwork) -> Any:
    """``neuro.make_controller`` of the request's kind (a key of ``neuro.KINDS``). The module
    switches and the optional synapses belong to the network; the Braitenberg baseline has
    neither, so they are left out for it."""
    import neuro

    if network.kind == "braitenberg":
        return neuro.make_controller(network.kind)
    return neuro.make_controller(
        network.kind,
        without=set(network.without),
        optional_synapses=network.optional_synapses,
    )


MAX_SEED = 2**32 - 1
"""The largest seed of the lab's IR noise (``Lab(seed=)``, ``trisphere serve --seed``)."""


def default_simulation(settings: SimSettings, controller: Any) -> Any:
    """A ``robot.Simulation`` for the settings, driven by ``controller``."""
    import robot

    pose = None
    if settings.pose is not None:
        x, y, yaw_deg = settings.pose
        pose = (x, y, math.radians(yaw_deg))
    # The simulation records its trace; the loop moves each period's rows to its spool.
    return robot.Simulation(
        arena=settings.arena,
        wheels=settings.wheels,
        controller=controller,
        start=settings.posture,
        pose=pose,
        mechanics=settings.mechanics,
        arena_config=settings.arena_config,
        seed=settings.seed,
    )


def _robot_choices() -> tuple[
    tuple[str, ...], tuple[str, ...], tuple[str, ...], tuple[type[BaseException], ...]
]:
    """Arenas, wheel models, mechanics and the divergence exception the robot package offers."""
    import robot

    return (
        tuple(robot.ARENAS),
        tuple(robot.WHEEL_MODELS),
        tuple(robot.MECHANICS),
        (robot.SimulationDiverged,),
    )


def network_settings(controller: Any) -> SetNetwork:
    """The page's controller switches for a controller (e.g. read from a network file)."""
    from app.sim.network_edits import structure

    kind, without, optional = structure(controller)
    return SetNetwork(kind, without, optional)


def check_compare(
    compare: SetCompare, wheel_models: Sequence[str], mechanics_models: Sequence[str]
) -> None:
    """Refuse a second robot the lab cannot build (ValueError, one line)."""
    import neuro

    kinds = (*neuro.KINDS, "file")
    if compare.controller is not None and compare.controller not in kinds:
        raise ValueError(
            f"unknown controller to compare with {compare.controller!r}; choose from "
            f"{', '.join(neuro.KINDS)} or a network file"
        )
    if compare.controller == "file" and compare.network is None:
        raise ValueError("comparing with a network file needs the network read from it")
    if compare.wheels is not None and compare.wheels not in wheel_models:
        raise ValueError(
            f"unknown wheel model for the second robot {compare.wheels!r}; choose from "
            f"{', '.join(wheel_models)}"
        )
    if compare.mechanics is not None and compare.mechanics not in mechanics_models:
        raise ValueError(
            f"unknown mechanics for the second robot {compare.mechanics!r}; choose from "
            f"{', '.join(mechanics_models)}"
        )


def _check_choices(
    arena: str,
    wheels: str,
    mechanics: str,
    compare: SetCompare | None,
    arenas: Sequence[str],
    wheel_models: Sequence[str],
    mechanics_models: Sequence[str],
) -> None:
    """Raise ValueError for an arena, wheel model or mechanics the lab does not offer."""
    if arena not in arenas:
        raise ValueError(f"unknown arena {arena!r}; choose from {', '.join(arenas)}")
    if wheels not in wheel_models:
        raise ValueError(f"unknown wheel model {wheels!r}; choose from {', '.join(wheel_models)}")
    if mechanics not in mechanics_models:
        raise ValueError(
            f"unknown mechanics {mechanics!r}; choose from {', '.join(mechanics_models)}"
        )
    if compare is not None:
        check_compare(compare, wheel_models, mechanics_models)


def freeze_long_lived() -> None:
    """Keep what a started lab has built (modules, the model, the GUI: about 180,000 objects)
    out of Python's cyclic garbage collection from now on (``gc.freeze``; ``trisphere serve``
    calls it). A full collection walks every tracked object with the interpreter held: 150 ms
    over those, which made a control period that late whenever a page's work allocated enough
    to start one (a network file of 20,000 neurons did); over what is made later it takes
    milliseconds. What is frozen is never collected as a cycle: the first simulation, once a
    rebuild replaces it, stays (about 13 MB, once); refcounting still frees the rest."""
    gc.freeze()


class Lab:
    """The interactive lab: simulation, controller and browser GUI on one viser server.

    Args:
        host: interface to bind; 127.0.0.1 keeps the lab on this machine.
        port: TCP port; 0 picks a free one (see :attr:`port`).
        arena, wheels, mechanics: the initial arena, wheel model and mechanics.
        network: the controller to start with: a ``neuro.Controller``, a path to a network
            file or its TOML text (``neuro.as_controller``); default the paper's.
        compare: start with a second robot beside the first (``app.sim.compare``).
        make_simulation, make_controller: factories (defaults: ``robot`` and ``neuro``).
        arenas, wheel_models, mechanics_models: choices offered in the GUI (defaults: from
            ``robot``).
        environment_map: the HDRI lighting (off by default: under software WebGL it blocks
            the page for seconds and its reflections cost every frame).
        shadows: shadows of the default lights (off by default: a second render pass, about
            3x the cost of a frame under software WebGL; the page can switch them on).
        control_hz: control updates per second (default ``neuro.CONTROL_HZ``).
        trace_dir: keep every recorded trace part (CSV, and the state of every row) in this
            folder, and the second robot's (compare) in its ``second-robot`` folder; by
            default they live in a temporary folder removed at :meth:`stop` (download them
            first).
        require_token: the page and its websocket must present the run's random token
            (:attr:`token`, part of :attr:`url`); turning it off is allowed only on a loopback
            host, where any other local user and any web page relying on a rebound name can
            still reach the lab's address.
        max_connections: websockets served at once.
        seed: the IR sensors' noise of every simulation the lab builds (0..2**32-1); equal
            seeds give equal runs.
        allow_hosts: more names the page may be reached under (a reverse proxy's, another name
            of this machine), on any port; loopback names on any port are always served, so
            an SSH tunnel needs none. Each one opens the lab to pages served under that name,
            so name only hosts you control.

    Example:
        >>> lab = Lab(port=0).start()
        >>> lab.url
        'http://127.0.0.1:...'
        >>> lab.stop()
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        arena: str = "flat",
        wheels: str = "friction",
        *,
        mechanics: str = "lab",
        network: Any = None,
        compare: SetCompare | None = None,
        make_simulation: SimulationFactory | None = None,
        make_controller: ControllerFactory | None = None,
        arenas: Sequence[str] | None = None,
        wheel_models: Sequence[str] | None = None,
        mechanics_models: Sequence[str] | None = None,
        divergence_errors: tuple[type[BaseException], ...] | None = None,
        environment_map: bool = False,
        shadows: bool = False,
        control_hz: float | None = None,
        scene_hz: float = SCENE_HZ,
        plot_hz: float = PLOT_HZ,
        status_hz: float = STATUS_HZ,
        trace_dir: str | None = None,
        require_token: bool = True,
        max_connections: int = MAX_CONNECTIONS,
        allow_hosts: Sequence[str] = (),
        seed: int = 0,
    ) -> None:
        if isinstance(allow_hosts, str):
            allow_hosts = (allow_hosts,)
        allowed = tuple(addresses.check_host_name(name, "allow_hosts") for name in allow_hosts)
        if not require_token and not addresses.is_loopback(host):
            raise ValueError(
                f"the token can be turned off only on a loopback host, not on {host!r}"
            )
        if make_simulation is None or arenas is None or wheel_models is None:
            robot_arenas, robot_wheels, robot_mechanics, robot_errors = _robot_choices()
            arenas = robot_arenas if arenas is None else arenas
            wheel_models = robot_wheels if wheel_models is None else wheel_models
            if mechanics_models is None:
                mechanics_models = robot_mechanics
            divergence_errors = robot_errors if divergence_errors is None else divergence_errors
        if mechanics_models is None:
            mechanics_models = (mechanics,)
        if control_hz is None:
            import neuro

            control_hz = float(neuro.CONTROL_HZ)
        _check_choices(arena, wheels, mechanics, compare, arenas, wheel_models, mechanics_models)
        self.host = host
        self.requested_port = port
        self.arenas = tuple(arenas)
        self.wheel_models = tuple(wheel_models)
        self.mechanics_models = tuple(mechanics_models)
        self.environment_map = environment_map
        self.shadows = shadows
        self.scene_hz, self.plot_hz, self.status_hz = scene_hz, plot_hz, status_hz
        make_controller = make_controller or default_controller
        self._make_controller = make_controller
        self._make_simulation = make_simulation or default_simulation
        self._divergence_errors = divergence_errors or ()
        if network is not None:
            import neuro

            network = neuro.as_controller(network, "network")
        self._network = network
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"seed must be an integer in 0..{MAX_SEED}, got {seed!r}")
        self._settings = SimSettings(arena=arena, wheels=wheels, mechanics=mechanics, seed=seed)
        if network is not None:
            self._settings = replace(self._settings, network=network_settings(network))
        if compare is not None and compare.controller:
            self._settings = replace(self._settings, compare=compare)
        self._control_hz = control_hz
        self._trace_dir = trace_dir
        self.token = Admission.new_token() if require_token else None
        self.allow_hosts = allowed
        # What each control takes from a page: the gate checks every message against it,
        # and the panels register their controls in it.
        self.controls = ControlRegistry()
        self.gate = Gate(
            self.token,
            host=host,
            extra_hosts=self.allow_hosts,
            max_connections=max_connections,
            validator=self.controls.check_update,
            upload_validator=self.controls.check_upload,
            scene_validator=self.controls.check_gesture,
        )
        self.server: viser.ViserServer | None = None
        self.loop: SimulationLoop | None = None
        self.timeline: Timeline | None = None
        self.scene: ScenePublisher | None = None
        self.gui: LabGui | None = None
        self.panel: PanelPublisher | None = None
        self._stopped = threading.Event()

    # -- lifecycle -------------------------------------------------------------------------

    def start(self) -> Lab:
        """Build the simulation, open the server and start the threads; returns self.

        Raises:
            addresses.AddressError: the host does not resolve or cannot be bound here.
        """
        bind_host = addresses.bind_address(self.host)
        addresses.check_port(bind_host, self.requested_port)
        self.gate.admission.allow(bind_host)
        libc.fix_mmap_threshold()  # a rebuilt model's buffers go back to the OS when freed
        self.loop = SimulationLoop(
            self._make_simulation,
            self._make_controller,
            self._settings,
            control_hz=self._control_hz,
            divergence_errors=self._divergence_errors,
            trace_dir=self._trace_dir,
            network=self._network,
        )
        if not addresses.is_loopback(self.host):
            log.warning(
                "serving on %s: anyone who can reach this machine on that interface can "
                "see and control the lab",
                self.host,
            )
        viser_private.quiet_stop_line()
        self.server = start_viser(
            self.gate,
            LocalViserServer,
            host=bind_host,
            port=self.requested_port,
            label="Trisphere lab",
            verbose=False,
        )
        self.server.gui.configure_theme(
            show_share_button=False,
            control_width="large",
            show_logo=False,
            titlebar_content=None,
        )
        self.server.initial_camera.position = (0.55, -0.75, 0.45)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.05)
        self.timeline = Timeline(self.loop)
        self.scene = ScenePublisher(
            self.server,
            self.loop,
            hz=self.scene_hz,
            environment_map=self.environment_map,
            shadows=self.shadows,
            timeline=self.timeline,
        )
        self.gui = LabGui(
            self.server,
            self.loop,
            self.scene,
            self.controls,
            arenas=self.arenas,
            wheel_models=self.wheel_models,
            mechanics=self.mechanics_models,
            timeline=self.timeline,
            expect_render=self.gate.expect_render,
        )
        self.panel = PanelPublisher(self.gui, plot_hz=self.plot_hz, status_hz=self.status_hz)
        panel = self.panel
        self.server.on_client_disconnect(lambda _client: panel.trim_soon())
        self.loop.start()
        self.scene.start()
        self.panel.start()
        if self.port != self.requested_port and self.requested_port != 0:
            log.warning("port %d was busy; serving on %d instead", self.requested_port, self.port)
        return self

    def open_run(self, trace: Any, name: str) -> None:
        """Replay a saved run (a ``robot.Trace`` with state) in every page, paused at its
        first row.

        Raises:
            app.sim.replay.ReplayError: the lab cannot show it (see ``app.sim.replay.prepare``).
        """
        from app.sim import replay

        assert self.loop is not None and self.timeline is not None, "start() the lab first"
        loop = self.loop
        recording = replay.prepare(
            trace, name, loop.latest, loop.make_simulation, loop.make_controller
        )
        self.timeline.open(recording)

    def stop(self) -> None:
        """Stop the threads and the server; safe to call twice."""
        if self._stopped.is_set():
            return
        self._stopped.set()
        for part in (self.panel, self.scene, self.loop):
            if part is not None:
                part.stop()
        if self.gui is not None:
            self.gui.editor.close()
        if self.server is not None:
            self.server.stop()

    def __enter__(self) -> Lab:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- introspection ---------------------------------------------------------------------

    @property
    def port(self) -> int:
        assert self.server is not None, "start() the lab first"
        return self.server.get_port()

    @property
    def address(self) -> str:
        """``http://host:port``, the lab's origin (without the token)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        if host == "0.0.0.0":
            host = "127.0.0.1"
        elif host == "[::]":
            host = "[::1]"
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The address to open: the origin with the run's token (``/?token=...``)."""
        if self.token is None:
            return self.address
        return f"{self.address}/?{TOKEN_PARAM}={self.token}"

    def trace(self, rows: int | None = None) -> Any:
        """The live lab's recorded rows as a pandas DataFrame, in the schema of
        ``robot.Trace.to_pandas()`` (the run's metadata in ``df.attrs["trisphere"]``): the
        newest ``rows`` rows (default every row still kept) of the current run, the rows since
        the last rebuild (a new arena, wheel model or controller kind begins a new run).
        ``lab.loop.spool.last(n)`` gives them as a ``robot.Trace`` with each row's state, for
        ``Simulation.restore``."""
        assert self.loop is not None, "start() the lab first"
        spool = self.loop.spool
        want = len(spool) if rows is None else int(rows)
        if want < 0:
            raise ValueError(f"rows must be >= 0, got {rows!r}")
        return spool.last(want).to_pandas()

    def show(self, height: int = 640, width: str = "100%") -> Any:
        """Show the live lab in a Jupyter cell (an ``<iframe>`` of its page, opened with a
        single-use ticket, :mod:`app.notebook`). In IPython the view is displayed and None
        returned; elsewhere the :class:`app.notebook.LabView` is returned (its
        ``_repr_html_`` is the frame)."""
        from app.notebook import LabView

        assert self.server is not None, "start() the lab first"
        from app.web.gate.limits import EMBED_PARAM

        view = LabView(
            f"{self.address}/?{EMBED_PARAM}={self.gate.admission.embed_ticket()}", height, width
        )
        try:
            from IPython import get_ipython
            from IPython.display import display
        except ImportError:
            return view
        if get_ipython() is None:
            return view
        display(view)
        return None

    def __repr__(self) -> str:
        if self.server is None:
            return f"<Lab not started (host {self.host}, port {self.requested_port})>"
        state = "stopped" if self._stopped.is_set() else "running"
        return f"<Lab {state} at {self.address} (open lab.url, or lab.show() in a notebook)>"

    def rates(self) -> dict[str, float]:
        """Measured rates: real-time factor, scene and plot updates per second."""
        import time

        now = time.perf_counter()
        assert self.loop and self.scene and self.panel
        return {
            "rtf": self.loop.latest.clock.rtf,
            "scene_hz": self.scene.frames.rate(now),
            "plot_hz": self.panel.plot_updates.rate(now),
        }


def open_in_browser(url: str) -> str:
    """Open ``url`` in the user's browser without putting it on a command line.

    A browser started with the URL as an argument shows the token to every user of the
    machine (``/proc/PID/cmdline``); a file only the user can read that redirects to the URL
    does not, as Jupyter does it.
    """
    import html
    import tempfile

    fd, path = tempfile.mkstemp(prefix="trisphere-open-", suffix=".html")  # mode 0600
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(
            f'<!doctype html><meta http-equiv="refresh" content="0;url={html.escape(url)}">'
            f'<a href="{html.escape(url)}">Open the Trisphere lab</a>'
        )
    webbrowser.open(f"file://{path}")
    return path


def serve(
    host: str = "127.0.0.1",
    port: int = 8080,
    arena: str = "flat",
    wheels: str = "friction",
    mechanics: str = "lab",
    network: Any = None,
    open_browser: bool = False,
    trace_dir: str | None = None,
    require_token: bool = True,
    max_connections: int = MAX_CONNECTIONS,
    replay: tuple[Any, str] | None = None,
    compare: SetCompare | None = None,
    allow_hosts: Sequence[str] = (),
    seed: int = 0,
) -> None:
    """Run the lab until Ctrl-C or SIGTERM, printing the URL it serves (with its token);
    with ``replay`` (a saved run's trace and name), showing that run."""
    sys.setswitchinterval(GIL_SWITCH_S)
    lab = Lab(
        host=host,
        port=port,
        arena=arena,
        wheels=wheels,
        mechanics=mechanics,
        network=network,
        compare=compare,
        trace_dir=trace_dir,
        require_token=require_token,
        max_connections=max_connections,
        allow_hosts=allow_hosts,
        seed=seed,
    ).start()
    freeze_long_lived()
    done = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        if signum == signal.SIGINT and done.is_set():
            raise KeyboardInterrupt  # a second Ctrl-C while the lab stops: quit at once
        done.set()

    # Ctrl-C and SIGTERM both set ``done``; the main thread then stops the lab. Ctrl-C does
    # not rely on Python's own handler (a KeyboardInterrupt raised wherever the main thread
    # is), which Python installs only if SIGINT was at its default when it started.
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    opener = None
    # From here on a signal stops the lab: one that arrives while the banner is printed must
    # not leave the lab's threads running.
    try:
        if replay is not None:
            lab.open_run(*replay)
        print(f"Trisphere lab running at {lab.url}  (Ctrl-C to stop)", flush=True)
        if replay is not None:
            print(f"Replaying {replay[1]} ({len(replay[0])} rows)", flush=True)
        elif network is not None:
            print(f"Running the network {network.name!r}", flush=True)
        if compare is not None and compare.controller:
            from app.sim.compare import describe

            print(f"Comparing with a second robot: {describe(compare)}", flush=True)
        if trace_dir is not None:
            print(f"Recording every trace (CSV and state) in {trace_dir}", flush=True)
        opener = open_in_browser(lab.url) if open_browser else None
        while not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        lab.stop()
        if opener is not None:
            os.unlink(opener)  # it holds the token
