"""The interactive lab: a live viser server for the three-legged robot and its neural control.

``Lab`` runs the simulation in real time on one thread, shows it in the browser through viser
and mjviser, and turns every control in the page into a request for the simulation thread.
``serve`` runs a lab until it is interrupted (``trisphere serve``).
"""

from app.server import Lab, LocalViserServer, serve

__all__ = ["Lab", "LocalViserServer", "serve"]
