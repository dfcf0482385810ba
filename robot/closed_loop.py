"""The closed loop of a :class:`robot.Simulation`, one control period at a time: read the
sensors, update the controller, map its motor neurons onto the actuators, advance the physics
(:meth:`ClosedLoop.step`, one period of :mod:`robot.period`), and the state the loop carries
from one period to the next.

That state (IR noise position, filtered accelerometer and tilt, rest timer, righting, leg
targets, the IR readings seen: :class:`robot.period.PeriodState`, in the one array the
compiled period updates; walls touched, the last motor outputs) is the loop's own; the trace
rows (:mod:`robot.sim_record`) write it and :mod:`robot.sim_state` saves and restores it.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import mujoco
import numpy as np

import neuro
from robot import damage as dmg
from robot import mapping, period
from robot import trace as tr
from robot.model import RobotParams
from robot.sim_model import Addresses
from robot.wheels import WheelGrounds

#: Standard deviation of the IR distance noise (m), drawn from the simulation's seed.
IR_NOISE = 0.005
#: Controller updates run before t = 0 so its outputs have settled on the start inputs.
CONTROLLER_WARMUP_STEPS = 5
#: IR noise samples drawn at a time. Block ``b`` of a run comes from the generator seeded with
#: ``(seed, b)``, so the noise of any control period follows from the seed and the period's
#: index alone, and a restored run draws the same noise as the original.
NOISE_BLOCK = 1024


class SimulationDiverged(RuntimeError):
    """The physics state became non-finite or MuJoCo raised a warning."""


def tilt_alpha(control_hz: float) -> float:
    """The weight of a new accelerometer reading in the filtered one the tilt is sensed from."""
    return 1.0 / (1.0 + mapping.TILT_FILTER_S * control_hz)


class Run(Protocol):
    """What the loop reads of its simulation (``robot.Simulation``): the model, its data and
    addresses, its settings and seed."""

    model: mujoco.MjModel
    data: mujoco.MjData
    params: RobotParams
    control_hz: float
    substeps: int
    addresses: Addresses
    grounds: WheelGrounds | None
    opening_tilt: float
    seed: int


class ClosedLoop(period.PeriodState):
    """The control periods of ``sim`` (its model, data and settings), with ``controller`` and
    ``recorder``. It is what the robot's :class:`~robot.damage.Body` reads (model, data,
    seed, sensor addresses, the period's noise index: :class:`robot.damage.Robot`), and what
    :func:`robot.period.step` runs a period of. What the period reads every time it keeps in
    attributes of its own: the addresses and constants, and the settings a user changes
    between periods (:attr:`ir_drives_inputs`, :attr:`record`, :attr:`trace`), which the
    simulation's properties of those names set. Its state between periods is in its
    underscored attributes (most of them :class:`~robot.period.PeriodState`'s), which its
    simulation's queries, :mod:`robot.period`, :mod:`robot.sim_record` and
    :mod:`robot.sim_state` read (and the last three write); the properties below are the
    read-only views for everyone else."""

    #: The trace the periods append their rows to (the simulation's :attr:`robot.Simulation.trace`).
    trace: tr.Trace

    def __init__(
        self, sim: Run, controller: neuro.ControllerLike, recorder: period.RowWriter, *,
        ir_drives_inputs: bool, record: bool,
    ) -> None:  # fmt: skip
        self.sim = sim
        self.model, self.data, self.params = sim.model, sim.data, sim.params
        self.control_hz, self.substeps = sim.control_hz, sim.substeps
        self.recorder = recorder
        a = sim.addresses
        self._i_ir, self._s_acc, self._s_gyro = a.i_ir, a.s_acc, a.s_gyro
        self._s_pot, self._i_lid, self._s_wheel = a.s_pot, a.i_lid, a.s_wheel
        self._a_leg, self._a_lid, self._a_cmd = a.a_leg, a.a_lid, a.a_cmd
        self._wall_geom, self._has_walls, self._wall_list = a.wall_geom, a.has_walls, a.wall_list
        self._grounds = sim.grounds
        self._tilt_alpha = tilt_alpha(self.control_hz)
        self.opening_tilt = sim.opening_tilt
        self._controller = controller
        #: The IR sensors drive I1 and I2 (:attr:`robot.Simulation.ir_drives_inputs`).
        self.ir_drives_inputs = ir_drives_inputs
        #: Each period appends its row to :attr:`trace` (:attr:`robot.Simulation.record`).
        self.record = record
        #: I1..I5 (the simulation sets them before the first period).
        self._inputs = np.zeros(5)
        period.load_kernels()
        self.body: dmg.Body = dmg.Body(self)

    @property
    def seed(self) -> int:
        """The simulation's seed, which the IR and proprioceptive noises are drawn from."""
        return self.sim.seed

    def reset(self, legs: np.ndarray) -> None:
        """The loop's state at the start of a run, the robot standing with leg targets
        ``legs``; the controller reset and warmed up on the inputs."""
        self._leg_tgt = legs
        self._controller.reset()
        self._motors = np.zeros(7)
        self.warm_up()
        self._wall_contacts = 0
        self._walls_touching: set[int] = set()
        self._noise_index = 0
        # The filtered accelerometer starts at the reading of a robot at rest, upright.
        self._acc_filter = [0.0, 0.0, -float(self.model.opt.gravity[2])]
        self._tilt = 0.0
        self._rest_s = 0.0  # rest is sensed, never assumed
        self._righting = False
        self._noise_block = -1
        self._noise_buf: list[list[float]] = []
        self.body.detector.reset()
        self._warnings = self._warning_count()

    def warm_up(self) -> None:
        for _ in range(CONTROLLER_WARMUP_STEPS):
            self._motors = np.asarray(self._controller.step(self._inputs), dtype=float)

    def _warning_count(self) -> int:
        # A view into the MjData (cached: building it costs more than summing it).
        if getattr(self, "_warning_data", None) is not self.data:
            self._warning_data = self.data
            self._warning_numbers = self.data.warning.number
        return int(self._warning_numbers.sum())

    # ---------------------------------------------------------------- queries
    def mode(self) -> str:
        """:attr:`robot.Simulation.mode`."""
        sd = self.data.sensordata
        return mapping.mode(sd[self._s_pot].tolist(), float(sd[self._i_lid]),
                            bool(self._inputs[2] > 0.5), self._tilt, self.params,
                            self._righting)  # fmt: skip

    def note(self, com_depth: float) -> str:
        """:attr:`robot.Simulation.note`, of a robot whose centre of mass is ``com_depth``
        below the centre of its closed shell."""
        sd = self.data.sensordata
        closed = float(sd[self._s_pot].max()) < mapping.RETRACT_TOLERANCE
        if self._righting:
            return "tipped over: wheels braked, closing to roll upright and open again"
        if not closed or self._inputs[3] >= 0.5:
            return ""
        gyro = sd[self._s_gyro]
        resting = float((gyro * gyro).sum()) < mapping.REST_RATE**2
        if resting and self._tilt > self.opening_tilt:
            deg = math.degrees
            slope = mapping.slope_at_rest(self._tilt, com_depth, self.params.shell_radius)
            return (
                f"stays closed: it rests {deg(self._tilt):.0f} deg tilted, as on a slope of "
                f"about {deg(slope):.1f} deg; it opens on slopes up to "
                f"{deg(mapping.MAX_OPENING_SLOPE):.1f} deg (resting tilt "
                f"{deg(self.opening_tilt):.1f} deg)"
            )
        if self._rest_s >= mapping.REST_HOLD_S:
            return ""
        return "waits to come to rest before opening"

    def sensors(self, s_ir: slice) -> dict[str, Any]:
        """:attr:`robot.Simulation.sensors`; ``s_ir``: the IR sensors' readings."""
        sd = self.data.sensordata
        ir = sd[s_ir].copy()
        return {
            "ir_distance": ir,
            "proximity": mapping.proximity(ir, self.params),
            "accelerometer": sd[self._s_acc].copy(),
            "gyro": sd[self._s_gyro].copy(),
            "tilt": self._tilt,
            "leg_angles": sd[self._s_pot].copy(),
            "lid_angle": float(sd[self._i_lid]),
            "wheel_speeds": sd[self._s_wheel].copy(),
        }

    @property
    def ir_seen(self) -> tuple[float, float] | None:
        """The IR readings (m, -1 = nothing seen) the controller saw last; None before the
        first period."""
        return self._ir_seen

    def ir_reading(self, k: int) -> float:
        """IR sensor ``k``'s (0 left, 1 right) reading the controller saw last (m, -1 = nothing
        seen); before the first period, the noise-free one."""
        seen = self._ir_seen
        return float(self.data.sensordata[self._i_ir + k] if seen is None else seen[k])

    @property
    def leg_targets(self) -> np.ndarray:
        """The leg joints' targets (rad; rear, left, right) the last period commanded."""
        return self._leg_tgt.copy()

    @property
    def tilt(self) -> float:
        """The sensed tilt (rad), from the filtered accelerometer."""
        return self._tilt

    @property
    def rest_s(self) -> float:
        """How long (s) the robot has been sensed at rest."""
        return self._rest_s

    @property
    def noise_index(self) -> int:
        """The index of the next period's noise draw."""
        return self._noise_index

    # ------------------------------------------------------------------- loop
    def _noise(self) -> tuple[float, float]:
        block, i = divmod(self._noise_index, NOISE_BLOCK)
        if block != self._noise_block:
            rng = np.random.default_rng((self.sim.seed, block))
            self._noise_buf = rng.normal(0.0, IR_NOISE, (NOISE_BLOCK, 2)).tolist()
            self._noise_block = block
        self._noise_index += 1
        n = self._noise_buf[i]
        return n[0], n[1]

    def step(self) -> np.ndarray:
        """One control period (:func:`robot.period.step`: compiled where it applies). Returns
        the motor neuron outputs M1..M7 used in it.

        Raises:
            SimulationDiverged: the physics state became non-finite or MuJoCo warned.
        """
        motors = period.step(self, self.recorder.state_spec)
        if motors is None:
            raise SimulationDiverged(
                f"simulation diverged at t = {self.data.time:.3f} s ({self._warnings} MuJoCo "
                "warnings)"
            )
        return motors
