"""One control period of :class:`robot.Simulation` in two compiled calls, before and after
the physics (:mod:`robot.period` calls them).

In Python, a period's few dozen small float operations, lists and numpy calls on 2- to
10-element arrays cost a quarter of the loop's time on top of ``mj_step``. Here the period is
:func:`before` (IR sensors and their noise, inputs, the network, the motor mapping, the
actuator controls) and :func:`after` (the divergence check, accelerometer filter, rest and
self-righting, the damage detector and the learner's yaw filter, the trace row and its
state), each the operations of the Python reference (``robot.period.reference_step``, with
:mod:`robot.mapping`, :class:`robot.damage.Body`, :class:`neuro.damage_detector.DamageDetector`
and :class:`neuro.learning.Learner`) in their order, on the period's small state kept in one
float array (:data:`STATE`). numba without ``fastmath`` rounds every ``+ - * /`` as Python
does and never fuses a multiplication and an addition; ``acos``, ``atan2`` and ``asin`` are
the C library's, as Python's ``math`` calls them; ``min``/``max`` are written out with
Python's (and numpy's) choice on ties. ``tests/robot/test_period.py`` holds every trace value
and state bit equal to the reference's.

The physical and mapping constants come in :data:`CONSTANTS` at run time (a cached kernel
never keeps an old value); the offsets below are this file's own.
"""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace
from typing import Any

import numpy as np

from neuro import arithmetic
from neuro import damage_detector as dd

# ------------------------------------------------------------ the period's state (floats)
NOISE_INDEX, ACC, TILT, REST, RIGHTING = 0, 1, 4, 5, 6
LEG_TARGET, IR_SEEN, IR_KNOWN = 7, 10, 12
CARRIED = 13
"""What one period hands the next ends here; the rest passes from :func:`before` to
:func:`after` within a period (the proximities, the lid's target, straight wheeling)."""
PROX, CMD_LID, STRAIGHT = 13, 15, 16
STATE = 17

# ----------------------------------------------------------------- constants (floats)
(C_IR_RANGE, C_HZ, C_ALPHA, C_OPENING_TILT, C_STANCE, C_SWING, C_LID_OPEN, C_WHEEL_GAIN,
 C_BRAKE_GAIN, C_SPEED_MAX, C_GAIT_LIMIT, C_RETRACTED, C_LEG_SLEW, C_EXTEND_LEAD,
 C_STANCE_TOL, C_RETRACT_TOL, C_EXPANSION_TILT, C_TIPPED, C_REST_RATE2, C_REST_HOLD,
 C_LID_CLOSED, C_LID_SLEW, C_LID_TOL, C_DEADBAND, C_STRAIGHT_TOL, C_YAW_FILTER,
 C_REFLEX_THRESHOLD, C_REFLEX_GAIN, C_GAIN, C_SERVO) = range(30)  # fmt: skip
C_LIMIT, C_SIGN, C_FRONT = 30, 33, 36  # per wheel (rear, left, right)
C_LOW, C_HIGH = 39, 44  # per input I1..I5
C_LEAK, C_CAP, C_THETA = 49, 49 + dd.N, 49 + 2 * dd.N  # per detector part, in dd.ORDER
C_TO_PARTS = 49 + 3 * dd.N
CONSTANTS = 49 + 4 * dd.N

# ------------------------------------------------------------------- indices (ints)
(I_IR, I_LID_ACT, I_POT, I_LID, I_ACC, I_GYRO, I_WHEEL, I_LID_NEURON, I_COL_AUTO,
 I_COL_IR, I_STATE_K, I_NSENSOR) = range(12)  # fmt: skip
I_CMD = 12  # 10 actuators: legs, lid, drives, damps
I_DRIVE, I_DAMP, I_DOF = 22, 25, 28  # per wheel
I_LEG_NEURON, I_WHEEL_NEURON, I_LEG_ORDER, I_WHEEL_ORDER = 31, 34, 37, 40
I_MODE = 43  # the row's codes of dormant, transforming, wheeled, legged, tipped
INDICES = 48


