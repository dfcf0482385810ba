"""Damage to a running robot, its proprioception, and the neural detector and learner that
watch it (:meth:`robot.Simulation.damage`, :meth:`~robot.Simulation.repair`,
:meth:`~robot.Simulation.set_learning`).

Parts are named after the motor neurons that drive them (M1..M7, see :mod:`robot.mapping`)
and the IR sensors after the inputs they feed (IR1 left, I1; IR2 right, I2). Kinds:

========= ======================= ==========================================================
kind      parts                   what the physics does
========= ======================= ==========================================================
dead      M1..M7                  the motor gives no torque: a wheel rolls freely, a leg or
                                  the hinge swings under the load
jammed    M1..M7                  the joint is locked where it is (a friction of
                                  :data:`JAM_TORQUE`, far above any load) and the motor gives
                                  no torque
weak      M1..M7                  the motor's torque limit times ``amount`` (0 <= amount < 1)
dead      IR1, IR2                the sensor reads "nothing seen"
stuck     IR1, IR2                the sensor keeps the reading it had when it failed
========= ======================= ==========================================================

Every change is to the model's actuator limits and joint friction, which a repair puts back to
the numbers the model was built with (so a repaired robot is the healthy one, bit for bit). The
damages of a run are events in the trace's metadata (``meta["damage"]``: the first row each
affects, part, kind, amount, a stuck reading) and the columns ``damage_<part>``; a restore
re-applies those in force at its row.

**Proprioception.** The wheel speed sensors and the joint potentiometers (MuJoCo ``jointvel``
and ``jointpos`` sensors, :mod:`robot.model`) with Gaussian noise of :data:`WHEEL_NOISE` and
:data:`JOINT_NOISE`, drawn from the simulation's seed and the period's index as the IR noise is.
They feed the detector as the proprioceptive inputs P1..P7 of :mod:`neuro.weights`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from neuro import damage_detector as dd
from neuro import learning
from robot import mapping
from robot.model import LEG_NAMES, RobotParams


class Robot(Protocol):
    """What a :class:`Body` reads of the simulation it belongs to (its closed loop,
    ``robot.closed_loop.ClosedLoop``): the model and its data, the sensor slices, the seed and
    the period's noise index."""

    model: mujoco.MjModel
    data: mujoco.MjData
    params: RobotParams
    control_hz: float

    @property
    def seed(self) -> int: ...

    _noise_index: int
    _s_wheel: slice
    _s_pot: slice
    _s_gyro: slice
    _i_lid: int


PARTS = ("M1", "M2", "M3", "M4", "M5", "M6", "M7", "IR1", "IR2")
KINDS = ("dead", "jammed", "weak", "stuck")
MOTOR_KINDS = ("dead", "jammed", "weak")
SENSOR_KINDS = ("dead", "stuck")
#: Friction that locks a jammed joint (N*m): 40 times the strongest motor of the robot.
JAM_TORQUE = 120.0
#: Standard deviation of the wheel speed sensor noise (rad/s) and of the potentiometers (rad).
WHEEL_NOISE = 0.1
JOINT_NOISE = 0.003
#: Standard deviation of the wheel motors' current sensors, as torque (N*m; 0.4 % of the
#: motor's 0.5 N*m limit). R. Drawn on a stream of its own, so the other noises are unchanged.
TORQUE_NOISE = 0.002
NOISE_BLOCK = 1024
#: Part of each motor neuron: ("wheel" | "leg" | "lid", leg name).
_MOTOR = {
    **{f"M{n + 1}": ("wheel", LEG_NAMES[k]) for k, n in enumerate(mapping.WHEEL_NEURON)},
    **{f"M{n + 1}": ("leg", LEG_NAMES[k]) for k, n in enumerate(mapping.LEG_NEURON)},
    "M7": ("lid", ""),
}
STATE_SIZE = dd.STATE_SIZE + learning.STATE_SIZE
_WHEEL = list(mapping.WHEEL_NEURON)
_HEALTHY = [0.0] * len(PARTS)
_LEG = list(mapping.LEG_NEURON)


