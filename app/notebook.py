"""The live lab inside a Jupyter cell: :meth:`app.Lab.show` returns a :class:`LabView`.

A view is an ``<iframe>`` of the lab's page opened with a single-use embed ticket
(``app.web.gate.admission.Admission.embed_ticket``), never the run's token: a saved notebook
keeps its outputs, and a ticket in them is spent (or expired) by the time anyone reads the file.
The gate answers that one request with a page that loopback origins may frame
(``frame-ancestors`` ``http://localhost:*`` ``http://127.0.0.1:*``); every other answer of the
lab still forbids framing. A notebook served from another machine (or behind a proxy) cannot
frame a lab on this one's loopback; see docs/remote.md."""

from __future__ import annotations

import html
from dataclasses import dataclass


@dataclass(frozen=True)
class LabView:
    """A framed view of a running lab, as a notebook cell shows it (``_repr_html_``)."""

    src: str  # the lab's address with a single-use embed ticket
    height: int = 640  # px
    width: str = "100%"

    def _repr_html_(self) -> str:
        return (
            f'<iframe src="{html.escape(self.src)}" width="{html.escape(self.width)}" '
            f'height="{int(self.height)}" style="border: 1px solid #ccc" '
            'allow="fullscreen" title="Trisphere lab"></iframe>'
        )

    def __repr__(self) -> str:
        address = self.src.split("?", 1)[0]
        return f"<LabView of {address} (shown in a notebook cell; the link is single use)>"
