"""The three-legged spherical robot in MuJoCo and its closed-loop simulation.

``robot.model`` builds the robot and its arenas as an ``MjSpec`` from named constants,
``robot.mapping`` joins the neural controller's signals to the actuators and sensors, and
``robot.Simulation`` runs the loop. ``robot.render``, imported on its own, draws a saved run
as a video (writing the file needs the ``render`` extra).
"""

from robot.arenas import ARENAS, ArenaConfig
from robot.mapping import WHEEL_NEURON
from robot.model import MECHANICS, WHEEL_MODELS, RobotParams, build_spec
from robot.simulation import ModelError, Simulation, SimulationDiverged
from robot.trace import Trace

__all__ = [
    "ARENAS",
    "MECHANICS",
    "WHEEL_MODELS",
    "WHEEL_NEURON",
    "ArenaConfig",
    "ModelError",
    "RobotParams",
    "Simulation",
    "SimulationDiverged",
    "Trace",
    "build_spec",
]