@dataclass(frozen=True)
class Damage:
    """One damage event: from trace row ``row`` on, ``part`` is ``kind`` (``"repair"``: healthy
    again); ``amount`` the torque fraction left (weak), ``value`` the stuck IR reading (m)."""

    row: int
    part: str
    kind: str
    amount: float | None = None
    value: float | None = None


def check(part: Any, kind: Any, amount: Any = None) -> tuple[str, str, float | None]:
    """``(part, kind, amount)`` checked, or ValueError in one line naming the valid choices."""
    if part not in PARTS:
        raise ValueError(f"unknown part {part!r:.20}; choose from {', '.join(PARTS)}")
    if kind not in KINDS:
        raise ValueError(f"unknown damage kind {kind!r:.20}; choose from {', '.join(KINDS)}")
    valid = SENSOR_KINDS if part.startswith("IR") else MOTOR_KINDS
    if kind not in valid:
        what = "an IR sensor" if part.startswith("IR") else "a motor"
        raise ValueError(
            f"a {kind} damage cannot apply to {part}, {what}; its kinds are {', '.join(valid)}"
        )
    if kind == "weak":
        if amount is None:
            raise ValueError(
                "a weak motor needs amount, the torque fraction left (0 <= amount < 1)"
            )
        try:
            a = float(amount)
        except (TypeError, ValueError):
            raise ValueError(f"amount must be a number in [0, 1), not {amount!r:.20}") from None
        if not (math.isfinite(a) and 0.0 <= a < 1.0):
            raise ValueError(f"amount must be a number in [0, 1), not {a}")
        return part, kind, a
    if amount is not None:
        raise ValueError(f"only a weak motor takes amount; {kind} takes none")
    return part, kind, None


