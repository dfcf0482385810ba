"""Every neuron, bias and weight of the controller, in one table, with the source of each number.

Origin tags: **S** = from a public source (the paper's text, or Manoonpong's public AMOSII
controller code, which uses the same four modules); **R** = reconstructed here so that the network
shows the behaviour the paper describes (the paper prints its weights only in Fig. 2).

Neuron names are stable and never renumbered, also when a module is removed:

====== ======= =====================================================================
name   module  role
====== ======= =====================================================================
I1     input   left IR sensor, -1 = nothing seen .. +1 = touching (I = 2p - 1)
I2     input   right IR sensor, same convention
I3     input   locomotion: 0 = wheels, 1 = legs
I4     input   body: 0 = transformed (open), 1 = dormant (closed sphere)
I5     input   sidestep direction: 0 = right, 1 = left
H1     MRC     left obstacle memory (drives the right front wheel M6)
H2     MRC     right obstacle memory (drives the left front wheel M4)
H3     glue    combines H1 and H2: "one side sees an obstacle"
H4     VRN     VRN input x (linear), from H3
H5     VRN     VRN input y (linear), from H2 and H1
H6-H9  VRN     the VRN's four hidden neurons
H10    VRN     VRN output, approximately 0.83 * x * y
H11    CPG     oscillator neuron c1
H12    CPG     oscillator neuron c2 (leads c1 by about 90 deg)
H13    PSN     layer 1: not-I5
H14    PSN     layer 1: I5
H15-18 PSN     layer 2: CPG signals gated by I5
H19-22 PSN     layer 3: shifted copies
H23    PSN     layer 4: output to M5
H24    PSN     layer 4: output to M3
H25    glue    wheel gate Gw (1 = wheels off: legged or dormant)
H26    glue    leg gate Gl (1 = legs off: wheeled or dormant)
H27-36 glue    push-pull pairs that pass (gate 0) or silence (gate 1) a motor signal
H37-38 glue    optional push-pull pair CPG -> rear leg M1 (off by default)
M1     motor   rear leg joint (+1 retracted into the shell, 0 stance)
M2     motor   rear wheel (-1 forward, 0 free rolling, +1 backward)
M3     motor   front leg joint (M3 side); stance 0, CPG swings it
M4     motor   front wheel on the left
M5     motor   front leg joint (M5 side)
M6     motor   front wheel on the right
M7     motor   body hinge (+1 closed sphere, -1 open)
====== ======= =====================================================================
"""

from __future__ import annotations

from neuro.network import Neuron, Origin, Synapse, Transfer

INPUTS = ("I1", "I2", "I3", "I4", "I5")
MOTORS = ("M1", "M2", "M3", "M4", "M5", "M6", "M7")
WHEEL_MOTORS = slice(1, 6, 2)  # M2, M4, M6: where the wheels sit in MOTORS
MODULES = ("MRC", "VRN", "CPG", "PSN")

# --- MRC: minimal recurrent controller (Huelse et al. 2004; values of the AMOSII code) -------
MRC_INPUT = 7.0  # S
MRC_SELF = 5.4  # S
MRC_CROSS = -3.55  # S

# --- VRN: velocity regulating network (constants printed in the paper, Fig. 2) --------------
VRN_A = 1.7246  # S
VRN_B = -2.48285  # S
VRN_C = -1.7246  # S
VRN_OUT = 0.5  # S (AMOSII code)

# --- CPG: two-neuron SO(2) oscillator (AMOSII code) ------------------------------------------
CPG_DIAG = 1.5  # S
CPG_OFF = 0.4  # S
CPG_BIAS = 0.01  # S
CPG_START = 0.001  # S: small non-zero start so that the oscillation sets in at once

# --- PSN: phase switching network (Manoonpong et al. 2008; AMOSII code) ----------------------
PSN_GATE = -5.0  # S
PSN_SIGNAL = 0.5  # S
PSN_SHIFT = 0.5  # S
PSN_SUM = 3.0  # S
PSN_OUT_BIAS = -1.35  # S

