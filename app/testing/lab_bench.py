"""The lab server's cost, with 1 and with 10 headless websocket clients connected.

Starts a :class:`app.Lab` on a free port with the robot driving forward and connects
:class:`app.testing.wsclient.ViserClient` tabs without a renderer (they receive every scene and plot
update but draw nothing; all but one only count what arrives, so that ten of them cost the
machine little). Over a wall-clock window it measures the real-time factor, scene frames and
plot updates pushed per second (and per simulated second, which the machine's load does not
change), the bytes each client received on the wire (TCP payload, compressed, from the
kernel's ``tcp_info``) and before decompression, and the server's CPU time per simulated
second (every thread of this process less the clients' own). Then it measures the
input-to-motor latency: the wall time from a page's switch message (I4, dormant) to the first
trace row whose motor neuron M7 (I4's direct synapse) has turned, repeated at random phases of
the control period.
"""

from __future__ import annotations

import gc
import os
import random
import statistics
import sys
import time
from dataclasses import asdict, dataclass

from app.server import GIL_SWITCH_S, Lab, freeze_long_lived
from app.testing.wsclient import ViserClient, wait_for

CLIENT_COUNTS = (1, 10)
LATENCY_TRIALS = 10
LATENCY_POLL_S = 0.0005  # the trace is polled this often: far below a control period
LATENCY_TIMEOUT_S = 1.0


@dataclass(frozen=True)
class LabBench:
    clients: int
    wheels: str
    wall_s: float
    sim_s: float
    realtime_factor: float
    scene_hz: float
    plot_hz: float
    scene_frames_per_sim_s: float
    plot_updates_per_sim_s: float
    server_cpu_s_per_sim_s: float
    cpu_ms_per_frame: float
    bytes_per_s_to_client: float  # on the wire, the mean over the clients
    payload_bytes_per_s_to_client: float  # the same before the websocket's compression
    input_to_motor_ms_median: float
    input_to_motor_ms_max: float
    control_period_ms: float
    load_average: float

    def as_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


def measure(
    seconds: float = 20.0,
    wheels: str = "friction",
    warmup: float = 3.0,
    clients: int = 1,
    latency_trials: int = LATENCY_TRIALS,
) -> LabBench:
    """Run the lab with ``clients`` tabs for ``warmup`` + ``seconds`` of wall time, measure the
    second part, then the input-to-motor latency (``latency_trials`` switch flips)."""
    from app.ui.switches import SWITCHES

    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_S)  # as trisphere serve runs the lab
    lab = Lab(port=0, arena="flat", wheels=wheels).start()
    freeze_long_lived()  # as trisphere serve runs the lab
    tabs: list[ViserClient] = []
    try:
        tabs.append(ViserClient(lab.url, keep=False))
        switch = tabs[0].find_gui(SWITCHES["I4"][0], timeout=30)
        tabs += [ViserClient(lab.url, keep=False, decode=False) for _ in range(clients - 1)]
        server = lab.server
        assert server is not None
        wait_for(lambda: len(server.get_clients()) >= clients, 30)
        time.sleep(warmup)
        assert lab.loop and lab.scene and lab.panel
        load = os.getloadavg()[0]
        sim0, wall0 = lab.loop.latest.clock.sim_time, time.perf_counter()
        cpu0 = time.process_time() - sum(t.cpu_seconds() for t in tabs)
        frames0, plots0 = lab.scene.frames.total, lab.panel.plot_updates.total
        wire0 = [t.wire_bytes() for t in tabs]
        payload0 = [t.received_bytes for t in tabs]
        time.sleep(seconds)
        wall = time.perf_counter() - wall0
        cpu = time.process_time() - sum(t.cpu_seconds() for t in tabs) - cpu0
        sim = lab.loop.latest.clock.sim_time - sim0
        frames = lab.scene.frames.total - frames0
        plots = lab.panel.plot_updates.total - plots0
        wire = statistics.mean(t.wire_bytes() - w for t, w in zip(tabs, wire0, strict=True))
        payload = statistics.mean(t.received_bytes - b for t, b in zip(tabs, payload0, strict=True))
        load = max(load, os.getloadavg()[0])
        latencies = input_to_motor(lab, tabs[0], switch, latency_trials)
    finally:
        for t in tabs:
            t.close()
        lab.stop()
        sys.setswitchinterval(switch_interval)
        gc.unfreeze()
    return LabBench(
        clients=clients,
        wheels=wheels,
        wall_s=wall,
        sim_s=sim,
        realtime_factor=sim / wall,
        scene_hz=frames / wall,
        plot_hz=plots / wall,
        scene_frames_per_sim_s=frames / sim if sim > 0 else float("nan"),
        plot_updates_per_sim_s=plots / sim if sim > 0 else float("nan"),
        server_cpu_s_per_sim_s=cpu / sim if sim > 0 else float("nan"),
        cpu_ms_per_frame=cpu / frames * 1e3 if frames else float("nan"),
        bytes_per_s_to_client=wire / wall,
        payload_bytes_per_s_to_client=payload / wall,
        input_to_motor_ms_median=statistics.median(latencies) * 1e3 if latencies else float("nan"),
        input_to_motor_ms_max=max(latencies) * 1e3 if latencies else float("nan"),
        control_period_ms=lab.loop.dt * 1e3,
        load_average=load,
    )


def input_to_motor(lab: Lab, tab: ViserClient, switch: str, trials: int) -> list[float]:
    """Seconds from sending the I4 switch (alternately on and off) to the first recorded row
    in which M7 has moved towards the new state, one figure per flip that arrived."""
    assert lab.loop is not None
    window = lab.loop.plot_window
    i4, m7 = window.index["I4"], window.index["M7"]
    rng = random.Random(0)
    out = []
    on = lab.loop.latest.network.inputs[3] < 0.5
    for _ in range(trials):
        time.sleep(0.3 + rng.uniform(0.0, lab.loop.dt))  # a random phase of the period
        count0, rows = window.arrays()
        before = rows[-1, m7]
        t0 = time.perf_counter()
        tab.set_value(switch, on)
        deadline = t0 + LATENCY_TIMEOUT_S
        while time.perf_counter() < deadline:
            count, rows = window.arrays()
            new = rows[max(0, len(rows) - (count - count0)) :] if count > count0 else rows[:0]
            hit = [r for r in new if (r[i4] >= 0.5) == on and abs(r[m7] - before) > 0.05]
            if hit:
                out.append(time.perf_counter() - t0)
                break
            time.sleep(LATENCY_POLL_S)
        on = not on
    return out


def measure_all(seconds: float, wheels: str = "friction") -> list[LabBench]:
    """:func:`measure` for every count in CLIENT_COUNTS."""
    return [measure(seconds, wheels, clients=n) for n in CLIENT_COUNTS]


def format_table(results: list[LabBench]) -> str:
    lines = [
        "| clients | real-time factor | scene frames/s | plot updates/s | kB/s to each client "
        "(wire; before compression) | server CPU s per simulated s | input to M7, ms "
        "(median; max) | load avg |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.clients} | {r.realtime_factor:.3f} | {r.scene_hz:.1f} | {r.plot_hz:.1f} | "
            f"{r.bytes_per_s_to_client / 1e3:.0f}; {r.payload_bytes_per_s_to_client / 1e3:.0f} | "
            f"{r.server_cpu_s_per_sim_s:.3f} | {r.input_to_motor_ms_median:.0f}; "
            f"{r.input_to_motor_ms_max:.0f} | {r.load_average:.2f} |"
        )
    return "\n".join(lines)
