"""The house rules of the code, read from its source (docs/architecture.md explains them).

The packages' imports form no circle (type-only imports counted), each room of ``app/`` keeps
its rule, no two modules share a name, no test module imports another, and no file or class
grows past its size limit.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.paths import ROOT

PACKAGES = ("app", "robot", "neuro", "experiments")
MAX_FILE_LINES = 600
MAX_CLASS_LINES = 350
# Files and classes still above the limits, at most as long as they are now: they may shrink
# and leave this table, never grow.
OVER_LIMIT: dict[str, int] = {}


def _modules() -> dict[str, Path]:
    mods = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            mods[name] = path
    return mods


MODULES = _modules()


def _imports(name: str, path: Path) -> Iterator[tuple[str, int]]:
    """The project modules ``name`` imports (anywhere in the file, type-only ones too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            # Each name is a module of ``base`` or something its module defines.
            targets = [f"{base}.{a.name}" for a in node.names]
        seen = set()
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name and target not in seen:
                seen.add(target)
                yield target, node.lineno


GRAPH = {name: {t for t, _ in _imports(name, path)} for name, path in MODULES.items()}


def _cycles() -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return groups


def test_no_import_circle_counting_type_only_imports() -> None:
    assert _cycles() == []


def test_the_cycle_finder_finds_a_circle() -> None:
    saved = dict(GRAPH)
    try:
        GRAPH["neuro.weights"] = GRAPH["neuro.weights"] | {"robot.simulation"}
        assert any("neuro.weights" in group for group in _cycles())
    finally:
        GRAPH.clear()
        GRAPH.update(saved)


def _importers(prefix: str) -> dict[str, set[str]]:
    return {
        n: {t for t in ts if t == prefix or t.startswith(prefix + ".")} for n, ts in GRAPH.items()
    }


def test_the_package_layers_point_one_way() -> None:
    """neuro <- robot <- app and experiments; nothing imports back up."""
    above = {"neuro": ("robot", "app", "experiments"), "robot": ("app", "experiments")}
    wrong = [
        (n, t)
        for n, ts in GRAPH.items()
        for t in ts
        if t.split(".")[0] in above.get(n.split(".")[0], ())
    ]
    assert wrong == []


def test_the_simulation_room_never_imports_viser() -> None:
    offenders = []
    for name, path in MODULES.items():
        if not name.startswith("app.sim"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            offenders += [(name, m) for m in names if m.split(".")[0] in ("viser", "mjviser")]
    assert offenders == []


ROOMS_BELOW = {
    "app.sim": (),
    "app.deps": (),
    "app.web": ("app.deps", "app.sim.requests"),
    "app.scene": ("app.deps", "app.sim", "app.web"),
    "app.ui": ("app.deps", "app.sim", "app.web", "app.scene"),
}
"""What each room of app/ may import besides itself: the simulation and the adapters import no
other room; the gate only the simulation's refusal (it is given the lab's checks when it is
built); the scene reads the simulation's snapshots and timeline and never its requests."""


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def test_each_room_imports_only_the_rooms_below_it() -> None:
    wrong = [
        (n, t)
        for room, allowed in ROOMS_BELOW.items()
        for n, ts in GRAPH.items()
        if _under(n, room)
        for t in ts
        if _under(t, "app") and not _under(t, room) and not any(_under(t, a) for a in allowed)
    ]
    assert wrong == []
    assert {t for t in GRAPH["app.scene.publisher"] if _under(t, "app.sim")} >= {"app.sim.state"}


def _private_names(path: Path) -> tuple[set[str], list[str]]:
    """The private attributes ``path`` reads on anything but ``self`` and ``cls``, and the
    private modules of viser, mjviser or websockets it imports."""
    names, modules = set(), []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_"):
            base = node.value
            if not node.attr.startswith("__") and not (
                isinstance(base, ast.Name) and base.id in ("self", "cls")
            ):
                names.add(node.attr)
        elif isinstance(node, ast.ImportFrom | ast.Import):
            mods = (
                [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else [a.name for a in node.names]
            )
            modules += [
                m for m in mods
                if m.split(".")[0] in ("viser", "mjviser", "websockets")
                and any(part.startswith("_") for part in m.split("."))
            ]  # fmt: skip
    return names, modules


def test_only_the_adapters_touch_another_library_s_private_parts() -> None:
    """app/deps/ reads viser's and mjviser's private attributes (its test checks that they are
    still there); no other module reads one of them or imports a private module of viser,
    mjviser or websockets."""
    adapters: set[str] = set()
    for name, path in MODULES.items():
        if _under(name, "app.deps"):
            adapters |= _private_names(path)[0]
    assert {"_websock_server", "_websock_interface"} <= adapters
    wrong = []
    for name, path in MODULES.items():
        if not _under(name, "app.deps"):
            used, modules = _private_names(path)
            wrong += [(name, a) for a in sorted(used & adapters)] + [(name, m) for m in modules]
    assert wrong == []


def test_no_panel_imports_the_gui_that_composes_them() -> None:
    importers = _importers("app.ui.gui")
    assert sorted(n for n, ts in importers.items() if ts and n != "app.server") == []


def test_the_lab_never_imports_its_test_tools() -> None:
    """app/testing is for tests, scripts and ``trisphere bench`` (the CLI), not for the lab."""
    importers = _importers("app.testing")
    users = sorted(n for n, ts in importers.items() if ts and not n.startswith("app.testing"))
    assert users == ["app.cli.commands"]


def test_no_two_modules_share_a_name() -> None:
    seen: dict[str, list[str]] = {}
    for name in MODULES:
        leaf = name.rpartition(".")[2]
        if MODULES[name].name != "__init__.py":
            seen.setdefault(leaf, []).append(name)
    assert {leaf: names for leaf, names in seen.items() if len(names) > 1} == {}


def test_no_test_module_imports_another() -> None:
    tests = {p.stem for p in (ROOT / "tests").rglob("test_*.py")} | {"conftest"}
    wrong = []
    for path in (ROOT / "tests").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                leaf = node.module.rpartition(".")[2]
                if leaf in tests:
                    wrong.append((path.relative_to(ROOT).as_posix(), node.module))
    assert wrong == []


def _sizes() -> dict[str, int]:
    """Lines of every file and class above its limit, by ``path`` or ``path::Class``."""
    sizes = {}
    for path in MODULES.values():
        text = path.read_text()
        rel = path.relative_to(ROOT).as_posix()
        lines = text.count("\n")
        if lines > MAX_FILE_LINES:
            sizes[rel] = lines
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_CLASS_LINES:
                    sizes[f"{rel}::{node.name}"] = length
    return sizes


@pytest.mark.parametrize("limit", ["files", "classes"])
def test_nothing_grows_past_its_size_limit(limit: str) -> None:
    sizes = _sizes()
    kind = (lambda key: "::" in key) if limit == "classes" else (lambda key: "::" not in key)
    grown = {
        k: (v, OVER_LIMIT.get(k)) for k, v in sizes.items() if kind(k) and v > OVER_LIMIT.get(k, 0)
    }
    assert grown == {}
    # An entry of OVER_LIMIT that is back within its limit leaves the table.
    assert sorted(k for k in OVER_LIMIT if kind(k) and k not in sizes) == []


def test_every_name_of_an_import_counts(tmp_path: Path):
    module = tmp_path / "probe.py"
    module.write_text(
        "from typing import TYPE_CHECKING\n"
        "from robot import mapping, trace as tr\n"
        "from robot.model import RobotParams, build_spec\n"
        "if TYPE_CHECKING:\n"
        "    from robot.simulation import Simulation\n"
    )
    found = {t for t, _ in _imports("robot.probe", module)}
    assert found == {"robot.mapping", "robot.trace", "robot.model", "robot.simulation"}
