"""Networks as files: plain, commented TOML that a person can read and edit.

A file holds every neuron (module, role, transfer function, bias, initial output, tag) and
every synapse (source, target, weight, tag, note) of one network, one per line, so that
:func:`load` rebuilds exactly the network :func:`save` wrote: its outputs are identical step
for step. Tags say where a number comes from: ``S`` a public source, ``R`` reconstructed here,
``user`` changed by the user (give an edited value that tag). Errors name the file and line::

    net.toml:57: synapse H1 -> H99: no neuron 'H99' in this network (nearest: H9, H19)
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from typing import Any, TypeVar

from neuro import weights as table
from neuro.controller import Controller
from neuro.network import Neuron, Origin, Synapse, Transfer

FORMAT = 1
"""Version of the file format; :func:`load` refuses newer files."""
TAGS: tuple[Origin, ...] = ("S", "R", "user")
TRANSFERS: tuple[Transfer, ...] = ("tanh", "linear")
MAX_BYTES = 1_000_000
"""Largest network file :func:`load` reads (the paper's network is about 15 kB)."""
MAX_NEURONS = 200
"""Most neurons a file may have besides the inputs (the paper's network has 43, 45 with its
optional part). Counted after the TOML is parsed, however its keys are spelled, so the weight
matrix of a file is at most (5 + MAX_NEURONS)^2 numbers."""
MAX_SYNAPSES = 500
"""Most synapses a file may have (the paper's network has 83, 89 with its optional part)."""
VALUE_RANGE = (-20.0, 20.0)
"""Every weight, bias and initial output of a file lies in this range, the range the page's
editor offers (the paper's largest weight is 8)."""


def _q(text: str) -> str:
    """A TOML basic string."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    escaped = "".join(c if c >= " " else f"\\u{ord(c):04x}" for c in escaped)
    return f'"{escaped}"'


def _num(x: float) -> str:
    return repr(float(x))


def dumps(ctrl: Controller) -> str:
    """The network of ``ctrl`` as TOML text (see :func:`save`)."""
    lines = [
        "# A neural network for the three-legged robot of Manoonpong et al. (CLAWAR 2013),",
        "# written by trisphere-lab. Every neuron and every synapse; edit the numbers, add or",
        '# delete lines. Tags: "S" public source, "R" reconstructed, "user" your changes.',
        "# Neurons: a(t+1) = sum_j w_ij o_j(t) + bias, o = tanh(a) (or linear).",
        "# Inputs I1..I5 are fixed: I1/I2 left/right IR (-1 nothing seen .. +1 touching),",
        "# I3 0 wheels / 1 legs, I4 0 transformed / 1 dormant, I5 0 step right / 1 step left.",
        "# P1..P7, proprioception (a synapse from one makes it an input): P1, P3, P5 the rear,",
        "# right and left leg angles, P2, P4, P6 the rear, left and right wheel speeds, P7 the",
        "# hinge, each in the units of the motor neuron M1..M7 that drives it.",
        "",
        f"format = {FORMAT}",
        f"name = {_q(ctrl.name)}",
        f"without = [{', '.join(_q(m) for m in sorted(ctrl.without))}]",
        f"optional_synapses = {'true' if ctrl.optional_synapses else 'false'}",
        f"mrc_memory = {'true' if ctrl.mrc_memory else 'false'}",
        "",
        "# { source, target, weight, tag, note }: the target's input from the source",
        "synapses = [",
    ]
    for s in ctrl.synapses:
        note = f", note = {_q(s.note)}" if s.note else ""
        lines.append(
            f"  {{ source = {_q(s.source)}, target = {_q(s.target)}, weight = {_num(s.weight)}, "
            f"tag = {_q(s.origin)}{note} }},"
        )
    lines += [
        "]",
        "",
        "# name = { module, role, transfer, bias, initial output, tag }",
        "[neurons]",
    ]
    initial = ctrl.initial
    for n in ctrl.neuron_table:
        fields = [
            f"module = {_q(n.module)}",
            f"role = {_q(n.role)}",
            f"transfer = {_q(n.transfer)}",
            f"bias = {_num(n.bias)}",
        ]
        if n.name in initial:
            fields.append(f"initial = {_num(initial[n.name])}")
        fields.append(f"tag = {_q(n.origin)}")
        lines.append(f"{n.name} = {{ {', '.join(fields)} }}")
    return "\n".join(lines) + "\n"


def save(ctrl: Controller, path: str | os.PathLike[str]) -> None:
    """Write the network of ``ctrl`` to ``path`` as commented TOML. :func:`load` reads back
    every network within its bounds (:data:`MAX_NEURONS`, :data:`MAX_SYNAPSES`,
    :data:`VALUE_RANGE`); one edited beyond them from Python is written but refused there."""
    text = dumps(ctrl)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


class _Lines:
    """Line numbers of the entries of a network file, for error messages."""

    def __init__(self, text: str, where: str) -> None:
        self.lines = text.splitlines()
        self.where = where
        self._keys: dict[str, int] | None = None

    def neuron(self, name: str) -> int:
        """Line of the first ``name = ...`` entry; the lines are indexed in one pass, so that
        a file's every neuron is found in time linear in its length."""
        if self._keys is None:
            key = re.compile(r'^\s*"?([A-Za-z][A-Za-z0-9_]*)"?\s*=')
            self._keys = {}
            for i, line in enumerate(self.lines):
                m = key.match(line)
                if m:
                    self._keys.setdefault(m.group(1), i + 1)
        found = self._keys.get(name)
        if found is not None:
            return found
        return self._find(re.compile(rf'^\s*"?{re.escape(name)}"?\s*='))

    def synapse(self, index: int) -> int:
        """Line of the ``index``-th ``source = ...`` entry of the synapses array."""
        if not hasattr(self, "_synapse_lines"):
            start = self._find(re.compile(r"^\s*synapses\s*="))
            self._start = start
            self._synapse_lines = [
                i + 1
                for i in range(max(0, start - 1), len(self.lines))
                for _ in re.findall(r"\bsource\s*=", self.lines[i])
            ]
        lines = self._synapse_lines
        return lines[index] if 0 <= index < len(lines) else self._start

    def key(self, name: str) -> int:
        return self._find(re.compile(rf"^\s*{re.escape(name)}\s*="))

    def _find(self, pattern: re.Pattern[str]) -> int:
        for i, line in enumerate(self.lines):
            if pattern.search(line):
                return i + 1
        return 0

    def error(self, line: int, message: str) -> ValueError:
        at = f"{self.where}:{line}" if line else self.where
        return ValueError(f"{at}: {message}")


MAX_NESTING = 100
"""Arrays and inline tables inside one another that a file may hold (a network file needs 2).
tomllib recurses once per level and gives up with a ``RecursionError`` a few hundred levels
deep; refusing deeper files first keeps that refusal, and its words, ours."""

_TOML_TOKENS = re.compile(
    r'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]',
    re.DOTALL,
)
"""Strings and comments (skipped whole, brackets in them do not count) and brackets."""


def _too_deep(text: str) -> int:
    """Line (from 1) where ``text`` nests arrays and inline tables more than
    :data:`MAX_NESTING` deep, or 0 if it never does."""
    depth = 0
    for token in _TOML_TOKENS.finditer(text):
        kind = token.group()
        if kind in "[{":
            depth += 1
            if depth > MAX_NESTING:
                return text.count("\n", 0, token.start()) + 1
        elif kind in "]}":
            depth = max(0, depth - 1)
    return 0


def loads(text: str, where: str = "<network>") -> Controller:
    """A controller from TOML text (see :func:`load`): the one reader of network files, the
    page's uploads and the networks kept in saved runs included. Its cost is linear in the
    text, which is at most :data:`MAX_BYTES` characters, and what it builds is bounded by
    :data:`MAX_NEURONS` and :data:`MAX_SYNAPSES`."""
    if len(text) > MAX_BYTES:
        raise ValueError(f"{where}: larger than {MAX_BYTES // 1000} kB, not a network file")
    deep = _too_deep(text)
    if deep:
        raise ValueError(
            f"{where}:{deep}: not valid TOML (nested too deeply: more than {MAX_NESTING} "
            "arrays or inline tables inside one another)"
        )
    try:
        doc = tomllib.loads(text)
    except RecursionError:  # not expected below MAX_NESTING, kept in case
        raise ValueError(f"{where}: not valid TOML (nested too deeply)") from None
    except tomllib.TOMLDecodeError as exc:
        # The line is exc.lineno where tomllib has it (Python 3.14+); before that, only its
        # message says it, ending with "(at line L, column C)".
        detail = str(exc)
        m = re.search(r"\(at line (\d+), column \d+\)", detail)
        number = getattr(exc, "lineno", None) or (int(m.group(1)) if m else None)
        line = f":{number}" if number else ""
        detail = getattr(exc, "msg", None) or re.sub(r"\s*\(at line \d+, column \d+\)", "", detail)
        raise ValueError(f"{where}{line}: not valid TOML ({detail})") from None
    at = _Lines(text, where)
    fmt = doc.get("format")
    if not isinstance(fmt, int) or isinstance(fmt, bool):
        raise at.error(at.key("format"), "not a network file (format = 1 is missing)")
    if fmt > FORMAT:
        raise at.error(
            at.key("format"),
            f"network format {fmt} is newer than this version reads ({FORMAT}); "
            "upgrade trisphere-lab",
        )
    raw_neurons = doc.get("neurons")
    raw_synapses = doc.get("synapses")
    if not isinstance(raw_neurons, dict) or not raw_neurons:
        raise at.error(at.key("[neurons]"), "the file has no [neurons] table")
    if not isinstance(raw_synapses, list):
        raise at.error(at.key("synapses"), "the file has no synapses = [...] array")
    # Bounded here, after parsing: the count of what TOML read, whatever the spelling of keys.
    if len(raw_neurons) > MAX_NEURONS:
        raise at.error(
            at.key("[neurons]"),
            f"{len(raw_neurons)} neurons; a network file has at most {MAX_NEURONS} neurons "
            "besides the inputs (the paper's has 43)",
        )
    if len(raw_synapses) > MAX_SYNAPSES:
        raise at.error(
            at.key("synapses"),
            f"{len(raw_synapses)} synapses; a network file has at most {MAX_SYNAPSES} synapses "
            "(the paper's has 83)",
        )
    neurons = [_neuron(name, spec, at) for name, spec in raw_neurons.items()]
    initial = {
        name: float(spec["initial"])
        for name, spec in raw_neurons.items()
        if isinstance(spec, dict) and "initial" in spec
    }
    names = set(table.INPUTS) | set(table.PROPRIO) | {n.name for n in neurons}
    synapses = []
    seen: dict[tuple[str, str], int] = {}
    for i, spec in enumerate(raw_synapses):
        syn = _synapse(i, spec, at, names)
        key = (syn.source, syn.target)
        if key in seen:
            raise at.error(
                at.synapse(i),
                f"synapse {key[0]} -> {key[1]} appears twice (also line {seen[key]})",
            )
        seen[key] = at.synapse(i)
        synapses.append(syn)
    without = doc.get("without", [])
    if not isinstance(without, list) or not all(m in table.MODULES for m in without):
        raise at.error(at.key("without"), f"without must list modules of {table.MODULES}")
    try:
        return Controller.from_parts(
            neurons,
            synapses,
            initial,
            without=without,
            optional_synapses=bool(doc.get("optional_synapses", False)),
            mrc_memory=bool(doc.get("mrc_memory", True)),
        )
    except ValueError as exc:
        raise at.error(at.key("[neurons]"), str(exc)) from None


def _number(value: Any, what: str, line: int, at: _Lines) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise at.error(line, f"{what} must be a number, got {value!r:.40}")
    if not math.isfinite(value):
        raise at.error(line, f"{what} must be a finite number, got {value}")
    lo, hi = VALUE_RANGE
    if not lo <= value <= hi:
        raise at.error(line, f"{what} must lie in {lo:g}..{hi:g} (the page's range), got {value:g}")
    return float(value)


_C = TypeVar("_C", bound=str)


def _choice(value: Any, what: str, choices: tuple[_C, ...], line: int, at: _Lines) -> _C:
    if value not in choices:
        raise at.error(line, f"{what} must be one of {', '.join(choices)}, got {value!r:.40}")
    chosen: _C = value
    return chosen


def _neuron(name: str, spec: Any, at: _Lines) -> Neuron:
    line = at.neuron(name)
    if name in table.INPUTS or name in table.PROPRIO:
        raise at.error(line, f"{name} is an input; inputs are fixed and have no entry")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,31}", name):
        raise at.error(line, f"neuron name {name!r:.40} is not a short name of letters and digits")
    if not isinstance(spec, dict):
        raise at.error(line, f"neuron {name} must be {{ module = ..., bias = ... }}")
    unknown = set(spec) - {"module", "role", "transfer", "bias", "initial", "tag"}
    if unknown:
        raise at.error(line, f"neuron {name}: unknown field {sorted(unknown)[0]!r}")
    module = spec.get("module", "user")
    if not isinstance(module, str):
        raise at.error(line, f"neuron {name}: module must be text")
    role = spec.get("role", "")
    if not isinstance(role, str):
        raise at.error(line, f"neuron {name}: role must be text")
    if "initial" in spec:
        _number(spec["initial"], f"neuron {name}: initial", line, at)
    return Neuron(
        name,
        module,
        role,
        _choice(spec.get("transfer", "tanh"), f"neuron {name}: transfer", TRANSFERS, line, at),
        _number(spec.get("bias", 0.0), f"neuron {name}: bias", line, at),
        _choice(spec.get("tag", "user"), f"neuron {name}: tag", TAGS, line, at),
    )


