"""The checks every value from a page goes through: finite numbers clamped to a range, true or
false, one of the offered choices, a file of bounded size.

A websocket client can send anything (a string for a slider, NaN, 1e300, an unknown arena
name), so numbers are clamped to their documented range, non-finite numbers and wrong types are
refused, and choices must be one of the offered options. Refusals raise
:class:`~app.sim.requests.InvalidRequest` with a message that says what was wrong. The gate
checks a value against its control's :class:`ControlSpec` (:func:`check_value`); the parsers of
:mod:`app.sim.controls` use the same functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import neuro
from app.sim.requests import InvalidRequest


def finite_number(what: str, value: Any) -> float:
    """A finite number; refuses NaN, infinities, booleans and non-numbers."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidRequest(f"{what}: expected a number, got {type(value).__name__} {value!r:.40}")
    x = float(value)
    if not math.isfinite(x):
        raise InvalidRequest(f"{what}: expected a finite number, got {x}")
    return x


def clamp_number(what: str, value: Any, lo: float, hi: float) -> float:
    """A finite number clamped to [lo, hi]; refuses NaN, infinities and non-numbers."""
    return min(hi, max(lo, finite_number(what, value)))


def boolean(what: str, value: Any) -> bool:
    """True or false, nothing else (not 0 or 1)."""
    if not isinstance(value, bool):
        raise InvalidRequest(f"{what}: expected true/false, got {type(value).__name__}")
    return value


def choice(what: str, value: Any, choices: Sequence[str]) -> str:
    """One of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise InvalidRequest(f"{what}: {value!r:.40} is not one of {', '.join(choices)}")
    return value


@dataclass(frozen=True)
class ControlSpec:
    """What one GUI control accepts from a page, checked before viser or any other tab sees it.

    Kinds: "number" (finite, clamped to [lo, hi]), "bool", "choice" (one of ``choices``),
    "button" (a press: true), "upload" (a file of at most ``hi`` bytes, sent with viser's
    file-transfer messages; a value update is refused).
    """

    label: str
    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    choices: tuple[str, ...] = ()


def check_value(spec: ControlSpec, value: Any) -> Any:
    """The value a control may take, or :class:`InvalidRequest` saying why not."""
    if spec.kind == "number":
        return clamp_number(spec.label, value, spec.lo, spec.hi)
    if spec.kind in ("bool", "button"):
        return boolean(spec.label, value)
    if spec.kind == "choice":
        return choice(spec.label, value, spec.choices)
    raise InvalidRequest(f"{spec.label}: not a control a page can change")


def check_upload(spec: ControlSpec, size_bytes: Any) -> int:
    """The size of a file a page may upload to this control, or :class:`InvalidRequest`."""
    if spec.kind != "upload":
        raise InvalidRequest(f"{spec.label}: takes no file")
    if isinstance(size_bytes, bool) or not isinstance(size_bytes, int) or size_bytes < 1:
        raise InvalidRequest(f"{spec.label}: a file must have a size of at least one byte")
    if size_bytes > spec.hi:
        raise InvalidRequest(
            f"{spec.label}: {size_bytes} bytes is larger than {int(spec.hi) // 1000} kB"
        )
    return size_bytes


MAX_NETWORK_BYTES = neuro.files.MAX_BYTES  # a network file is about 10 kB


def parse_network(filename: Any, content: Any) -> Any:
    """A network file uploaded from a page, read as ``neuro.load`` reads one (its neurons,
    synapses and numbers bounded by ``neuro.files``).

    Raises:
        InvalidRequest: too large, not UTF-8 text, or not a valid network file; the message
            is one line naming the file (and the line, where ``neuro.files`` knows it).
    """
    name = _file_name(filename)
    if not isinstance(content, bytes | bytearray):
        raise InvalidRequest(f"{name}: no file content")
    if len(content) > MAX_NETWORK_BYTES:
        raise InvalidRequest(
            f"{name}: larger than {MAX_NETWORK_BYTES // 1000} kB, not a network file"
        )
    try:
        text = bytes(content).decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidRequest(f"{name}: not a text file (not UTF-8)") from None
    try:
        return neuro.files.loads(text, name)
    except ValueError as exc:
        raise InvalidRequest(" ".join(str(exc).split())[:300]) from None
    except RecursionError:  # tomllib recurses into nested arrays
        raise InvalidRequest(f"{name}: not valid TOML (nested too deeply)") from None


def _file_name(filename: Any) -> str:
    """A client's file name as it may be shown and logged: its last part, printable, short."""
    text = filename if isinstance(filename, str) else ""
    text = text.replace("\\", "/").rsplit("/", 1)[-1]
    text = "".join(c for c in text if c.isprintable())[:60]
    return text or "the file"
