"""Saved runs: a Parquet trace (``robot.Trace.to_parquet``: rows, state and metadata) opened
in the lab for replay, and written from the lab for download.

A file is checked before anything changes: it must be a trace of a format this version reads
(``robot.Trace.load``), with the simulation's state, and of the model the lab builds for the
arena, wheels and mechanics it names (the model fingerprint in its metadata). Whatever is
wrong is one line (:class:`ReplayError`); the running lab is left as it was.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from app.sim import network_edits as net
from app.sim.protocols import SimulationLike
from app.sim.requests import POSE_RANGE_M, START_POSTURES, SetNetwork
from app.sim.state import SimSettings, SimulationFactory, Snapshot
from app.sim.timeline import Recording
from neuro import ControllerLike

CHUNK_BYTES = 256 * 1024
_views = iter(range(-1, -(1 << 62), -1))  # network view versions of saved runs


class ReplayError(ValueError):
    """A saved run that cannot be replayed; the message is one line naming the file."""


def _one_line(text: str, limit: int = 300) -> str:
    return " ".join(str(text).split())[:limit]


def safe_name(filename: Any) -> str:
    """A page's file name as it may be shown and logged (its last part, printable, short)."""
    text = filename if isinstance(filename, str) else ""
    text = "".join(c for c in text.replace("\\", "/").rsplit("/", 1)[-1] if c.isprintable())
    return text[:60] or "the file"


def read_run(path: str | os.PathLike[str], name: str | None = None) -> Any:
    """The trace of a saved run, with its state.

    Raises:
        ReplayError: the file cannot be read, is not a trace, is damaged, is of a newer
            format, or has no state (a CSV).
    """
    import robot

    name = name or Path(path).name
    try:
        trace = robot.Trace.load(path)
    except ValueError as exc:
        raise ReplayError(_one_line(str(exc).replace(os.fspath(path), name))) from None
    except Exception as exc:  # pyarrow and pandas raise many kinds on a damaged file
        raise ReplayError(f"{name}: not a readable trace ({_one_line(str(exc), 120)})") from None
    if trace.state_size == 0 or len(trace) == 0:
        raise ReplayError(
            f"{name}: no simulation state in this file (a CSV keeps only the table; "
            "download the run as Parquet to replay it)"
        )
    return trace


def read_bytes(name: str, content: bytes) -> Any:
    """:func:`read_run` of a file's content (an upload)."""
    fd, path = tempfile.mkstemp(prefix="trisphere-run-", suffix=".parquet")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(content)
        return read_run(path, name)
    finally:
        os.unlink(path)


def settings_of(meta: dict[str, Any], current: SimSettings, name: str = "the run") -> SimSettings:
    """The settings a saved run was recorded with (the current ones where it says nothing).

    Raises:
        ReplayError: a start pose that is not three finite numbers within the range a page's
            start pose has (``app.sim.requests.POSE_RANGE_M``; the heading in radians).
    """
    posture = meta.get("start", current.posture)
    pose = current.pose
    start = meta.get("start_pose")
    if start is not None:
        ok = isinstance(start, list | tuple) and len(start) == 3
        ok = ok and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in start
        )
        if not ok or not all(abs(v) <= POSE_RANGE_M for v in start[:2]):
            raise ReplayError(
                f"{name}: its start pose must be x, y (m, within {POSE_RANGE_M:g}) and a "
                f"heading (rad), finite numbers, not {start!r:.60}"
            )
        x, y, yaw = (float(v) for v in start)
        pose = (x, y, math.degrees(yaw))
    config = current.arena_config
    raw = meta.get("arena_config")
    if isinstance(raw, dict):  # a corner's angle, an obstacle layout: part of the model
        from robot import ArenaConfig

        # A config this version cannot build is left out: the fingerprint check then says
        # the model is another.
        with contextlib.suppress(TypeError, ValueError):
            config = ArenaConfig(**raw)
    seed = meta.get("seed")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        seed = current.seed  # Simulation.restore takes the trace's own seed in any case
    return replace(
        current,
        seed=seed,
        arena_config=config,
        arena=str(meta.get("arena", current.arena)),
        wheels=str(meta.get("wheels", current.wheels)),
        mechanics=str(meta.get("mechanics", current.mechanics)),
        posture=posture if posture in START_POSTURES else current.posture,
        pose=pose,
    )


