"""A path drawn in the scene in fixed chunks, so that a growing path sends only its newest part.

A path of 2000 points as one line-segments node is 48 kB, resent whole whenever it grows. Here
point ``i`` (counted since the path began) belongs to chunk ``i // TRAIL_CHUNK``; a chunk once
full is never sent again, the open one is resent as it grows (at most TRAIL_CHUNK points), and
points dropped from the front take their chunk with them once all of it is gone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

TRAIL_CHUNK = 64  # points per chunk: the open chunk is at most 1.5 kB


class TrailDrawing:
    """A path under the scene node ``name`` (a frame whose visibility is the path's)."""

    def __init__(
        self,
        server: viser.ViserServer,
        name: str,
        color: tuple[int, int, int],
        *,
        thickness: float = 3.0,
        visible: bool = True,
        chunk: int = TRAIL_CHUNK,
    ) -> None:
        self.server = server
        self.name = name
        self.color = color
        self.thickness = thickness
        self.chunk = chunk
        self.root = server.scene.add_frame(name, show_axes=False, visible=visible)
        self._chunks: dict[int, Any] = {}  # chunk number -> its line-segments handle
        self._drawn: dict[int, int] = {}  # chunk number -> end (exclusive) of the points drawn
        self._key: Any = None
        self.pushes = 0  # line-segment nodes sent, for the tests of what travels

    @property
    def visible(self) -> bool:
        return bool(self.root.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = value

    def show(self, points: np.ndarray, first: int = 0, key: Any = None) -> None:
        """Draw the path through ``points`` (n, 3), the first of which is point ``first`` of
        the path; ``key`` names the path (a new key draws a new path from scratch)."""
        if key != self._key:
            self.clear()
            self._key = key
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        end = first + len(points)
        c = self.chunk
        for k in [k for k in self._chunks if (k + 1) * c < first]:
            self._drop(k)
        if end - first < 2:
            return
        for k in range(first // c, (end - 2) // c + 1):
            lo, hi = max(k * c, first), min((k + 1) * c + 1, end)  # + 1: joins the next chunk
            if self._drawn.get(k) == hi or hi - lo < 2:
                continue
            pts = points[lo - first : hi - first]
            self._chunks[k] = self.server.scene.add_line_segments(
                f"{self.name}/{k}",
                np.stack([pts[:-1], pts[1:]], axis=1),
                self.color,
                thickness=self.thickness,
                thickness_units="screen",
            )
            self._drawn[k] = hi
            self.pushes += 1

    def points(self) -> np.ndarray:
        """The points drawn now (m, 3), in order (for tests: what a page shows)."""
        parts: list[np.ndarray] = []
        for k in sorted(self._chunks):
            segments = self._chunks[k].points
            pts = np.concatenate([segments[:, 0], segments[-1:, 1]])
            parts.append(pts if not parts else pts[1:])
        return np.concatenate(parts) if parts else np.zeros((0, 3), np.float32)

    def clear(self) -> None:
        for k in list(self._chunks):
            self._drop(k)

    def _drop(self, k: int) -> None:
        self._chunks.pop(k).remove()
        self._drawn.pop(k, None)
