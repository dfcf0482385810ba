"""Measure the lab's performance with one real browser connected.

Starts the lab on a free port, opens it in Debian's chromium (headless, software WebGL, driven
by playwright) and records, while the robot drives on wheels and then walks on its legs:

* the real-time factor (simulated seconds per wall second), overall and per window;
* scene and plot updates pushed per second by the server;
* the server's CPU time per simulated second (all threads of this process: simulation,
  publishers, viser's event loop);
* frames the page drew per second (three.js's render count, ``renderer.info.render.frame``,
  which viser exposes to tests; the page renders on demand, so a frame is drawn for each scene
  update it can keep up with) and the WebGL renderer it reports (SwiftShader here).

The page is the default one: no environment map and no shadows (``--environment-map`` and
``--shadows`` turn them on), the 3D view at half resolution under software WebGL
and without multisampling under software WebGL (``app.web.index_page``; ``--fixed-dpr R`` opens it
with ``?fixedDpr=R``, the URL's own choice, which keeps viser's antialiasing) and the robot's
meshes at the triangle budget of ``app.scene.mesh_detail`` (``--triangles-per-m2``).
``--without PART ...`` takes parts away to show what a frame costs (docs/benchmarks.md's table
of the page's cost).

Usage: .venv/bin/python scripts/bench_lab.py [--seconds 30] [--arena flat] [--wheels friction]
       [--fixed-dpr R] [--without budget robot floor] [--network-panel-open]
       [--triangles-per-m2 N]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app import Lab  # noqa: E402
from app.cli.options import number_in  # noqa: E402
from app.deps import mjviser_private  # noqa: E402
from app.scene import mesh_detail  # noqa: E402
from app.testing.browser import ANTIALIAS_JS, CHROMIUM, CHROMIUM_FLAGS, FRAMES_JS, RENDERER_JS  # noqa: E402

WINDOW_S = 5.0  # real-time factor windows: long enough that 40 ms steps quantise it to < 1 %


def main() -> int:
    args = _parse_args()
    with contextlib.redirect_stdout(sys.stderr):  # viser's own lines; stdout is the figures
        run = _measure(args)
    figures = _figures(args, run)
    if args.verbose:
        _print_samples(run.samples)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        _print_figures(args, figures, run.wall, run.sim)
    return 0


def _parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="measured wall time")
    parser.add_argument("--arena", default="flat")
    parser.add_argument("--wheels", default="friction")
    parser.add_argument(
        "--environment-map",
        action="store_true",
        help="keep the HDRI lighting (slow under software WebGL)",
    )
    parser.add_argument("--shadows", action="store_true", help="start with shadows on")
    parser.add_argument(
        "--fixed-dpr",
        type=number_in(0.05, 4.0),
        default=None,
        help="open the page with ?fixedDpr=R, e.g. 1 for full resolution (a URL that chooses "
        "its resolution keeps viser's antialiasing; by default, under software WebGL, the page "
        "starts at half resolution without it)",
    )
    parser.add_argument(
        "--without",
        nargs="*",
        choices=tuple(PARTS),
        default=(),
        help="take parts away to see what a frame costs: "
        + "; ".join(f"{k}: {v[0]}" for k, v in PARTS.items()),
    )
    parser.add_argument(
        "--network-panel-open",
        action="store_true",
        help="open the network panel (it starts minimised: open, it leaves a 1280-pixel page "
        "no 3D view)",
    )
    parser.add_argument(
        "--triangles-per-m2",
        type=float,
        default=None,
        help=f"the robot's triangle budget (default {mesh_detail.TRIANGLES_PER_M2:g})",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--verbose", action="store_true", help="also print every 1 s sample")
    return parser.parse_args()


@dataclass
class _Run:
    """What one measurement recorded (wall, cpu, sim in s; page_cpu in CPU s by process)."""

    samples: list[tuple[float, float, float, float]]  # (wall, sim time, scene Hz, plot Hz)
    wall: float
    cpu: float
    drawn: int
    page_cpu: dict[str, float]
    sim: float
    load: float
    renderer: str
    dpr: str  # the 3D view's pixel ratio: the page's fixedDpr parameter, or "device"
    antialias: bool | None  # whether the 3D view's WebGL context multisamples


def _hide_robot(lab: Lab) -> None:
    def hide(scene: Any) -> None:
        for handle in mjviser_private.moving_meshes(scene):
            handle.visible = False

    lab.scene.on_build(hide)


# Parts a run can go without (--without): what it means, and how it is taken away.
PARTS: dict[str, tuple[str, Callable[[Lab], None]]] = {
    "budget": ("the robot's meshes whole", lambda lab: setattr(lab.scene, "detailed", True)),
    "robot": ("no robot meshes", _hide_robot),
    "floor": (
        "no floor grid",
        lambda lab: lab.server.scene.add_grid("/fixed_bodies/world/floor", visible=False),
    ),
}


def _measure(args: argparse.Namespace) -> _Run:
    """Run the lab with one headless chromium connected for ``args.seconds``, wheels then legs."""
    from playwright.sync_api import sync_playwright

    if args.triangles_per_m2 is not None:
        mesh_detail.TRIANGLES_PER_M2 = args.triangles_per_m2

    lab = Lab(
        port=0,
        arena=args.arena,
        wheels=args.wheels,
        environment_map=args.environment_map,
        shadows=args.shadows,
    ).start()
    for part in args.without:
        PARTS[part][1](lab)
    if args.network_panel_open:
        lab.gui.editor.network_panel.panel.expand()
    try:
        with sync_playwright() as p:
            mark = f"--trisphere-bench={os.getpid()}"  # finds the browser's processes
            browser = p.chromium.launch(executable_path=CHROMIUM, args=[*CHROMIUM_FLAGS, mark])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            sep = "&" if "?" in lab.url else "?"
            dpr_query = "" if args.fixed_dpr is None else f"{sep}fixedDpr={args.fixed_dpr:g}"
            page.goto(lab.url + dpr_query)
            page.wait_for_selector("#lab-status", timeout=60_000)
            dpr = parse_qs(urlparse(page.url).query).get("fixedDpr", ["device"])[0]
            tab = page.get_by_role("tab", name="Plots")
            if tab.count():  # plots visible: the browser draws them
                tab.first.click()
            time.sleep(3.0)  # let the page settle before measuring
            renderer = page.evaluate(RENDERER_JS)
            antialias = page.evaluate(ANTIALIAS_JS)
            drawn0 = page.evaluate(FRAMES_JS)
            page_cpu0 = _browser_cpu(mark)

            samples = []
            wall0, cpu0 = time.perf_counter(), time.process_time()
            steps0, run0 = lab.loop.latest.clock.steps, lab.loop.latest.clock.run
            load0 = os.getloadavg()[0]
            switched = False
            while time.perf_counter() - wall0 < args.seconds:
                time.sleep(1.0)
                if not switched and time.perf_counter() - wall0 > args.seconds / 2:
                    lab.gui.inputs["I3"].value = 1.0  # second half: legged locomotion
                    switched = True
                rates = lab.rates()
                samples.append(
                    (time.perf_counter(), _sim_time(lab), rates["scene_hz"], rates["plot_hz"])
                )
            wall = time.perf_counter() - wall0
            cpu = time.process_time() - cpu0
            drawn = page.evaluate(FRAMES_JS) - drawn0
            page_cpu = {k: v - page_cpu0.get(k, 0.0) for k, v in _browser_cpu(mark).items()}
            snap = lab.loop.latest
            assert snap.clock.run == run0, "the simulation was reset during the measurement"
            sim = (snap.clock.steps - steps0) * snap.clock.dt
            load = max(load0, os.getloadavg()[0])
            browser.close()
    finally:
        lab.stop()
    return _Run(samples, wall, cpu, drawn, page_cpu, sim, load, renderer, dpr, antialias)


def _figures(args: argparse.Namespace, run: _Run) -> dict[str, Any]:
    """The figures of a run, as printed and as JSON."""
    windows = []
    start = 0
    for i, (t, s, _, _) in enumerate(run.samples):
        if t - run.samples[start][0] >= WINDOW_S:
            windows.append((s - run.samples[start][1]) / (t - run.samples[start][0]))
            start = i
    return {
        "wall_s": round(run.wall, 2),
        "sim_s": round(run.sim, 2),
        "rtf": round(run.sim / run.wall, 4),
        "rtf_window_min": round(min(windows), 4) if windows else None,
        "rtf_window_max": round(max(windows), 4) if windows else None,
        "scene_hz_mean": round(sum(s[2] for s in run.samples) / len(run.samples), 1),
        "scene_hz_min": round(min(s[2] for s in run.samples[2:] or run.samples), 1),
        "plot_hz_mean": round(sum(s[3] for s in run.samples) / len(run.samples), 1),
        "plot_hz_min": round(min(s[3] for s in run.samples[2:] or run.samples), 1),
        "load_average": round(run.load, 2),
        "server_cpu_s_per_sim_s": round(run.cpu / run.sim, 3),
        "arena": args.arena,
        "wheels": args.wheels,
        "shadows": args.shadows,
        "environment_map": args.environment_map,
        "page_frames_per_s": round(run.drawn / run.wall, 1),
        # the browser's CPU (all its processes; by kind) per wall second and per frame drawn
        "page_cpu_cores": round(sum(run.page_cpu.values()) / run.wall, 2),
        "page_cpu_ms_per_frame": round(sum(run.page_cpu.values()) / max(run.drawn, 1) * 1e3, 1),
        "page_cpu_cores_by_process": {k: round(v / run.wall, 2) for k, v in run.page_cpu.items()},
        "webgl_renderer": run.renderer,
        "view_pixel_ratio": run.dpr,
        "view_antialias": run.antialias,
        "without": list(args.without),
        "network_panel_open": args.network_panel_open,
        "triangles_per_m2": mesh_detail.TRIANGLES_PER_M2,
        "cores": os.cpu_count(),
    }


def _print_samples(samples: list[tuple[float, float, float, float]]) -> None:
    for (t0, s0, _, _), (t, s, scene, plot) in zip(samples, samples[1:], strict=False):
        rtf = (s - s0) / (t - t0)
        elapsed = t - samples[0][0]
        print(f"{elapsed:6.1f} s  rtf {rtf:.3f}  scene {scene:.1f} Hz  plot {plot:.1f} Hz")


def _print_figures(
    args: argparse.Namespace, figures: dict[str, Any], wall: float, sim: float
) -> None:
    shadows = "shadows" if figures["shadows"] else "no shadows"
    shadows += ", environment map" if figures["environment_map"] else ""
    print(
        f"measured {wall:.1f} s wall, {sim:.1f} s simulated ({args.arena}, {args.wheels}, "
        f"{shadows}; wheels then legs) with one headless chromium connected"
    )
    print(
        f"  real-time factor       {figures['rtf']:.3f}  "
        f"({WINDOW_S:.0f} s windows: {figures['rtf_window_min']} .. "
        f"{figures['rtf_window_max']})"
    )
    print(
        f"  scene updates          {figures['scene_hz_mean']:.1f} Hz "
        f"(lowest 2 s window {figures['scene_hz_min']:.1f} Hz)"
    )
    print(
        f"  plot updates           {figures['plot_hz_mean']:.1f} Hz "
        f"(lowest 2 s window {figures['plot_hz_min']:.1f} Hz)"
    )
    print(
        f"  machine load average   {figures['load_average']:.2f} on {os.cpu_count()} cores "
        "(other processes compete for the CPU above the core count)"
    )
    print(f"  server CPU             {figures['server_cpu_s_per_sim_s']:.3f} s per simulated s")
    print(
        f"  page drew              {figures['page_frames_per_s']:.1f} frames/s "
        f"({figures['webgl_renderer']}; 3D view pixel ratio {figures['view_pixel_ratio']}, "
        f"antialias {figures['view_antialias']})"
    )
    print(
        f"  browser CPU            {figures['page_cpu_cores']:.2f} cores, "
        f"{figures['page_cpu_ms_per_frame']:.0f} ms per frame drawn "
        f"{figures['page_cpu_cores_by_process']}"
    )


def _browser_cpu(mark: str) -> dict[str, float]:
    """CPU seconds used so far by the browser started with ``mark`` and its descendants, by
    process kind (``--type=gpu-process``, ``renderer``, ...; "browser" for the main one)."""
    tick = os.sysconf("SC_CLK_TCK")
    parent, cpu, kind = {}, {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                args = f.read().replace(b"\0", b" ").split()  # children rewrite theirs
        except OSError:
            continue
        pid = int(entry)
        parent[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
        types = [a[7:].decode() for a in args if a.startswith(b"--type=")]
        kind[pid] = types[0] if types else ("browser" if mark.encode() in args else "other")
    roots = {pid for pid, k in kind.items() if k == "browser"}
    out: dict[str, float] = {}
    for pid in cpu:
        p = pid
        while p in parent and p not in roots and p > 1:
            p = parent[p]
        if p in roots:
            out[kind[pid]] = out.get(kind[pid], 0.0) + cpu[pid]
    return out


def _sim_time(lab: Lab) -> float:
    return lab.loop.latest.clock.sim_time


if __name__ == "__main__":
    sys.exit(main())