def _min(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``a`` unless ``b`` is smaller."""
    return b if b < a else a


def _max(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``a`` unless ``b`` is larger."""
    return b if b > a else a


def _tilt_one(x: float, y: float, z: float) -> float:
    """:func:`robot.mapping.tilt_one`."""
    n = math.sqrt(x * x + y * y + z * z)
    cos = _min(1.0, _max(-1.0, z / n)) if n > 0.0 else 1.0
    return math.acos(cos)


def _lid_units(angle: float, open_angle: float, closed_m: float) -> float:
    """``robot.damage._lid_units``."""
    return closed_m - 2.0 * closed_m * angle / open_angle


def _transformed(l0: float, l1: float, l2: float, lid: float, c: np.ndarray) -> bool:
    """``robot.mapping._transformed_one``."""
    stance = c[C_STANCE]
    band = c[C_SWING] * c[C_GAIT_LIMIT] + c[C_STANCE_TOL]
    return bool(
        lid > c[C_LID_OPEN] - c[C_LID_TOL]
        and abs(l0 - stance) < c[C_STANCE_TOL]
        and abs(l1 - stance) < band
        and abs(l2 - stance) < band
    )


def _commands(
    ps: np.ndarray, ii: np.ndarray, c: np.ndarray, sd: np.ndarray, ctrl: np.ndarray,
    motors: np.ndarray, legged: bool,
) -> None:  # fmt: skip
    """``robot.mapping._commands_one`` into the actuators' controls and the new leg targets."""
    p0, lid_angle = ii[I_POT], sd[ii[I_LID]]
    lid_prev = ctrl[ii[I_LID_ACT]]
    hz = c[C_HZ]
    step_max = c[C_LEG_SLEW] / hz
    closed = _max(_max(sd[p0], sd[p0 + 1]), sd[p0 + 2]) < c[C_RETRACT_TOL]
    legs = np.empty(3)
    drive = np.zeros(3)
    damp = np.zeros(3)
    if ps[RIGHTING] != 0.0:
        for k in range(3):
            v = ps[LEG_TARGET + k]
            legs[k] = _min(v + _max(-v, -step_max), v)
        lid = lid_prev + _max(-lid_prev, -c[C_LID_SLEW] / hz)
        for k in range(3):
            damp[k] = c[C_WHEEL_GAIN]
    else:
        at_rest = ps[REST] >= c[C_REST_HOLD]
        hold = ps[TILT] > c[C_EXPANSION_TILT] or (closed and not at_rest)
        stance, swing, limit = c[C_STANCE], c[C_SWING], c[C_GAIT_LIMIT]
        at_limit = stance - swing * limit
        for k in range(3):
            mk = motors[ii[I_LEG_NEURON + k]]
            if mk <= limit:
                cmd = stance - swing * mk
            else:
                cmd = at_limit * (1.0 - _min((mk - limit) / (c[C_RETRACTED] - limit), 1.0))
            prev = ps[LEG_TARGET + k]
            new = prev + _min(_max(cmd - prev, -step_max), step_max)
            if new > prev:
                new = _min(new, sd[p0 + k] + c[C_EXTEND_LEAD])
                if hold:
                    new = _min(new, prev)
            legs[k] = new
        lid_step = c[C_LID_SLEW] / hz
        closed_m = c[C_LID_CLOSED]
        frac = (closed_m - motors[ii[I_LID_NEURON]]) / (2 * closed_m)
        lid = _min(_max(frac, 0.0), 1.0) * c[C_LID_OPEN]
        lid = lid_prev + _min(_max(lid - lid_prev, -lid_step), lid_step)
        if hold:
            lid = _min(lid, _max(0.0 if closed else lid_angle, 0.0))
        if _transformed(sd[p0], sd[p0 + 1], sd[p0 + 2], lid_angle, c):
            for k in range(3):
                mk = motors[ii[I_WHEEL_NEURON + k]]
                if abs(mk) < c[C_DEADBAND]:
                    mk = 0.0
                gain = c[C_WHEEL_GAIN] * abs(mk)
                drive[k] = -gain * mk * c[C_SIGN + k] * c[C_SPEED_MAX]
                brake = legged and c[C_FRONT + k] != 0.0 and mk == 0.0
                damp[k] = c[C_BRAKE_GAIN] if brake else gain
    for k in range(3):
        ps[LEG_TARGET + k] = legs[k]
        ctrl[ii[I_CMD + k]] = legs[k]
        ctrl[ii[I_CMD + 4 + k]] = drive[k]
        ctrl[ii[I_CMD + 7 + k]] = damp[k]
    ps[CMD_LID] = lid
    ctrl[ii[I_CMD + 3]] = lid


def before(
    ps: np.ndarray, ii: np.ndarray, c: np.ndarray, sd: np.ndarray, ctrl: np.ndarray,
    inputs: np.ndarray, drives: bool, o: np.ndarray, wt: np.ndarray, bias: np.ndarray,
    tanh_mask: np.ndarray, motor_index: np.ndarray, noise_l: float, noise_r: float,
    ir_fix: np.ndarray, motors: np.ndarray,
) -> int:  # fmt: skip
    """The period up to the physics: returns 1, changing nothing, when an input the network
    would take is not finite (the reference then raises), else 0. ``noise_l``, ``noise_r``:
    the period's IR noise (``robot.closed_loop.ClosedLoop._noise``, which counts the noise
    index on); ``ir_fix``: per IR sensor
    its damage (0 none, 1 dead, 2 stuck) and the stuck reading."""
    for k in range(5):
        if (k >= 2 or not drives) and not math.isfinite(inputs[k]):
            return 1
    raw_l, raw_r = sd[ii[I_IR]], sd[ii[I_IR] + 1]
    ir_l = raw_l + noise_l if raw_l >= 0.0 else -1.0
    ir_r = raw_r + noise_r if raw_r >= 0.0 else -1.0
    if ir_fix[0] != 0.0:
        ir_l = -1.0 if ir_fix[0] == 1.0 else ir_fix[1]
    if ir_fix[2] != 0.0:
        ir_r = -1.0 if ir_fix[2] == 1.0 else ir_fix[3]
    ps[IR_SEEN], ps[IR_SEEN + 1], ps[IR_KNOWN] = ir_l, ir_r, 1.0
    rng = c[C_IR_RANGE]
    prox_l = 0.0 if ir_l < 0.0 else _min(1.0, _max(0.0, 1.0 - ir_l / rng))
    prox_r = 0.0 if ir_r < 0.0 else _min(1.0, _max(0.0, 1.0 - ir_r / rng))
    ps[PROX], ps[PROX + 1] = prox_l, prox_r
    if drives:
        inputs[0] = 2.0 * prox_l - 1.0
        inputs[1] = 2.0 * prox_r - 1.0
    # neuro.inputs.check_inputs' clamp (numpy's maximum and minimum take the bound on a tie),
    # then neuro.network.Network.step.
    for k in range(5):
        x, low, high = inputs[k], c[C_LOW + k], c[C_HIGH + k]
        x = x if x > low else low
        o[k] = x if x < high else high
    _layer_one(wt, o, bias, tanh_mask, 5)
    for k in range(7):
        motors[k] = o[motor_index[k]]
    # robot.damage.Body.motors: whether the network commands straight wheeling.
    m3, m1, m5 = motors[3], motors[1], motors[5]
    tol = c[C_STRAIGHT_TOL]
    straight = abs(m3 - m5) < tol and abs(m1) < tol and m3 < -0.5
    ps[STRAIGHT] = 1.0 if straight else 0.0
    _commands(ps, ii, c, sd, ctrl, motors, inputs[2] > 0.5)
    return 0


def _detector_step(v: np.ndarray, c: np.ndarray, eff: np.ndarray, fb: np.ndarray,
                   ir_l: float, ir_r: float) -> None:  # fmt: skip
    """:meth:`neuro.damage_detector.DamageDetector.step` on its :attr:`values`."""
    n = dd.N
    if v[dd.MODEL_KNOWN] == 0.0:
        for k in range(4):
            v[dd.MODEL + k] = fb[3 + k]
        v[dd.MODEL_KNOWN] = 1.0
    for k in range(3):
        v[dd.MISMATCH + k] = _min(abs(fb[k] - eff[k]), c[C_CAP + k])
    servo = c[C_SERVO]
    for k in range(4):
        model = v[dd.MODEL + k]
        y = model + servo * (eff[3 + k] - model)
        v[dd.MODEL + k] = y
        v[dd.MISMATCH + 3 + k] = _min(abs(fb[3 + k] - y), c[C_CAP + 3 + k])
    prev = dd.IR_PREV
    v[dd.MISMATCH + 7] = 1.0 if ir_l >= 0.0 and ir_l == v[prev] else 0.0
    v[dd.MISMATCH + 8] = 1.0 if ir_r >= 0.0 and ir_r == v[prev + 1] else 0.0
    v[prev], v[prev + 1] = ir_l, ir_r
    above = False
    for k in range(n):
        a = c[C_LEAK + k]
        x = a * v[dd.LEVEL + k] + (1.0 - a) * v[dd.MISMATCH + k]
        v[dd.LEVEL + k] = x
        if x > c[C_THETA + k]:
            above = True
    for p in range(n):
        out = 0.0
        if above:
            j = int(c[C_TO_PARTS + p])
            level, theta = v[dd.LEVEL + j], c[C_THETA + j]
            if level > theta:
                t = _tanh_one(c[C_GAIN] * (level - theta))
                out = t if t > 0.0 else 0.0
        v[dd.OUTPUT + p] = out


def after(
    ps: np.ndarray, ii: np.ndarray, c: np.ndarray, sd: np.ndarray, qacc: np.ndarray,
    warn: np.ndarray, warnings: int, qpos: np.ndarray, act_force: np.ndarray,
    qfrc: np.ndarray, body_noise: np.ndarray, body_row: int, det: np.ndarray,
    filters: np.ndarray, baseline: float, time: float, record: bool, row: np.ndarray,
    state: np.ndarray, row_index: np.ndarray, ctrl_order: np.ndarray, o: np.ndarray,
    flags: np.ndarray, walls: np.ndarray, wall_contacts: float, inputs: np.ndarray,
    drives: bool,
) -> int:  # fmt: skip
    """The period after the physics: returns 1, changing nothing, when it diverged (a new
    MuJoCo warning or a non-finite acceleration), else 0. With ``record``, ``row`` and
    ``state`` receive the trace row and its state after MuJoCo's (written by the caller)."""
    total = 0
    for k in range(warn.shape[0]):
        total += warn[k]
    if total != warnings:
        return 1
    for k in range(qacc.shape[0]):
        if not math.isfinite(qacc[k]):
            return 1
    a = ii[I_ACC]
    ax, ay, az = sd[a], sd[a + 1], sd[a + 2]
    alpha = c[C_ALPHA]
    fx, fy, fz = ps[ACC], ps[ACC + 1], ps[ACC + 2]
    fx += alpha * (ax - fx)
    fy += alpha * (ay - fy)
    fz += alpha * (az - fz)
    ps[ACC], ps[ACC + 1], ps[ACC + 2] = fx, fy, fz
    tilt = _tilt_one(fx, fy, fz)
    ps[TILT] = tilt
    g = ii[I_GYRO]
    gx, gy, gz = sd[g], sd[g + 1], sd[g + 2]
    resting = gx * gx + gy * gy + gz * gz < c[C_REST_RATE2]
    if resting and _tilt_one(ax, ay, az) < c[C_OPENING_TILT]:
        ps[REST] += 1.0 / c[C_HZ]
    else:
        ps[REST] = 0.0
    p0, i_lid = ii[I_POT], ii[I_LID]
    l0, l1, l2, lid = sd[p0], sd[p0 + 1], sd[p0 + 2], sd[i_lid]
    closed = _max(_max(l0, l1), l2) < c[C_RETRACT_TOL] and lid < c[C_LID_TOL]
    righting = (ps[RIGHTING] != 0.0 or tilt > c[C_TIPPED]) and not closed
    ps[RIGHTING] = 1.0 if righting else 0.0
    # robot.damage.Body.sense: efference copies and feedback, in dd.ORDER.
    n = body_noise[body_row]
    eff, fb = np.empty(7), np.empty(7)
    for k in range(3):
        limit = c[C_LIMIT + k]
        asked = act_force[ii[I_DRIVE + k]] + act_force[ii[I_DAMP + k]]
        eff[k] = _max(-1.0, _min(1.0, asked / limit))
        fb[k] = (qfrc[ii[I_DOF + k]] + n[7 + k]) / limit
    stance, swing = c[C_STANCE], c[C_SWING]
    for k in range(3):
        eff[3 + k] = (stance - ps[LEG_TARGET + k]) / swing
        fb[3 + k] = (stance - (sd[p0 + k] + n[3 + k])) / swing
    eff[6] = _lid_units(ps[CMD_LID], c[C_LID_OPEN], c[C_LID_CLOSED])
    fb[6] = _lid_units(lid + n[6], c[C_LID_OPEN], c[C_LID_CLOSED])
    ir_l, ir_r = ps[IR_SEEN], ps[IR_SEEN + 1]
    _detector_step(det, c, eff, fb, ir_l, ir_r)
    # neuro.learning.Learner.idle (nothing learned, no eligibility left).
    yf = c[C_YAW_FILTER]
    yaw = yf * filters[0] + (1.0 - yf) * gz
    filters[0] = yaw
    reflex = 0.0
    if ps[STRAIGHT] != 0.0:
        excess = _max(0.0, abs(yaw) - c[C_REFLEX_THRESHOLD])
        reflex = -c[C_REFLEX_GAIN] * math.copysign(excess, yaw) if excess > 0.0 else 0.0
    filters[1] = reflex
    if record:
        legged = inputs[2] > 0.5
        _row(ii, c, sd, qpos, time, row, row_index, ctrl_order, o, flags, det, wall_contacts,
             legged, drives, tilt, righting, ir_l, ir_r, ps[PROX], ps[PROX + 1])  # fmt: skip
        _state(ps, ii, sd, state, walls, det, filters, baseline)
    return 0


def _row(
    ii: np.ndarray, c: np.ndarray, sd: np.ndarray, qpos: np.ndarray, time: float,
    row: np.ndarray, row_index: np.ndarray, ctrl_order: np.ndarray, o: np.ndarray,
    flags: np.ndarray, det: np.ndarray, wall_contacts: float, legged: bool, drives: bool,
    tilt: float, righting: bool, ir_l: float, ir_r: float, prox_l: float, prox_r: float,
) -> None:  # fmt: skip
    """``robot.sim_record.Recorder.record``'s row."""
    p0, w0 = ii[I_POT], ii[I_WHEEL]
    l0, l1, l2, lid = sd[p0], sd[p0 + 1], sd[p0 + 2], sd[ii[I_LID]]
    if _max(_max(l0, l1), l2) < c[C_RETRACT_TOL] and lid < c[C_LID_TOL]:
        mode = 0
    elif tilt > c[C_TIPPED] or righting:
        mode = 4
    elif _transformed(l0, l1, l2, lid, c):
        mode = 3 if legged else 2
    else:
        mode = 1
    x, y, z, qw, qx, qy, qz = qpos[0], qpos[1], qpos[2], qpos[3], qpos[4], qpos[5], qpos[6]
    row[0] = 0.0
    row[1] = time
    row[2] = ii[I_MODE + mode]
    row[3], row[4], row[5] = x, y, z
    row[6] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    row[7] = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    row[8] = math.asin(_max(-1.0, _min(1.0, 2.0 * (qw * qy - qz * qx))))
    for k in range(row_index.shape[0]):
        row[row_index[k]] = o[ctrl_order[k]]
    row[ii[I_COL_AUTO]] = 1.0 if drives else 0.0
    col = ii[I_COL_IR]
    row[col] = ir_l if ir_l >= 0.0 else math.nan
    row[col + 1] = ir_r if ir_r >= 0.0 else math.nan
    row[col + 2], row[col + 3] = prox_l, prox_r
    for k in range(3):
        row[col + 4 + k] = sd[p0 + ii[I_LEG_ORDER + k]]
        row[col + 9 + k] = sd[w0 + ii[I_WHEEL_ORDER + k]]
    row[col + 7], row[col + 8] = lid, tilt
    n = dd.N
    for k in range(n):
        row[col + 12 + k] = flags[k]
        row[col + 12 + n + k] = det[dd.OUTPUT + k]
    for k in range(col + 12 + 2 * n, row.shape[0] - 1):
        row[k] = 0.0  # the learned synapses' weights: none learned
    row[row.shape[0] - 1] = wall_contacts


def _state(
    ps: np.ndarray, ii: np.ndarray, sd: np.ndarray, state: np.ndarray, walls: np.ndarray,
    det: np.ndarray, filters: np.ndarray, baseline: float,
) -> None:  # fmt: skip
    """``robot.sim_state.RunState.write`` after MuJoCo's part: the sensor readings, noise
    index, filters, walls touched, then the detector's and the learner's ``state_list``."""
    k = ii[I_STATE_K]
    for j in range(ii[I_NSENSOR]):
        state[k + j] = sd[j]
    k += ii[I_NSENSOR]
    state[k] = ps[NOISE_INDEX]
    state[k + 1], state[k + 2], state[k + 3] = ps[ACC], ps[ACC + 1], ps[ACC + 2]
    state[k + 4], state[k + 5] = ps[REST], ps[RIGHTING]
    k += 6
    for j in range(walls.shape[0]):
        state[k + j] = walls[j]
    k += walls.shape[0]
    n = dd.N
    for j in range(n):
        state[k + j] = det[dd.LEVEL + j]
    known = det[dd.MODEL_KNOWN] != 0.0
    for j in range(4):
        state[k + n + j] = det[dd.MODEL + j] if known else 0.0
    state[k + n + 4] = 1.0 if known else 0.0
    for j in range(2):
        prev = det[dd.IR_PREV + j]
        seen = prev == prev  # not NaN
        state[k + n + 5 + j] = prev if seen else 0.0
        state[k + n + 7 + j] = 1.0 if seen else 0.0
    for j in range(k + n + 9, k + dd.STATE_SIZE):
        state[j] = 0.0
    k += dd.STATE_SIZE
    for j in range(k, state.shape[0] - 4):
        state[j] = 0.0  # the learner's weights and eligibility traces: all 0
    end = state.shape[0]
    state[end - 4], state[end - 3] = filters[0], filters[1]
    state[end - 2], state[end - 1] = 0.0, baseline  # learning off


# ------------------------------------------------------------------ compiling
def _layer_one(
    w: np.ndarray, o: np.ndarray, bias: np.ndarray, tanh_mask: np.ndarray, n_in: int
) -> None:  # bound to neuro.arithmetic's compiled kernel by _compiled
    arithmetic.layer(w, o, bias, tanh_mask, n_in)


def _tanh_one(x: float) -> float:  # bound to neuro.arithmetic's compiled kernel by _compiled
    return float(arithmetic.tanh(np.array([x]))[0])


_kernels: Any = None  # the compiled kernels (a namespace), False without numba
_lock = threading.Lock()


def compiled() -> Any:
    """The compiled :func:`before` and :func:`after`, built on first use (with numba's cache
    in ``__pycache__``), or False without numba: then :mod:`robot.period` runs its reference."""
    global _kernels
    if _kernels is not None:
        return _kernels
    with _lock:
        if _kernels is None:
            ar = arithmetic._compiled()
            if not ar:  # pragma: no cover - numba is a dependency
                _kernels = False
                return _kernels
            import numba

            jit = numba.njit(cache=True, nogil=True, error_model="numpy")
            g = globals()
            g["_layer_one"], g["_tanh_one"] = ar.layer_one, arithmetic._tanh_one
            for name in ("_min", "_max", "_tilt_one", "_lid_units", "_transformed",
                         "_commands", "_detector_step", "_row", "_state"):  # fmt: skip
                g[name] = jit(g[name])
            kernels = SimpleNamespace(before=jit(before), after=jit(after))
            # Compiled (or loaded from the cache) here, on the types robot.period passes,
            # rather than on the first call: a loop's first period is on time.
            for name, signature in _signatures().items():
                getattr(kernels, name).compile(signature)
            _kernels = kernels
    return _kernels


def _signatures() -> dict[str, tuple[Any, ...]]:
    """The argument types of :func:`before` and :func:`after` as :mod:`robot.period` calls
    them (``tests/robot/test_period.py`` checks that a run adds no other)."""
    from numba import types as t

    f, i, b = t.float64, t.int64, t.boolean
    f1, i1, b1, f2 = t.float64[::1], t.int64[::1], t.boolean[::1], t.float64[:, ::1]
    warnings = t.int32[:]  # MjData.warning.number: a strided view of MuJoCo's struct array
    before_types = (f1, i1, f1, f1, f1, f1, b, f1, f2, f1, b1, i1, f, f, f1, f1)
    after_types = (f1, i1, f1, f1, f1, warnings, i, f1, f1, f1, f2, i, f1, f1, f, f, b, f1,
                   f1, i1, i1, f1, f1, f1, f, f1, b)  # fmt: skip
    return {"before": before_types, "after": after_types}
