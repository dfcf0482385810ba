"""Measure how late the simulation's control periods run while a page applies the largest
files the lab accepts.

Starts the lab (the robot, flat arena) in this process, connects one page, and records the
lateness of every control period (``Snapshot.clock.late_s``: how long after its due wall time
the period ran) over a quiet baseline and then while the page uploads, one after the other:

* **network**: a network file at every bound of ``neuro.files`` (``MAX_NEURONS`` neurons,
  ``MAX_SYNAPSES`` synapses, padded with a comment to ``MAX_BYTES``): read on the upload's
  thread, then installed by the loop;
* **arena**: the obstacles arena with ``MAX_OBSTACLES`` seeded obstacles and ``MAX_OBSTACLES``
  listed ones (built once, on the loop's builder thread, then shown by the scene);
* **arena, cannot place**: ``MAX_OBSTACLES`` seeded obstacles that do not fit (every placement
  try is made before the build is refused: the slowest build within the ranges);
* **saved run**: ``robot.trace.MAX_ROWS`` rows of the lab's own model (constant rows, zstd,
  under the upload limit), decoded on the upload's thread and opened for replay.

For each phase (the upload and the 8 s after it, then the next 8 s: the lab as the file left
it) it prints the periods seen, the largest lateness and how many periods ran more than one
period (40 ms) late; and first how long each file takes to read on its own (the
median of three). Usage: ``.venv/bin/python scripts/bench_files.py [--json]``
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from app import Lab  # noqa: E402
from app.testing.wsclient import ViserClient, wait_for  # noqa: E402

PERIOD_S = 0.04
PHASE_S = 8.0  # each upload is followed this long


def max_network() -> bytes:
    """A network file at every bound: MAX_NEURONS neurons, MAX_SYNAPSES synapses, MAX_BYTES."""
    import neuro

    paper = neuro.Controller()
    text = neuro.files.dumps(paper)
    extra = neuro.files.MAX_NEURONS - len(paper.neuron_table)
    names = [f"X{i}" for i in range(extra)]
    have = {(s.source, s.target) for s in paper.synapses}
    sources = [*paper.neurons, *names]
    targets = [n.name for n in paper.neuron_table if n.name not in neuro.MOTORS] + names
    pairs = [(s, t) for t in targets for s in sources if (s, t) not in have]
    pairs = pairs[: neuro.files.MAX_SYNAPSES - len(paper.synapses)]
    added = "".join(f'  {{ source = "{s}", target = "{t}", weight = 0.01 }},\n' for s, t in pairs)
    text = text.replace("synapses = [\n", "synapses = [\n" + added)
    text += "".join(f'{n} = {{ module = "user", bias = 0.0 }}\n' for n in names)
    pad = neuro.files.MAX_BYTES - len(text.encode()) - 1
    text += "#" + "x" * (pad - 1) + "\n"
    data = text.encode()
    assert len(data) <= neuro.files.MAX_BYTES
    ctrl = neuro.files.loads(text)
    assert len(ctrl.neuron_table) == neuro.files.MAX_NEURONS
    assert len(ctrl.synapses) == neuro.files.MAX_SYNAPSES
    return data


def arena_file(count: int, fits: bool) -> bytes:
    from robot import arena_file as af
    from robot.arenas import MAX_OBSTACLES, ArenaConfig, Obstacle

    listed = tuple(
        Obstacle("box", (-4.5 + 1.2 * (i % 8), -4.5 + 1.2 * (i // 8)), (0.1, 0.1, 0.2))
        for i in range(MAX_OBSTACLES)
    )
    cfg = ArenaConfig(
        obstacle_count=count,
        obstacle_field_half_size=5.0,
        obstacle_gap=0.05 if fits else 2.0,
        obstacles=listed if fits else (),
    )
    return af.dumps("obstacles", cfg).encode()


def max_run(path: Path) -> bytes:
    """MAX_ROWS constant rows of the lab's default model, zstd-compressed."""
    import pyarrow.parquet as pq

    import robot
    from robot import trace as tr

    sim = robot.Simulation()
    sim.run(0.2)
    one = sim.trace
    rows = tr.MAX_ROWS
    data = np.repeat(one._data[:1], rows, axis=0)
    data[:, one.index["time_s"]] = (np.arange(rows) + 1) * PERIOD_S
    state = np.repeat(one.state[:1], rows, axis=0)
    big = tr.Trace.from_arrays(one.neurons, data, state, one.meta)
    big.to_parquet(path)
    pq.write_table(pq.read_table(path), path, compression="zstd", compression_level=19)
    return path.read_bytes()