# --- Glue for the three-legged robot (all R) -------------------------------------------------
GATE_GAIN = 5.0  # R: I3/I4 -> gate neurons, steep enough to saturate at 0/1 inputs
PUSH_PULL = 8.0  # R: gate -> push-pull pair; a gate of 1 saturates both halves
WHEEL_GAIN = 2.0  # R: H1/H2 -> front wheel pairs
REAR_GAIN = 2.5  # R: VRN output (about +-0.7) -> rear wheel pair, so M2 reaches about +-0.95
LEG_GAIN = 2.0  # R: PSN outputs (about +-0.47) -> leg pairs, so M3/M5 swing about +-0.9
DORMANT_LEG = 3.0  # R: I4 -> M1, M3, M5: legs retract fully in dormant mode
HINGE_GAIN = 4.0  # R: I4 -> M7
HINGE_BIAS = -2.0  # R: M7 = tanh(4*I4 - 2): +0.96 closed, -0.96 open


def _n(
    name: str,
    module: str,
    role: str,
    transfer: Transfer = "tanh",
    bias: float = 0.0,
    origin: Origin = "S",
) -> Neuron:
    return Neuron(name, module, role, transfer, bias, origin)


def _s(source: str, target: str, weight: float, origin: Origin, note: str = "") -> Synapse:
    return Synapse(source, target, weight, origin, note)


MRC_NEURONS = (
    _n("H1", "MRC", "left obstacle memory"),
    _n("H2", "MRC", "right obstacle memory"),
)
MRC_SYNAPSES = (
    _s("I1", "H1", MRC_INPUT, "S"),
    _s("I2", "H2", MRC_INPUT, "S"),
    _s("H1", "H1", MRC_SELF, "S", "self excitation: hysteresis"),
    _s("H2", "H2", MRC_SELF, "S", "self excitation: hysteresis"),
    _s("H2", "H1", MRC_CROSS, "S", "mutual inhibition: one side wins in a corner"),
    _s("H1", "H2", MRC_CROSS, "S", "mutual inhibition"),
)

MRC_RECURRENT = MRC_SYNAPSES[2:]  # self and cross synapses: the memory

VRN_NEURONS = (
    _n("H4", "VRN", "VRN input x", transfer="linear"),
    _n("H5", "VRN", "VRN input y", transfer="linear"),
    _n("H6", "VRN", "VRN hidden h1", bias=VRN_B),
    _n("H7", "VRN", "VRN hidden h2", bias=VRN_B),
    _n("H8", "VRN", "VRN hidden h3", bias=VRN_B),
    _n("H9", "VRN", "VRN hidden h4", bias=VRN_B),
    _n("H10", "VRN", "VRN output ~ x*y"),
)
VRN_SYNAPSES = (
    _s("H4", "H6", VRN_A, "S"),
    _s("H5", "H6", VRN_A, "S"),
    _s("H4", "H7", VRN_C, "S"),
    _s("H5", "H7", VRN_C, "S"),
    _s("H4", "H8", VRN_A, "S"),
    _s("H5", "H8", VRN_C, "S"),
    _s("H4", "H9", VRN_C, "S"),
    _s("H5", "H9", VRN_A, "S"),
    _s("H6", "H10", VRN_OUT, "S"),
    _s("H7", "H10", VRN_OUT, "S"),
    _s("H8", "H10", -VRN_OUT, "S"),
    _s("H9", "H10", -VRN_OUT, "S"),
)

CPG_NEURONS = (
    _n("H11", "CPG", "oscillator c1", bias=CPG_BIAS),
    _n("H12", "CPG", "oscillator c2", bias=CPG_BIAS),
)
CPG_SYNAPSES = (
    _s("H11", "H11", CPG_DIAG, "S"),
    _s("H12", "H11", CPG_OFF, "S"),
    _s("H11", "H12", -CPG_OFF, "S"),
    _s("H12", "H12", CPG_DIAG, "S"),
)
CPG_INITIAL = {"H11": CPG_START, "H12": CPG_START}

