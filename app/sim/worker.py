"""The background threads of the lab: each runs its ``_main`` until stopped."""

from __future__ import annotations

import threading


class Worker:
    """A daemon thread that runs :meth:`_main` until :meth:`stop` sets ``self._stop``.

    ``_main`` must return soon after ``self._stop`` is set (it waits on it, not on sleeps), so
    that a lab stops within its shutdown budget.
    """

    thread_name = "trisphere-worker"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._main, name=self.thread_name, daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _main(self) -> None:
        raise NotImplementedError
