"""The lab server's cost, with one headless websocket client connected.

Starts a :class:`app.Lab` on a free port with the robot driving forward, connects one
:class:`app.wsclient.ViserClient` (a tab without a renderer: it receives every scene and plot
update but draws nothing) and measures over a wall-clock window: the real-time factor, scene
frames and plot updates pushed per second, and the server's CPU time (every thread of this
process: simulation, publishers, viser's event loop, less the client's own two threads) per
simulated second and per scene frame.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

from app.server import Lab
from app.wsclient import ViserClient


@dataclass(frozen=True)
class LabBench:
    wheels: str
    wall_s: float
    sim_s: float
    realtime_factor: float
    scene_hz: float
    plot_hz: float
    cpu_s_per_sim_s: float
    cpu_ms_per_frame: float
    bytes_per_s_to_client: float

    def as_dict(self) -> dict[str, float | str]:
        return asdict(self)


def measure(seconds: float = 20.0, wheels: str = "friction", warmup: float = 3.0) -> LabBench:
    """Run the lab for ``warmup`` + ``seconds`` of wall time and measure the second part."""
    lab = Lab(port=0, arena="flat", wheels=wheels, environment_map=False).start()
    try:
        with ViserClient(lab.url, keep=False) as client:
            client.find_gui("I3 wheels/legs", timeout=30)
            time.sleep(warmup)
            assert lab.loop and lab.scene
            sim0, wall0 = lab.loop.latest.sim_time, time.perf_counter()
            cpu0 = time.process_time() - client.cpu_seconds()
            frames0, bytes0 = lab.scene.frames.total, client.received_bytes
            plots0 = lab.panel.plot_updates.total if lab.panel else 0
            time.sleep(seconds)
            wall = time.perf_counter() - wall0
            cpu = time.process_time() - client.cpu_seconds() - cpu0
            sim = lab.loop.latest.sim_time - sim0
            frames = lab.scene.frames.total - frames0
            plots = (lab.panel.plot_updates.total if lab.panel else 0) - plots0
            sent = client.received_bytes - bytes0
    finally:
        lab.stop()
    return LabBench(
        wheels=wheels,
        wall_s=wall,
        sim_s=sim,
        realtime_factor=sim / wall,
        scene_hz=frames / wall,
        plot_hz=plots / wall,
        cpu_s_per_sim_s=cpu / sim if sim > 0 else float("nan"),
        cpu_ms_per_frame=cpu / frames * 1e3 if frames else float("nan"),
        bytes_per_s_to_client=sent / wall,
    )


def format_table(results: list[LabBench]) -> str:
    lines = [
        "| wheels | real-time factor | scene frames/s | plot updates/s | server CPU s per "
        "simulated s | server CPU ms per frame | kB/s to the client |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.wheels} | {r.realtime_factor:.3f} | {r.scene_hz:.1f} | {r.plot_hz:.1f} | "
            f"{r.cpu_s_per_sim_s:.3f} | {r.cpu_ms_per_frame:.2f} | "
            f"{r.bytes_per_s_to_client / 1e3:.0f} |"
        )
    return "\n".join(lines)