PSN_NEURONS = (
    _n("H13", "PSN", "not I5", bias=1.0),
    _n("H14", "PSN", "I5"),
    _n("H15", "PSN", "c1 unless I5 = 0"),
    _n("H16", "PSN", "c2 unless I5 = 1"),
    _n("H17", "PSN", "c2 unless I5 = 0"),
    _n("H18", "PSN", "c1 unless I5 = 1"),
    _n("H19", "PSN", "shifted H15", bias=PSN_SHIFT),
    _n("H20", "PSN", "shifted H16", bias=PSN_SHIFT),
    _n("H21", "PSN", "shifted H17", bias=PSN_SHIFT),
    _n("H22", "PSN", "shifted H18", bias=PSN_SHIFT),
    _n("H23", "PSN", "output to M5", bias=PSN_OUT_BIAS),
    _n("H24", "PSN", "output to M3", bias=PSN_OUT_BIAS),
)
PSN_SYNAPSES = (
    _s("I5", "H13", -1.0, "S"),
    _s("I5", "H14", 1.0, "S"),
    _s("H11", "H15", PSN_SIGNAL, "S"),
    _s("H13", "H15", PSN_GATE, "S"),
    _s("H12", "H16", PSN_SIGNAL, "S"),
    _s("H14", "H16", PSN_GATE, "S"),
    _s("H12", "H17", PSN_SIGNAL, "S"),
    _s("H13", "H17", PSN_GATE, "S"),
    _s("H11", "H18", PSN_SIGNAL, "S"),
    _s("H14", "H18", PSN_GATE, "S"),
    _s("H15", "H19", PSN_SHIFT, "S"),
    _s("H16", "H20", PSN_SHIFT, "S"),
    _s("H17", "H21", PSN_SHIFT, "S"),
    _s("H18", "H22", PSN_SHIFT, "S"),
    _s("H19", "H23", PSN_SUM, "S"),
    _s("H20", "H23", PSN_SUM, "S"),
    _s("H21", "H24", PSN_SUM, "S"),
    _s("H22", "H24", PSN_SUM, "S"),
)

# Glue: the wiring of Fig. 2 for this robot. Always present; its synapses to a removed module
# are dropped with it.
GLUE_NEURONS = (
    _n("H3", "glue", "one side sees an obstacle", bias=2.0, origin="R"),
    _n("H25", "glue", "wheel gate Gw (1 = wheels off)", origin="R"),
    _n("H26", "glue", "leg gate Gl (1 = legs off)", bias=GATE_GAIN, origin="R"),
    *(
        _n(f"H{27 + 2 * i + half}", "glue", f"{motor} push-pull {'+-'[half]}", origin="R")
        for i, motor in enumerate(("M2", "M4", "M6", "M3", "M5"))
        for half in (0, 1)
    ),
)
MOTOR_NEURONS = (
    _n("M1", "motor", "rear leg joint"),
    _n("M2", "motor", "rear wheel"),
    _n("M3", "motor", "front leg joint (M3 side)"),
    _n("M4", "motor", "left front wheel"),
    _n("M5", "motor", "front leg joint (M5 side)"),
    _n("M6", "motor", "right front wheel"),
    _n("M7", "motor", "body hinge", bias=HINGE_BIAS, origin="R"),
)


def _push_pull(
    signal: str, gain: float, gate: str, pair: tuple[str, str], motor: str
) -> tuple[Synapse, ...]:
    """``motor <- tanh(gain*x + 8*G) + tanh(gain*x - 8*G)``: about 2*tanh(gain*x) when the gate
    is 0, about 0 when it is 1 (both halves saturate in opposite directions)."""
    plus, minus = pair
    return (
        _s(signal, plus, gain, "R"),
        _s(gate, plus, PUSH_PULL, "R"),
        _s(signal, minus, gain, "R"),
        _s(gate, minus, -PUSH_PULL, "R"),
        _s(plus, motor, 1.0, "R"),
        _s(minus, motor, 1.0, "R"),
    )


GLUE_SYNAPSES = (
    # H3 = tanh(H1 + H2 + 2): about 0 on a free path, about 1 when either side is active.
    _s("H1", "H3", 1.0, "R"),
    _s("H2", "H3", 1.0, "R"),
    _s("H3", "H4", 1.0, "R", "H3 -> VRN input x (paper text)"),
    # y = (H2 - H1)/2: the paper feeds H2; the extra H1 synapse zeroes y when both sides fire,
    # so that backing up (I1 = I2 = +1) leaves the rear wheel idle and goes straight.
    _s("H2", "H5", 0.5, "R", "H2 -> VRN input y (paper text)"),
    _s("H1", "H5", -0.5, "R", "additional synapse: straight backward motion"),
    _s("I3", "H25", GATE_GAIN, "R"),
    _s("I4", "H25", GATE_GAIN, "R"),
    _s("I3", "H26", -GATE_GAIN, "R"),
    _s("I4", "H26", GATE_GAIN, "R"),
    *_push_pull("H10", REAR_GAIN, "H25", ("H27", "H28"), "M2"),
    *_push_pull("H2", WHEEL_GAIN, "H25", ("H29", "H30"), "M4"),
    *_push_pull("H1", WHEEL_GAIN, "H25", ("H31", "H32"), "M6"),
    *_push_pull("H24", LEG_GAIN, "H26", ("H33", "H34"), "M3"),
    *_push_pull("H23", LEG_GAIN, "H26", ("H35", "H36"), "M5"),
    _s("I4", "M1", DORMANT_LEG, "R", "dormant: rear leg retracts"),
    _s("I4", "M3", DORMANT_LEG, "R", "dormant: front leg retracts"),
    _s("I4", "M5", DORMANT_LEG, "R", "dormant: front leg retracts"),
    _s("I4", "M7", HINGE_GAIN, "R", "dormant: body closes"),
)

