"""The toy simulation the lab's tests run on (``tests.support.toy_lab``) is a ``SimulationLike``."""

from __future__ import annotations

from app.sim.protocols import SimulationLike
from robot import trace as tr
from tests.support.toy_lab import CONTROL_DT, ToySimulation


def test_toy_simulation_satisfies_the_protocol() -> None:
    import neuro

    sim = ToySimulation(controller=neuro.Controller())
    assert isinstance(sim, SimulationLike)
    t0 = sim.time
    sim.step()
    assert sim.time - t0 == __import__("pytest").approx(CONTROL_DT)
    assert len(sim.data.sensordata) == 2
    assert len(sim.trace) == 1 and sim.trace["time_s"][0] == sim.time
    assert sim.trace["mode"][0] == "wheeled" and sim.trace["ir_left_p"][0] == 0.0
    sim.controller = neuro.Braitenberg()
    assert len(sim.trace) == 0 and sim.trace.neurons == tr.MOTORS
