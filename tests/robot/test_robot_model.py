"""The robot model, its static files, the motor/sensor mapping and the simulation API."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import neuro
import robot
from robot import mapping, static
from robot.geometry import interpenetrations, max_part_radius
from robot.meshes import shell_meshes
from robot.model import STATIC_DIR, build_spec
from robot.static import generate

P = robot.RobotParams()
WHEELS = robot.WHEEL_MODELS


def test_static_models_are_what_the_generator_makes():
    files = generate()
    assert set(files) >= {
        "meshes/shell_lower.stl",
        "meshes/shell_upper.stl",
        "trisphere_friction.xml",
        "trisphere_rollers.xml",
    }
    stale = [rel for rel, content in files.items() if (STATIC_DIR / rel).read_bytes() != content]
    assert not stale, f"run scripts/make_meshes.py: {stale} differ"


def test_shells_are_watertight_hemispheres_with_leg_slots():
    meshes = shell_meshes(P)
    r_out, r_in = P.shell_radius, P.shell_radius - P.shell_thickness
    full = 2.0 / 3.0 * math.pi * (r_out**3 - r_in**3)
    upper, lower = meshes["shell_upper"], meshes["shell_lower"]
    for mesh in (upper, lower):
        assert mesh.is_watertight and mesh.is_winding_consistent
    assert upper.volume == pytest.approx(full, rel=0.01)
    # Three slots of about slot_width x (most of a meridian) are cut from the lower shell.
    assert 0.5 * full < lower.volume < 0.9 * full
    assert upper.bounds[0][2] == pytest.approx(0.0, abs=1e-9)
    assert upper.bounds[1][2] == pytest.approx(r_out, rel=1e-3)
    assert lower.bounds[1][2] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("wheels", "arena"), static.STATIC_MODELS)
def test_static_xml_of_every_arena_opens_in_stock_mujoco(wheels, arena):
    """Each file stands alone (meshes from static_models/meshes): from its "transformed"
    keyframe the robot is still on its wheels after 0.5 s, the shell clear of the ground below
    it (on the ramp its free rollers roll it down the slope), with no MuJoCo warning; from
    "dormant" the closed sphere rests on the ground."""
    model = mujoco.MjModel.from_xml_path(str(STATIC_DIR / static.file_name(wheels, arena)))
    data = mujoco.MjData(model)
    clear = {"transformed": P.shell_radius + 0.003, "dormant": P.shell_radius - 0.01}
    for key, lowest in clear.items():
        mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
        for _ in range(round(0.5 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        assert np.isfinite(data.qpos).all()
        assert not any(w.number for w in data.warning), (key, [w.number for w in data.warning])
        x, y, z = (float(v) for v in data.qpos[:3])
        ground = robot.arenas.ground_height(arena, x, y, robot.ArenaConfig())
        assert z - ground > lowest, (key, z, ground)


def test_every_arena_has_a_static_file_but_the_friction_wheels_on_the_ramp():
    assert set(static.STATIC_MODELS) == {
        (w, a) for w in WHEELS for a in robot.ARENAS if (w, a) != ("friction", "ramp")
    }


def test_mass_and_size_are_those_of_the_robot():
    model = build_spec(P, "friction", "flat")[0].compile()
    mass = model.body_subtreemass[model.body("body").id]
    assert 2.0 <= mass <= 3.0
    assert mass == pytest.approx(P.total_mass, rel=1e-6)
    assert 2 * P.shell_radius == pytest.approx(0.3)
    # The stance lifts the sphere off the ground.
    assert P.stance_height > P.shell_radius + 0.005


@pytest.mark.parametrize("mechanics", robot.MECHANICS)
def test_the_closed_sphere_balances_upright_for_both_mechanics(mechanics):
    """The battery places the closed sphere's centre of mass on its vertical axis (measured
    0.01 mm off for both), so the dormant sphere rests upright: it drops from its start height
    and settles within 1 deg (measured 0.3 deg lab, 0.4 deg paper). Without the paper's own
    battery position its sphere rested at a 12 deg tilt."""
    sim = robot.Simulation(arena="flat", start="dormant", mechanics=mechanics)
    mujoco.mj_forward(sim.model, sim.data)
    b = sim.model.body("body").id
    frame = sim.data.xmat[b].reshape(3, 3)
    com = frame.T @ (sim.data.subtree_com[b] - sim.data.xpos[b])
    assert np.hypot(com[0], com[1]) < 1e-4
    assert com[2] < -0.02  # below the centre: the sphere rights itself
    sim.run(3.0)
    assert sim.mode == "dormant"
    assert math.degrees(sim.trace.values("tilt_rad")[-1, 0]) < 1.0


@pytest.mark.parametrize("wheels", WHEELS)
@pytest.mark.parametrize("arena", robot.ARENAS)
def test_every_arena_runs(arena, wheels):
    sim = robot.Simulation(arena=arena, wheels=wheels)
    sim.ir_drives_inputs = True
    sim.run(1.0)
    assert np.isfinite(sim.data.qpos).all()
    assert len(sim.trace) == 25


def test_corner_angle_is_a_parameter():
    for angle in (60.0, 90.0, 120.0):
        sim = robot.Simulation(
            arena="corner", arena_config=robot.ArenaConfig(corner_angle_deg=angle)
        )
        m = sim.model
        yaw = [
            2
            * math.atan2(
                m.geom_quat[m.geom(f"wall_corner_{s}").id][3],
                m.geom_quat[m.geom(f"wall_corner_{s}").id][0],
            )
            for s in ("left", "right")
        ]
        assert math.degrees(yaw[0] - yaw[1]) == pytest.approx(angle, abs=1e-6)


def test_rangefinders_read_a_wall_at_its_distance():
    # In the room (walls at x = +-2 m), facing the +x wall from x = 1.5 m.
    sim = robot.Simulation(arena="room", pose=(1.5, 0.0, 0.0))
    d = sim.sensors["ir_distance"]
    m, data = sim.model, sim.data
    for i, side in enumerate(("left", "right")):
        site = data.site_xpos[m.site(f"ir_{side}").id]
        expect = (2.0 - site[0]) / math.cos(P.ir_yaw)
        assert d[i] == pytest.approx(expect, abs=0.003)
    prox = sim.sensors["proximity"]
    assert np.allclose(prox, np.clip(1 - d / P.ir_range, 0, 1))


def test_rangefinders_see_the_side_they_are_on():
    # Turned 30 deg to the right of the wall normal: the left sensor looks nearer the normal.
    sim = robot.Simulation(arena="room", pose=(1.6, 0.0, math.radians(-30.0)))
    left, right = sim.sensors["ir_distance"]
    assert 0 < left < right


def test_wheel_mapping_zero_is_free_rolling():
    drive, damp = mapping.wheel_controls(np.zeros(3), P)
    assert np.all(drive == 0) and np.all(damp == 0)
    drive, damp = mapping.wheel_controls(np.array([-1.0, -1.0, -1.0]), P)
    # Target speed = drive / damp: full speed, forward sign per wheel.
    assert np.allclose(drive / damp, mapping.WHEEL_SIGN * P.wheel_speed_max)
    drive, damp = mapping.wheel_controls(np.array([0.5, 0.0, 0.01]), P)
    assert damp[1] == 0 and damp[2] == 0 and drive[2] == 0  # dead band


def test_free_rolling_wheel_gets_no_torque_in_the_simulation(settled):
    # Free path: M2 = 0 (rear), M4 = M6 = -0.96.
    m, d = settled.model, settled.data
    rear = [m.actuator(f"wheel_rear_{k}").id for k in ("drive", "damp")]
    front = [m.actuator(f"wheel_left_{k}").id for k in ("drive", "damp")]
    assert np.all(d.actuator_force[rear] == 0.0)
    assert abs(d.actuator_force[front].sum()) > 1e-4


def test_leg_and_lid_targets_span_folded_to_stance_and_closed_to_open():
    assert mapping.leg_target(np.array([0.0]), P)[0] == pytest.approx(P.leg_stance_angle)
    assert mapping.leg_target(np.array([1.0]), P)[0] == pytest.approx(0.0)
    assert mapping.leg_target(np.array([0.995]), P)[0] < mapping.RETRACT_TOLERANCE
    # The CPG's swing (about +-0.9) stays in the linear gait range around the stance.
    swing = mapping.leg_target(np.array([-0.9, 0.9]), P)
    assert swing == pytest.approx(P.leg_stance_angle + np.array([0.9, -0.9]) * mapping.LEG_SWING)
    assert mapping.lid_target(0.964, P) == 0.0
    assert mapping.lid_target(-0.964, P) == pytest.approx(P.lid_open_angle)
    assert mapping.ir_input(mapping.proximity(np.array([-1.0, 0.0, P.ir_range]), P)).tolist() == [
        -1.0,
        1.0,
        -1.0,
    ]


def test_closed_sphere_holds_every_part_inside():
    sim = robot.Simulation(start="dormant")
    sim.run(1.0)
    assert sim.mode == "dormant"
    assert max_part_radius(sim.model, sim.data, P) < P.shell_radius - P.shell_thickness
    assert interpenetrations(sim.model, sim.data, P) == []


def test_same_seed_same_run_and_seed_changes_noise():
    def run(seed):
        sim = robot.Simulation(arena="corner", pose=(0.9, 0.05, math.pi), seed=seed)
        sim.ir_drives_inputs = True
        sim.run(4.0)
        return sim.trace.values(*sim.trace.columns)

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, c, equal_nan=True)


def test_reset_restarts_identically():
    sim = robot.Simulation(arena="corner", pose=(0.9, 0.0, math.pi))
    sim.ir_drives_inputs = True
    sim.run(2.0)
    first = sim.trace.values(*sim.trace.columns)
    sim.reset()
    assert sim.time == 0.0 and len(sim.trace) == 0
    sim.run(2.0)
    assert np.array_equal(first, sim.trace.values(*sim.trace.columns), equal_nan=True)


def test_a_new_controller_starts_a_new_trace_and_set_pose_moves_the_robot(sim):
    sim.run(0.2)
    sim.controller = neuro.Braitenberg()
    assert len(sim.trace) == 0 and sim.trace.neurons == tuple(f"M{i}" for i in range(1, 8))
    sim.run(0.2)
    assert len(sim.trace) == 5
    sim.set_pose(1.0, -0.5, 1.0)
    x, y, yaw = sim.pose
    assert (x, y, yaw) == pytest.approx((1.0, -0.5, 1.0))


def test_non_finite_state_raises(sim):
    sim.data.qvel[0] = np.nan
    with pytest.raises(robot.SimulationDiverged):
        sim.step()


def test_an_unknown_arena_wheel_model_or_start_is_refused():
    with pytest.raises(ValueError):
        robot.Simulation(arena="moon")
    with pytest.raises(ValueError):
        robot.Simulation(wheels="tracks")
    with pytest.raises(ValueError):
        robot.Simulation(start="flying")
