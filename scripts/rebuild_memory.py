"""Memory of a lab that rebuilds its simulation many times: a leak, or the allocator keeping pages?

Starts a lab in this process, alternates rebuilds (arena flat/corner/obstacles, wheels
friction/rollers), waits for each to be adopted (the clock's generation goes up), and after
each count of rebuilds prints: resident memory, Python's traced heap, resident memory after
``malloc_trim`` (app.deps.libc), glibc's bytes in use and free in its arenas (``mallinfo2``),
the live MjModel/MjData objects and the scene's nodes. A leak shows as bytes in use or live
models growing with the count; retention shows as free bytes growing while those stay flat.

``--pages N`` connects N headless tabs (websocket clients that receive every message and draw
nothing, in a process of their own so that their memory is not counted) before the first
rebuild: what the pages add to what rebuilds keep.

The lab fixes glibc's mmap threshold (``app.deps.libc.fix_mmap_threshold``); ``--glibc-default``
leaves glibc's own, rising threshold, to compare. As ``trisphere serve`` does, the started
lab's objects are frozen out of the garbage collector (``app.server.freeze_long_lived``);
``--no-freeze`` leaves them in, to compare.

Usage: ``.venv/bin/python scripts/rebuild_memory.py [--counts 20 50 100 200] [--pages 2]
[--glibc-default] [--no-freeze] [--json]``
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
# The tabs' process: N clients that decode nothing, until its standard input closes.
PAGES = """
import sys
from app.testing.wsclient import ViserClient
tabs = [ViserClient(sys.argv[1], keep=False, decode=False) for _ in range(int(sys.argv[2]))]
print("connected", flush=True)
sys.stdin.read()
"""

ARENAS, WHEELS = ("flat", "corner", "obstacles"), ("friction", "rollers")


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd")
        + ("usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")
    ]


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS"))


def _malloc_mb() -> tuple[float, float] | None:
    """glibc's bytes in use and free in its arenas (MB); None elsewhere than glibc >= 2.33."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _MallInfo2
    except (OSError, AttributeError):
        return None
    info = libc.mallinfo2()
    return round(info.uordblks / 2**20, 1), round(info.fordblks / 2**20, 1)


def _live_mujoco() -> tuple[int, int]:
    """MjModel and MjData objects referenced from any tracked Python object (they are not
    tracked by gc themselves)."""
    import mujoco

    seen = {}
    for obj in gc.get_objects():
        for ref in gc.get_referents(obj):
            if isinstance(ref, (mujoco.MjModel, mujoco.MjData)):
                seen[id(ref)] = ref
    models = sum(isinstance(o, mujoco.MjModel) for o in seen.values())
    return models, len(seen) - models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[20, 50, 100, 200])
    parser.add_argument("--pages", type=int, default=0, help="headless tabs connected")
    parser.add_argument(
        "--glibc-default", action="store_true", help="keep glibc's own mmap threshold"
    )
    parser.add_argument(
        "--no-freeze", action="store_true", help="leave the started lab's objects to the GC"
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if any(n < 0 for n in args.counts):
        parser.error("every count must be 0 or more")
    if not 0 <= args.pages <= 20:
        parser.error("--pages must be in 0..20")
    tracemalloc.start(1)
    import app
    from app.deps import libc
    from app.sim.requests import Rebuild

    if args.glibc_default:
        libc.fix_mmap_threshold = lambda *a, **k: False  # the lab calls it as it starts
    lab = app.Lab(port=0, environment_map=False).start()
    if not args.no_freeze:
        from app.server import freeze_long_lived

        freeze_long_lived()  # as trisphere serve does
    rows, done = [], 0
    pages = None
    try:
        if args.pages:
            pages = subprocess.Popen(
                [sys.executable, "-c", PAGES, lab.url, str(args.pages)],
                cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            )  # fmt: skip
            assert pages.stdout is not None and pages.stdout.readline().strip() == "connected"
        time.sleep(3.0)
        for target in [0, *sorted(args.counts)]:
            while done < target:
                generation = lab.loop.latest.clock.generation
                lab.loop.submit(Rebuild(arena=ARENAS[done % 3], wheels=WHEELS[done % 2]))
                while lab.loop.latest.clock.generation <= generation:
                    time.sleep(0.01)
                done += 1
            time.sleep(1.5)  # the scene adopts the last model
            gc.collect()
            rss = _rss_mb()
            libc.release_free_memory()
            models, datas = _live_mujoco()
            rows.append(
                {
                    "pages": args.pages,
                    "mmap_threshold": "glibc" if args.glibc_default else "fixed",
                    "frozen": not args.no_freeze,
                    "rebuilds": target,
                    "rss_mb": round(rss, 1),
                    "heap_mb": round(tracemalloc.get_traced_memory()[0] / 2**20, 1),
                    "rss_trimmed_mb": round(_rss_mb(), 1),
                    "malloc_in_use_free_mb": _malloc_mb(),
                    "models": models,
                    "datas": datas,
                    "scene_nodes": len(lab.server.scene._handle_from_node_name),
                }
            )
            if not args.json:
                print(rows[-1], flush=True)
    finally:
        if pages is not None:
            pages.communicate(timeout=30)  # closing its input closes the tabs
        lab.stop()
    if args.json:
        print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