class Body:
    """The damages, proprioception, detector and learner of one simulation."""

    def __init__(self, sim: Robot) -> None:
        self.sim = sim
        m = sim.model
        self._wheel_joint = {n: m.joint(f"wheel_{n}").id for n in LEG_NAMES}
        self._leg_act = {n: m.actuator(f"leg_{n}").id for n in LEG_NAMES}
        self._leg_dof = {n: int(m.jnt_dofadr[m.joint(f"leg_{n}").id]) for n in LEG_NAMES}
        self._lid_act = m.actuator("body_hinge").id
        self._lid_dof = int(m.jnt_dofadr[m.joint("body_hinge").id])
        self._healthy = (m.jnt_actfrcrange.copy(), m.actuator_forcerange.copy(),
                         m.dof_frictionloss.copy())  # fmt: skip
        self.active: dict[str, Damage] = {}
        self.detector = dd.DamageDetector(sim.control_hz)
        self.learner = learning.Learner(sim.seed)
        self._noise_block = -1
        self._noise_buf = np.zeros((NOISE_BLOCK, 10))
        # The wheel motors (rear, left, right): their speed loop's two actuators, the wheel
        # joint's degree of freedom, the healthy torque limit (the current sensor's unit).
        self._wheel_list = [
            (m.actuator(f"wheel_{n}_drive").id, m.actuator(f"wheel_{n}_damp").id,
             int(m.jnt_dofadr[self._wheel_joint[n]]),
             float(m.jnt_actfrcrange[self._wheel_joint[n], 1]))
            for n in LEG_NAMES
        ]  # fmt: skip
        stance = sim.params.leg_stance_angle
        self._stance = stance
        self._lid_open = sim.params.lid_open_angle
        self._wheel_scale = -mapping.WHEEL_SIGN / sim.params.wheel_speed_max
        self._wheel_scale_list = self._wheel_scale.tolist()
        self._straight = False

    # ------------------------------------------------------------- damages
    def apply(self, damage: Damage) -> None:
        """Make ``damage`` (checked) the state of its part."""
        self.active.pop(damage.part, None)
        if damage.kind != "repair":
            self.active[damage.part] = damage
        self._set_model()

    def clear(self) -> None:
        self.active.clear()
        self._set_model()

    def _set_model(self) -> None:
        m = self.sim.model
        frc, force, friction = self._healthy
        m.jnt_actfrcrange[:] = frc
        m.actuator_forcerange[:] = force
        m.dof_frictionloss[:] = friction
        for part, dmg in self.active.items():
            if part.startswith("IR"):
                continue
            what, leg = _MOTOR[part]
            left = 0.0 if dmg.kind in ("dead", "jammed") else float(dmg.amount or 0.0)
            if what == "wheel":
                j = self._wheel_joint[leg]
                m.jnt_actfrcrange[j] = frc[j] * left
                dof = int(m.jnt_dofadr[j])
            else:
                act = self._leg_act[leg] if what == "leg" else self._lid_act
                m.actuator_forcerange[act] = force[act] * left
                dof = self._leg_dof[leg] if what == "leg" else self._lid_dof
            if dmg.kind == "jammed":
                m.dof_frictionloss[dof] = JAM_TORQUE

    @property
    def flags(self) -> list[float]:
        """1.0 per damaged part, in :data:`PARTS` order."""
        active = self.active
        if not active:
            return _HEALTHY
        return [1.0 if p in active else 0.0 for p in PARTS]

    def ir(self, left: float, right: float) -> tuple[float, float]:
        """The IR readings the controller sees (m, -1 = nothing seen) with the sensors' damage."""
        out = [left, right]
        for k, part in enumerate(("IR1", "IR2")):
            dmg = self.active.get(part)
            if dmg is None:
                continue
            out[k] = -1.0 if dmg.kind == "dead" else float(dmg.value)  # type: ignore[arg-type]
        return out[0], out[1]

    # ------------------------------------------------------- proprioception
    def _noise(self, index: int) -> np.ndarray:
        block, i = divmod(index, NOISE_BLOCK)
        if block != self._noise_block:
            rng = np.random.default_rng((self.sim.seed, 0x9C0, block))
            buf = np.empty((NOISE_BLOCK, 10))
            buf[:, :7] = rng.normal(0.0, 1.0, (NOISE_BLOCK, 7))
            buf[:, :3] *= WHEEL_NOISE
            buf[:, 3:7] *= JOINT_NOISE
            torque = np.random.default_rng((self.sim.seed, 0x70C, block))
            buf[:, 7:] = torque.normal(0.0, TORQUE_NOISE, (NOISE_BLOCK, 3))
            self._noise_buf, self._noise_block = buf, block
        row: np.ndarray = self._noise_buf[i]
        return row

    def proprioception(self, index: int) -> dict[str, np.ndarray | float]:
        """The noisy proprioceptive readings of period ``index``: wheel speeds (rad/s), leg
        angles (rad; rear, left, right), hinge angle (rad)."""
        sim = self.sim
        sd = sim.data.sensordata
        n = self._noise(index)
        return {
            "wheel_speeds": sd[sim._s_wheel] + n[:3],
            "leg_angles": sd[sim._s_pot] + n[3:6],
            "lid_angle": float(sd[sim._i_lid]) + float(n[6]),
        }

    def inputs(self, index: int) -> np.ndarray:
        """P1..P7 (:data:`neuro.weights.PROPRIO_INPUTS`): the readings in motor units."""
        return np.array(self._inputs(index))

    def readings(self, names: tuple[str, ...], index: int) -> list[float]:
        """The proprioceptive inputs ``names`` (of P1..P7) of period ``index``."""
        p = self._inputs(max(0, index))
        return [p[int(name[1:]) - 1] for name in names]

    def _inputs(self, index: int) -> list[float]:
        sim = self.sim
        sd = sim.data.sensordata
        n = self._noise(index).tolist()
        wheels = sd[sim._s_wheel].tolist()
        legs = sd[sim._s_pot].tolist()
        p = [0.0] * 7
        scale, stance, swing = self._wheel_scale_list, self._stance, mapping.LEG_SWING
        for k in range(3):
            p[_WHEEL[k]] = (wheels[k] + n[k]) * scale[k]
            p[_LEG[k]] = (stance - (legs[k] + n[3 + k])) / swing
        p[6] = _lid_units(float(sd[sim._i_lid]) + n[6], self._lid_open)
        return p

    # ------------------------------------------------------------ the loop
    def motors(self, motors: np.ndarray) -> np.ndarray:
        """The motor neurons with the learned synapses (and, while learning, the reflex)."""
        lrn = self.learner
        m3, m1, m5 = float(motors[3]), float(motors[1]), float(motors[5])
        tol = learning.STRAIGHT_TOLERANCE
        self._straight = abs(m3 - m5) < tol and abs(m1) < tol and m3 < -0.5
        if not lrn.on and not lrn.learned:
            return motors
        add = lrn.contribution(self.detect, self.sim._noise_index)
        if lrn.on and self._straight:
            add["M2"] = add.get("M2", 0.0) + lrn.reflex_output()
        if not any(add.values()):
            return motors
        out = motors.copy()
        for target, value in add.items():
            k = int(target[1:]) - 1
            out[k] = min(1.0, max(-1.0, out[k] + value))
        return out

    @property
    def detect(self) -> dict[str, float]:
        return dict(zip(dd.NEURONS, self.detector.outputs, strict=True))

    def sense(self, cmd: mapping.Commands, ir: tuple[float, float]) -> None:
        """After the physics step: the detector compares the commands of the period with the
        proprioceptive feedback (in :data:`neuro.damage_detector.ORDER`), then the learner
        learns (only while it is on or has learned something; else its yaw filter runs on)."""
        sim = self.sim
        d = sim.data
        sd = d.sensordata
        n = self._noise(sim._noise_index).tolist()
        # Wheels: the torque the speed loop asks (within the healthy limit) and what the
        # current sensor reports, as fractions of the limit.
        af = d.actuator_force.tolist()
        frc = d.qfrc_actuator.tolist()
        efference = [0.0] * 7
        feedback = [0.0] * 7
        for k, (drive, damp, dof, limit) in enumerate(self._wheel_list):
            asked = af[drive] + af[damp]
            efference[k] = max(-1.0, min(1.0, asked / limit))
            feedback[k] = (frc[dof] + n[7 + k]) / limit
        # Joints (legs rear, left, right; then the hinge), in motor units.
        stance, swing = self._stance, mapping.LEG_SWING
        legs = sd[sim._s_pot].tolist()
        for k, target in enumerate(cmd.leg.tolist()):
            efference[3 + k] = (stance - target) / swing
            feedback[3 + k] = (stance - (legs[k] + n[3 + k])) / swing
        efference[6] = _lid_units(float(cmd.lid), self._lid_open)
        feedback[6] = _lid_units(float(sd[sim._i_lid]) + n[6], self._lid_open)
        self.detector.step(efference, feedback, ir[0], ir[1])
        gyro_z = float(sd[sim._s_gyro.start + 2])
        lrn = self.learner
        if lrn.on or lrn.learned:
            lrn.learn(self.detect, gyro_z, self._straight)
        else:
            lrn.idle(gyro_z, self._straight)

    def learning_meta(self) -> dict[str, Any]:
        """What the learner is and has learned, for the trace's metadata."""
        lrn = self.learner
        return {"on": lrn.on, "rate": lrn.rate, "weights": lrn.weights,
                "ico": lrn.w_ico.tolist(), "reward": lrn.w_rl.tolist()}  # fmt: skip

    # ---------------------------------------------------------------- state
    def get_state(self) -> np.ndarray:
        state = np.zeros(STATE_SIZE)
        self.write_state(state)
        return state

    def write_state(self, out: np.ndarray) -> None:
        """:meth:`get_state` into ``out`` (a trace row's state, without allocating)."""
        out[:] = [*self.detector.state_list(), *self.learner.state_list()]

    def set_state(self, state: np.ndarray) -> None:
        self.detector.set_state(state[: dd.STATE_SIZE])
        self.learner.set_state(state[dd.STATE_SIZE :])

    def events_at(self, events: list[dict[str, Any]], row: int) -> dict[str, Damage]:
        """The damages in force at ``row`` after ``events`` (as in ``meta["damage"]``)."""
        active: dict[str, Damage] = {}
        for e in events:
            dmg = Damage(**e)
            if dmg.row > row:
                continue
            active.pop(dmg.part, None)
            if dmg.kind != "repair":
                active[dmg.part] = dmg
        return active


def event(dmg: Damage) -> dict[str, Any]:
    return asdict(dmg)


def _lid_units(angle: float, open_angle: float) -> float:
    """A hinge angle as the M7 value whose target it is (0.9 closed .. -0.9 open)."""
    return mapping.LID_CLOSED_M - 2.0 * mapping.LID_CLOSED_M * angle / open_angle