class Sampler:
    """(wall time, period count, lateness) of every period the loop publishes."""

    def __init__(self, lab: Lab) -> None:
        self.lab = lab
        self.samples: list[tuple[float, int, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seen = -1
        while not self._stop.wait(0.005):
            clock = self.lab.loop.latest.clock
            if clock.total_steps != seen:
                seen = clock.total_steps
                self.samples.append((time.perf_counter(), seen, float(clock.late_s)))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def between(self, t0: float, t1: float) -> dict[str, float]:
        late = [late for t, _, late in self.samples if t0 <= t <= t1]
        steps = [n for t, n, _ in self.samples if t0 <= t <= t1]
        return {
            "periods": (steps[-1] - steps[0]) if len(steps) > 1 else 0,
            "expected_periods": round((t1 - t0) / PERIOD_S),
            "max_late_ms": round(1000 * max(late, default=float("nan")), 1),
            "over_one_period": sum(x > PERIOD_S for x in late),
        }


def read_times(files: dict[str, tuple[str, str, bytes]]) -> dict[str, float]:
    """Seconds to read each file with its reader, alone (median of three)."""
    import neuro
    from app.sim import replay
    from robot import arena_file as af

    readers = {
        "network": lambda data: neuro.files.loads(data.decode(), "max.toml"),
        "arena": af.loads,
        "saved run": lambda data: replay.read_bytes("max.parquet", data),
    }
    out = {}
    for name, reader in readers.items():
        data = files[name][2]
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            reader(data)
            times.append(time.perf_counter() - t0)
        out[name] = sorted(times)[1]
    return out


def _check_applied(lab: Lab, name: str) -> None:
    """Each file did what it should: the measurement is of a file the lab applied (or, for
    the arena that cannot be placed, refused)."""
    import neuro

    latest = lab.loop.latest
    applied = {
        "saved run": lambda: lab.timeline.view == "replay",
        "network": lambda: len(latest.network.activity) == neuro.files.MAX_NEURONS + 5,
        "arena, cannot place": lambda: latest.settings.arena == "flat",
        "arena": lambda: latest.settings.arena == "obstacles",
    }[name]
    if not applied():
        raise SystemExit(f"bench_files: the {name} was not applied as expected")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    with contextlib.redirect_stdout(sys.stderr):
        figures = measure()
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for name, seconds in figures.pop("read_s").items():
            print(f"reading the {name}: {seconds:.3f} s")
        print("| phase | periods run / due | most late period (ms) | periods > 40 ms late |")
        print("|---|---|---|---|")
        for name, f in figures.items():
            print(
                f"| {name} | {f['periods']} / {f['expected_periods']} | {f['max_late_ms']} | "
                f"{f['over_one_period']} |"
            )
    return 0


def measure() -> dict[str, dict[str, float]]:
    tmp = Path(tempfile.mkdtemp(prefix="trisphere-bench-files-"))
    files = {  # the saved run first: it is of the lab's first model
        "saved run": ("Open a saved run (Parquet)", "max.parquet", max_run(tmp / "run.parquet")),
        "network": ("Upload network (TOML)", "max.toml", max_network()),
        "arena, cannot place": ("Upload arena (JSON)", "full.json", arena_file(64, fits=False)),
        "arena": ("Upload arena (JSON)", "max.json", arena_file(64, fits=True)),
    }
    figures: dict[str, dict[str, float]] = {"read_s": read_times(files)}
    lab = Lab(port=0, environment_map=False).start()
    try:
        with ViserClient(lab.url) as page:
            assert wait_for(lambda: lab.loop.latest.clock.total_steps > 50, 20.0)
            sampler = Sampler(lab)
            t0 = time.perf_counter()
            time.sleep(PHASE_S)
            figures["baseline"] = sampler.between(t0, time.perf_counter())
            for name, (label, filename, content) in files.items():
                print(f"{name}: {len(content)} bytes", file=sys.stderr)
                button = page.find_gui(label)
                time.sleep(1.0)
                t0 = time.perf_counter()
                page.upload(button, filename, content)
                time.sleep(PHASE_S)
                t1 = time.perf_counter()
                figures[name] = sampler.between(t0, t1)
                figures[name]["bytes"] = len(content)
                _check_applied(lab, name)
                if name != "saved run":  # the steady state with what the file made
                    time.sleep(PHASE_S)
                    figures[f"{name}: the {PHASE_S:g} s after"] = sampler.between(
                        t1, time.perf_counter()
                    )
                if name == "saved run":  # opened paused, in the replay: back to the live run
                    lab.timeline.live()
                    lab.gui.ctx.submit("running", True)
            sampler.stop()
    finally:
        lab.stop()
    return figures


if __name__ == "__main__":
    raise SystemExit(main())
