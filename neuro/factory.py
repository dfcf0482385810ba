"""A fresh controller of a kind (:data:`neuro.KINDS`): :func:`make_controller`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from neuro.braitenberg import Braitenberg
from neuro.controller import Controller
from neuro.protocol import KINDS

if TYPE_CHECKING:  # the type checker holds both controllers to the protocol
    from neuro.protocol import ControllerLike

    def _satisfied(a: Controller, b: Braitenberg) -> tuple[ControllerLike, ControllerLike]:
        return a, b


def make_controller(kind: str = "network", **options: Any) -> Controller | Braitenberg:
    """A fresh controller of ``kind`` (a key of :data:`KINDS`). ``options`` go to
    :class:`Controller` (``without``, ``optional_synapses``) or :class:`Braitenberg` (``gain``,
    ``bias``)."""
    if kind not in KINDS:
        raise ValueError(f"unknown controller {kind!r}; choose from {', '.join(KINDS)}")
    if kind == "braitenberg":
        unknown = set(options) - {"gain", "bias"}
        if unknown:
            raise ValueError(f"the Braitenberg baseline takes gain and bias, not {sorted(unknown)}")
        return Braitenberg(**options)
    return Controller(mrc_memory=kind == "network", **options)