# The paper's dashed arrows are "additional synapses which can be added to obtain more
# locomotion behaviors" without saying which. Ours: the CPG also swings the rear leg M1 in
# legged mode (gated like the front legs), so that all three legs take part in the gait.
OPTIONAL_NEURONS = (
    _n("H37", "optional", "M1 push-pull +", origin="R"),
    _n("H38", "optional", "M1 push-pull -", origin="R"),
)
OPTIONAL_SYNAPSES = _push_pull("H11", LEG_GAIN * 0.5, "H26", ("H37", "H38"), "M1")

MODULE_TABLE: dict[str, tuple[tuple[Neuron, ...], tuple[Synapse, ...]]] = {
    "MRC": (MRC_NEURONS, MRC_SYNAPSES),
    "VRN": (VRN_NEURONS, VRN_SYNAPSES),
    "CPG": (CPG_NEURONS, CPG_SYNAPSES),
    "PSN": (PSN_NEURONS, PSN_SYNAPSES),
    "glue": (GLUE_NEURONS, GLUE_SYNAPSES),
    "motor": (MOTOR_NEURONS, ()),
    "optional": (OPTIONAL_NEURONS, OPTIONAL_SYNAPSES),
}
INITIAL = dict(CPG_INITIAL)

# --- Proprioception, damage detector and learned synapses (all R) -----------------------------
# The paper's outlook: "proprioceptive sensors (rotational sensors of wheels and joint angle
# sensors of leg joints) for damage detection and ... neural learning [11]". These neurons are
# not part of Fig. 2's network: they form the detector (neuro.damage_detector) and the learner
# (neuro.learning), which read the inputs below and add learned synapses onto motor neurons.
#: Proprioceptive input neurons (linear buffers), each in its motor neuron's units so that an
#: efference copy and its feedback compare directly: a wheel's speed as the neuron value that
#: commands it (-1 = full speed forward), a joint's angle as the neuron value whose target it is.
PROPRIO_INPUTS = (
    ("P1", "M1", "rear leg angle (R: (stance - angle) / LEG_SWING)"),
    ("P2", "M2", "rear wheel speed (R: -speed * sign / wheel_speed_max)"),
    ("P3", "M3", "right front leg angle (R)"),
    ("P4", "M4", "left front wheel speed (R)"),
    ("P5", "M5", "left front leg angle (R)"),
    ("P6", "M6", "right front wheel speed (R)"),
    ("P7", "M7", "body hinge angle (R: 0.9 - 1.8 * angle / open angle)"),
)
PROPRIO = tuple(name for name, _, _ in PROPRIO_INPUTS)
"""P1..P7: input neurons a network may connect to any of its neurons (a network without a
synapse from them has none of them, so the paper's network is unchanged)."""
#: The range each proprioceptive input is clamped to (motor units; a reading beyond the
#: motor's range, a wheel spun by the body, still counts but cannot run away).
PROPRIO_RANGE = (-2.0, 2.0)
#: Detector output neurons, one per watched part, 0 (healthy) .. 1 (damaged); trace columns
#: ``detect_<part>``.
DETECTOR_NEURONS = (
    *(("D" + m[1:], m, f"{m} fails: command and feedback disagree (R)") for m in MOTORS),
    ("D8", "IR1", "left IR sensor stuck: its reading stops changing (R)"),
    ("D9", "IR2", "right IR sensor stuck (R)"),
)
#: The plastic synapses the learner may change (source detector neuron -> motor neuron): after a
#: front wheel fails, the rear wheel M2 steers against the turn the healthy front wheel causes.
LEARNED_SYNAPSES = (
    ("D4", "M2", "left front wheel failed -> rear wheel steers (R, learned)"),
    ("D6", "M2", "right front wheel failed -> rear wheel steers (R, learned)"),
)