def controller_of(meta: dict[str, Any], name: str, make_controller: Callable[..., Any]) -> Any:
    """The controller a saved run ran: its network file when it has one, else its kind."""
    import neuro

    info = meta.get("controller") or {}
    toml = info.get("network_toml") if isinstance(info, dict) else None
    if isinstance(toml, str):
        try:
            return neuro.files.loads(toml, f"{name} (its network)")
        except ValueError as exc:
            raise ReplayError(_one_line(str(exc))) from None
    kind = info.get("kind") if isinstance(info, dict) else None
    return make_controller(SetNetwork(kind if kind in neuro.KINDS else "network"))


def describe(controller: ControllerLike) -> dict[str, Any]:
    """The snapshot's network fields that show a controller (as the loop describes its own;
    ``app.sim.state.NetworkState``)."""
    groups = {str(k): tuple(v) for k, v in controller.groups.items()}
    connections = tuple((str(s), str(t), float(w)) for s, t, w in controller.connections)
    return {
        "controller_name": controller.name,
        "groups": groups,
        "connections": connections,
        "view": net.make_view(controller, next(_views)),
    }


def simulation_for(
    trace: Any,
    name: str,
    current: SimSettings,
    make_simulation: SimulationFactory,
    make_controller: Callable[..., Any],
) -> tuple[SimulationLike, SimSettings, Any]:
    """(simulation, settings, controller) for a saved run: its model, built as the lab
    builds models, driven by the controller it ran.

    Raises:
        ReplayError: the lab cannot build the run's model (an arena or wheel model it does not
            have), or the model it builds is not the one the run was recorded on.
    """
    meta = trace.meta
    controller = controller_of(meta, name, make_controller)
    settings = settings_of(meta, current, name)
    try:
        sim = make_simulation(settings, controller)
    except Exception as exc:  # an unknown arena, a model MuJoCo refuses
        why = _one_line(str(exc), 160)
        raise ReplayError(f"{name}: the lab cannot build its model ({why})") from None
    recorded = (meta.get("model") or {}).get("fingerprint")
    built = sim.fingerprint
    if recorded is None or recorded != built:
        raise ReplayError(
            f"{name}: recorded on another model (fingerprint {recorded}); for arena "
            f"{settings.arena}, wheels {settings.wheels} and mechanics {settings.mechanics} "
            f"this lab builds {built}"
        )
    settings = replace(settings, network=SetNetwork(*net.structure(controller)))
    return sim, settings, controller


def prepare(
    trace: Any,
    name: str,
    base: Snapshot,
    make_simulation: SimulationFactory,
    make_controller: Callable[..., Any],
) -> Recording:
    """A saved run ready to show, with a simulation of its model to resume it in
    (:func:`simulation_for`; raises :class:`ReplayError` as it does)."""
    sim, settings, controller = simulation_for(
        trace, name, base.settings, make_simulation, make_controller
    )
    shown = replace(base, settings=settings, network=replace(base.network, **describe(controller)))
    return Recording(
        trace,
        sim.model,
        origin="replay",
        base=shown,
        generation=0,
        name=name,
        simulation=sim,
        controller=controller,
    )


def parquet_source(trace: Any) -> tuple[int, Iterator[bytes]]:
    """A trace as a Parquet file for ``Downloads``: (size, chunks), written to a temporary
    file (removed once sent) on the download's own thread."""
    fd, path = tempfile.mkstemp(prefix="trisphere-run-", suffix=".parquet")
    os.close(fd)
    try:
        trace.to_parquet(path)
        size = os.path.getsize(path)
        f = open(path, "rb")  # noqa: SIM115 (closed by the generator)
    except BaseException:
        os.unlink(path)
        raise

    def chunks() -> Iterator[bytes]:
        try:
            while block := f.read(CHUNK_BYTES):
                yield block
        finally:
            f.close()
            os.unlink(path)

    return size, chunks()