def _synapse(i: int, spec: Any, at: _Lines, names: set[str]) -> Synapse:
    line = at.synapse(i)
    if not isinstance(spec, dict):
        raise at.error(line, "a synapse must be { source = ..., target = ..., weight = ... }")
    unknown = set(spec) - {"source", "target", "weight", "tag", "note"}
    if unknown:
        raise at.error(line, f"synapse: unknown field {sorted(unknown)[0]!r}")
    for field in ("source", "target", "weight"):
        if field not in spec:
            raise at.error(line, f"synapse: {field} is missing")
    source, target = spec["source"], spec["target"]
    for end in (source, target):
        if not isinstance(end, str) or end not in names:
            import difflib

            close = difflib.get_close_matches(str(end), sorted(names), n=3, cutoff=0.5)
            hint = f" (nearest: {', '.join(close)})" if close else ""
            raise at.error(line, f"synapse {source} -> {target}: no neuron {str(end)!r:.40}{hint}")
    if target in table.INPUTS or target in table.PROPRIO:
        raise at.error(line, f"synapse {source} -> {target}: an input cannot be a target")
    note = spec.get("note", "")
    if not isinstance(note, str):
        raise at.error(line, "synapse: note must be text")
    return Synapse(
        source,
        target,
        _number(spec["weight"], f"synapse {source} -> {target}: weight", line, at),
        _choice(spec.get("tag", "user"), f"synapse {source} -> {target}: tag", TAGS, line, at),
        note,
    )


