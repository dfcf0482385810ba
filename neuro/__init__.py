"""Neural control of the three-legged reconfigurable robot (numpy only).

The modular network of Manoonpong et al. (CLAWAR 2013): MRC, VRN, CPG and PSN, with inputs
I1..I5 and motor neurons M1..M7. See :mod:`neuro.weights` for every number and its source.
"""

from neuro.braitenberg import Braitenberg
from neuro.controller import CONTROL_HZ, MODULES, Controller
from neuro.factory import make_controller
from neuro.files import as_controller, load, save
from neuro.network import Network, Neuron, Synapse
from neuro.protocol import KINDS, ControllerLike
from neuro.synapse_edits import synapse_key
from neuro.teaching import TEACHING
from neuro.weights import INPUTS, MOTORS

__all__ = [
    "CONTROL_HZ",
    "INPUTS",
    "KINDS",
    "MODULES",
    "MOTORS",
    "Braitenberg",
    "Controller",
    "ControllerLike",
    "Network",
    "Neuron",
    "Synapse",
    "TEACHING",
    "as_controller",
    "load",
    "make_controller",
    "save",
    "synapse_key",
]
