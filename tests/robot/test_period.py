"""The compiled control period (:mod:`robot.kernels`) against its Python reference
(``robot.period.reference_step``): every trace value and every bit of the recorded state
equal, over runs that reach each part of the period (walls, IR damage, a dead motor, learning
switched on and off, the sphere opening, tipping over and righting itself, the ramp's ground
planes, clamped and signed-zero inputs), and the errors the same."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

import neuro
from neuro import damage_detector as dd
from robot import kernels as kn
from robot import mapping, period
from robot.closed_loop import ClosedLoop
from robot.simulation import Simulation, SimulationDiverged

pytestmark = pytest.mark.skipif(not kn.compiled(), reason="numba is not installed")

Hook = Callable[[Simulation, int], None]


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.where(np.isnan(a), np.nan, np.asarray(a, dtype=float))  # every NaN as one
    return np.ascontiguousarray(a).view(np.int64)


def _run(reference: bool, make: Callable[[], Simulation], periods: int, hook: Hook | None,
         monkeypatch: pytest.MonkeyPatch) -> tuple[Simulation, int]:  # fmt: skip
    """The run, and how many of its periods the compiled kernels took."""
    compiled = 0
    applies = period._compiled_applies

    def counted(sim: ClosedLoop) -> bool:
        nonlocal compiled
        ok = not reference and applies(sim)
        compiled += ok
        return ok

    with monkeypatch.context() as mp:
        mp.setattr(period, "_compiled_applies", counted)
        sim = make()
        for k in range(periods):
            if hook is not None:
                hook(sim, k)
            sim.step()
    return sim, compiled


def _assert_same(a: Simulation, b: Simulation) -> None:
    n = len(a.trace)
    assert n == len(b.trace) > 0
    assert np.array_equal(_bits(a.trace._data[:n]), _bits(b.trace._data[:n]))
    assert np.array_equal(_bits(a.trace._state[:n]), _bits(b.trace._state[:n]))
    assert np.array_equal(
        _bits(a.closed_loop._ps[: kn.CARRIED]), _bits(b.closed_loop._ps[: kn.CARRIED])
    )
    assert np.array_equal(_bits(a.body.detector.values), _bits(b.body.detector.values))
    assert np.array_equal(a.body.learner.filters, b.body.learner.filters)
    assert np.array_equal(a.motors, b.motors) and np.array_equal(a.data.ctrl, b.data.ctrl)
    assert (a.wall_contacts, a.walls_touching) == (b.wall_contacts, b.walls_touching)


def _damaged(sim: Simulation, k: int) -> None:
    if k == 40:
        sim.damage("M4", "dead")
    if k == 70:
        sim.damage("IR1", "stuck")
    if k == 100:
        sim.damage("IR2", "dead")
        sim.set_learning(True)  # the reference's periods, then the kernels' again
    if k == 160:
        sim.set_learning(False)
        sim.reset_learning()
    if k == 200:
        sim.repair()


def _opens(sim: Simulation, k: int) -> None:
    if k == 60:
        sim.inputs[3] = 0.0  # I4: open the dormant sphere


def _tips(sim: Simulation, k: int) -> None:
    if k == 30:
        sim.data.qvel[3] = 30.0  # a blow about x: it tips, closes, rolls upright


def _odd_inputs(sim: Simulation, k: int) -> None:
    values = [(-0.0, -0.0, -0.0, -0.0, -0.0), (3.0, -7.0, 2.0, -1.0, 1e300),
              (-1.0, -1.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0)]  # fmt: skip
    sim.inputs = values[(k // 20) % len(values)]


RUNS: dict[str, tuple[Callable[[], Simulation], int, Hook | None]] = {
    "flat friction": (lambda: Simulation(arena="flat"), 150, None),
    "flat rollers": (lambda: Simulation(arena="flat", wheels="rollers"), 80, None),
    "corner, walls": (lambda: Simulation(arena="corner", ir_drives_inputs=False), 300, None),
    "obstacles, walls": (lambda: Simulation(arena="obstacles", seed=5), 300, None),
    "damage and learning": (lambda: Simulation(arena="corner", seed=1), 260, _damaged),
    "dormant opens": (lambda: Simulation(start="dormant"), 220, _opens),
    "tips and rights": (lambda: Simulation(), 260, _tips),
    "ramp ground planes": (lambda: Simulation(arena="ramp"), 120, None),
    "clamped and signed zero inputs": (lambda: Simulation(), 160, _odd_inputs),
    "unrecorded": (lambda: Simulation(arena="corner", record=False), 100, None),
}


@pytest.mark.parametrize("name", list(RUNS))
def test_the_compiled_period_records_the_references_bits(name, monkeypatch):
    make, periods, hook = RUNS[name]
    ref, none = _run(True, make, periods, hook, monkeypatch)
    fast, compiled = _run(False, make, periods, hook, monkeypatch)
    assert none == 0 and compiled >= periods // 2  # the learning periods take the reference
    # The types robot.kernels compiled ahead (its _signatures) are all the run used.
    assert [len(k.signatures) for k in (kn._kernels.before, kn._kernels.after)] == [1, 1]
    if name == "unrecorded":
        assert len(ref.trace) == len(fast.trace) == 0
        assert np.array_equal(ref.data.qpos, fast.data.qpos)
        carried = slice(0, kn.CARRIED)
        assert np.array_equal(
            _bits(ref.closed_loop._ps[carried]), _bits(fast.closed_loop._ps[carried])
        )
        return
    _assert_same(ref, fast)
    mode = ref.trace._data[: len(ref.trace), ref.trace.index["mode"]]
    if name == "tips and rights":  # the run reaches what it is there for
        assert {0.0, 2.0, 4.0} <= set(mode.tolist())
    if name == "dormant opens":
        assert {0.0, 1.0, 2.0} <= set(mode.tolist())
    if name in ("corner, walls", "obstacles, walls"):
        assert ref.wall_contacts > 0
    if name == "damage and learning":
        assert compiled < periods


def test_a_restored_run_continues_bit_for_bit_with_the_kernels(monkeypatch):
    sim, _ = _run(False, lambda: Simulation(arena="corner", seed=2), 200, _damaged, monkeypatch)
    original = sim.trace.copy(0, len(sim.trace))
    again = Simulation.from_trace(original)
    again.restore(original, 119)
    for k in range(120, 200):
        _damaged(again, k)  # what the user did then, the trace's inputs aside
        again.step()
    n = len(original)
    assert len(again.trace) == n
    assert np.array_equal(_bits(again.trace._data[:n]), _bits(original._data[:n]))
    assert np.array_equal(_bits(again.trace._state[:n]), _bits(original._state[:n]))


def test_a_bad_input_raises_as_in_the_reference_and_changes_the_same(monkeypatch):
    def nan_input(sim: Simulation, k: int) -> None:
        if k == 10:
            sim.inputs[3] = math.nan

    runs = []
    for reference in (True, False):
        with pytest.raises(ValueError, match="I4") as err:
            _run(reference, lambda: Simulation(), 12, nan_input, monkeypatch)
        runs.append(str(err.value))
    assert runs[0] == runs[1]
    sims = []
    for reference in (True, False):
        sim = Simulation()
        with monkeypatch.context() as mp:
            mp.setattr(period, "_compiled_applies", (lambda s: False) if reference else
                       period._compiled_applies)  # fmt: skip
            for _ in range(5):
                sim.step()
            sim.inputs[3] = math.nan
            with pytest.raises(ValueError):
                sim.step()
            sim.inputs[3] = 0.0
            sim.step()
        sims.append(sim)
    _assert_same(*sims)


def test_divergence_raises_the_same_and_leaves_no_row(monkeypatch):
    messages = []
    for reference in (True, False):
        sim = Simulation()
        with monkeypatch.context() as mp:
            mp.setattr(period, "_compiled_applies", (lambda s: False) if reference else
                       period._compiled_applies)  # fmt: skip
            sim.step()
            sim.data.qvel[:] = 1e200  # the integrator overflows
            with pytest.raises(SimulationDiverged) as err:
                sim.step()
        loop = sim.closed_loop
        messages.append((str(err.value), len(sim.trace), loop._warnings, loop.noise_index))
    assert messages[0] == messages[1] and messages[0][1] == 1


def test_the_detector_kernel_gives_the_references_bits():
    rng = np.random.default_rng(5)
    ref, fast = dd.DamageDetector(25.0), dd.DamageDetector(25.0)
    c = np.zeros(kn.CONSTANTS)
    c[kn.C_LEAK : kn.C_LEAK + dd.N] = ref._leak
    c[kn.C_CAP : kn.C_CAP + dd.N] = dd.CAP
    c[kn.C_THETA : kn.C_THETA + dd.N] = dd.THETA
    c[kn.C_TO_PARTS : kn.C_TO_PARTS + dd.N] = dd._TO_PARTS
    c[kn.C_GAIN], c[kn.C_SERVO] = dd.GAIN, dd.SERVO_FOLLOW
    ir = [0.2, 0.2]
    above = 0
    for k in range(3000):
        quiet = k % 700 < 350  # a healthy robot's stretches, then a damaged one's
        eff = np.full(7, 0.3) + rng.normal(0, 0.001 if quiet else 1.0, 7)
        fb = eff + rng.normal(0, 0.001 if quiet else 1.0, 7)
        if rng.random() < 0.7:  # a stuck sensor repeats its reading; -1: nothing seen
            ir = [float(rng.choice([-1.0, rng.uniform(0, 0.3)])) for _ in range(2)]
        ref.step(eff.tolist(), fb.tolist(), ir[0], ir[1])
        kn._detector_step(fast.values, c, eff, fb, ir[0], ir[1])
        assert np.array_equal(_bits(ref.values), _bits(fast.values)), k
        above += bool(ref.output.any())
    assert 300 < above < 2700  # outputs both 0 and not


def test_the_mapping_kernel_gives_the_references_commands_in_every_branch():
    sim = Simulation()
    sim.step()
    plan = sim.closed_loop._period_plan
    p, ii, c = sim.params, plan.ii, plan.c
    rng = np.random.default_rng(9)
    branches = set()
    for _ in range(4000):
        ps = np.zeros(kn.STATE)
        sd, ctrl = np.array(sim.data.sensordata), np.zeros(sim.model.nu)
        motors = rng.uniform(-1, 1, 7)
        motors[rng.random(7) < 0.2] = rng.choice([0.0, 0.01, 0.95, 0.99, -0.99])
        pots = rng.choice([rng.uniform(-0.1, 2.0), p.leg_stance_angle], 3)
        sd[ii[kn.I_POT] : ii[kn.I_POT] + 3] = pots + rng.normal(0, 0.03, 3)
        sd[ii[kn.I_LID]] = rng.choice([0.0, p.lid_open_angle, rng.uniform(0, 2)])
        ps[kn.LEG_TARGET : kn.LEG_TARGET + 3] = rng.uniform(-0.1, 2.0, 3)
        ctrl[ii[kn.I_LID_ACT]] = rng.uniform(0, p.lid_open_angle)
        ps[kn.TILT], ps[kn.REST] = rng.uniform(0, 1.2), rng.choice([0.0, 1.0])
        ps[kn.RIGHTING] = float(rng.random() < 0.1)
        legged = bool(rng.random() < 0.5)
        want = mapping._commands_one(
            motors, ps[kn.LEG_TARGET : kn.LEG_TARGET + 3].copy(), ctrl[ii[kn.I_LID_ACT]],
            sd[ii[kn.I_POT] : ii[kn.I_POT] + 3], sd[ii[kn.I_LID]], ps[kn.TILT],
            ps[kn.REST] >= mapping.REST_HOLD_S, legged, p, sim.control_hz, bool(ps[kn.RIGHTING]),
        )  # fmt: skip
        kn._commands(ps, ii, c, sd, ctrl, motors, legged)
        got = ctrl[sim.addresses.a_cmd]
        expected = [*want.leg.tolist(), float(want.lid), *want.drive.tolist(), *want.damp.tolist()]
        assert np.array_equal(_bits(got), _bits(np.array(expected)))
        assert np.array_equal(ps[kn.LEG_TARGET : kn.LEG_TARGET + 3], want.leg)
        branches.add((bool(ps[kn.RIGHTING]), bool(want.drive.any()), bool((want.damp
                      == p.wheel_brake_gain).any())))  # fmt: skip
    assert len(branches) >= 4


def test_other_controllers_take_the_reference():
    sim = Simulation(controller=neuro.Braitenberg())
    assert not period._compiled_applies(sim.closed_loop)
    sim.step()
    assert "_period_plan" not in sim.closed_loop.__dict__