def load(path: str | os.PathLike[str]) -> Controller:
    """The controller saved in ``path`` by :func:`save` (or edited by hand).

    Raises:
        ValueError: one line naming the file and the line at fault: not TOML, not a network
            file, a newer format, an unknown neuron, a synapse onto an input, a duplicate, a
            value that is not a finite number.
    """
    where = os.fspath(path)
    try:
        with open(where, "rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise ValueError(f"{where}: larger than {MAX_BYTES // 1000} kB, not a network file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a text file (not UTF-8)") from None
    return loads(text, where)


def as_controller(network: Any, what: str = "network") -> Any:
    """The controller ``network`` stands for, whichever way it is given, as every
    ``network=`` argument takes it: a controller (returned as it is: any
    ``neuro.ControllerLike``), a path to a network file (``str`` or ``os.PathLike``), or a
    network file's TOML text (a ``str`` of more than one line, :func:`dumps`).

    Raises:
        ValueError: one line starting with ``what`` (the argument's name): no such file, a
            file or text that is not a network, or another type.
    """
    if hasattr(network, "step") and hasattr(network, "name"):
        return network
    if isinstance(network, str) and "\n" in network:
        try:
            return loads(network, f"{what} (TOML text)")
        except RecursionError:
            raise ValueError(f"{what}: not valid TOML (nested too deeply)") from None
    if isinstance(network, str | os.PathLike):
        path = os.fspath(network)
        if not os.path.isfile(path):
            raise ValueError(
                f"{what}: no network file {path[:80]!r} (give a path, a network file's TOML "
                "text or a neuro.Controller)"
            )
        try:
            ctrl = load(path)
        except RecursionError:
            raise ValueError(f"{what}: {path}: not valid TOML (nested too deeply)") from None
        except ValueError as exc:
            raise ValueError(f"{what}: {exc}") from None
        return ctrl
    raise ValueError(
        f"{what} must be a neuro.Controller, a path to a network file or its TOML text, "
        f"not {type(network).__name__}"
    )
