"""The MuJoCo plant: our MJCF car, sign conventions, statics, drive, cornering, friction patches."""

import math
import time

import mujoco
import numpy as np
import pytest

from forceinv import params
from forceinv.control import make
from forceinv.control.base import Command, Observation
from forceinv.params import GRAVITY
from forceinv.paths import circle
from forceinv.plants import ModelPlant
from forceinv.plants.mujoco import (
    CORNERS,
    MujocoPlant,
    ackermann_angles,
    bicycle_from_ackermann,
    build_mjcf,
    car_geometry,
    composite_inertia,
)
from forceinv.sim.rollout import rollout

SEDAN = params.load_preset("thesis_sedan")
F1TENTH = params.load_preset("f1tenth")
PRESETS = {"thesis_sedan": SEDAN, "f1tenth": F1TENTH}
TIRES = ("contact", "calibrated")


def _compiled(preset, **kwargs):
    model = mujoco.MjModel.from_xml_string(build_mjcf(preset, **kwargs))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _hold_speed(plant, speed, steer, steps):
    """Constant steer with a speed loop (drive force = drag + 2 (v_ref - v) m)."""
    p = plant.params
    observation = plant.observe()
    for _ in range(steps):
        force = (p.mass * 2.0 * (speed - observation.v_x)
                 + 0.5 * p.air_density * p.drag_coefficient * p.frontal_area * observation.v_x ** 2)
        observation = plant.step(Command(steer, force))
    return observation


@pytest.mark.parametrize("name", PRESETS)
def test_mjcf_loads_with_the_preset_mass_and_inertia_about_the_cg(name):
    preset = PRESETS[name]
    model, data = _compiled(preset, patches=[("ice", 5.0, 0.0, 4.0, 3.0, 0.1)])
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    assert model.body_subtreemass[chassis] == pytest.approx(preset.mass, rel=1e-9)
    mass, com, inertia = composite_inertia(model, data)
    assert mass == pytest.approx(preset.mass, rel=1e-9)
    np.testing.assert_allclose(com, [0.0, 0.0, preset.cg_height], atol=1e-9 * preset.wheelbase)
    assert inertia[0, 0] == pytest.approx(preset.roll_inertia, rel=1e-6)
    assert inertia[2, 2] == pytest.approx(preset.yaw_inertia, rel=1e-6)
    assert inertia[1, 1] == pytest.approx(car_geometry(preset).pitch_inertia, rel=1e-6)
    assert np.max(np.abs(inertia - np.diag(np.diag(inertia)))) < 1e-9 * preset.yaw_inertia
    assert model.opt.timestep == 0.004
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    pair = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, "contact_fl")
    assert model.pair_dim[pair] == 6 and model.pair_friction[pair, 0] == 1.0  # thesis sec. 8.7


def test_every_part_is_found_by_name():
    plant = MujocoPlant(SEDAN, patches=[("oil", 10.0, 0.0, 2.0, 2.0, 0.3)])
    m, obj = plant.model, mujoco.mjtObj
    names = [(obj.mjOBJ_BODY, "chassis"), (obj.mjOBJ_SITE, "cg"), (obj.mjOBJ_JOINT, "chassis_free"),
             (obj.mjOBJ_GEOM, "ground"), (obj.mjOBJ_GEOM, "patch_oil")]
    for sensor in ("cg_pos", "cg_quat", "cg_vel", "cg_gyro", "cg_accel", "steer_fl_angle",
                   "steer_fr_angle"):
        names.append((obj.mjOBJ_SENSOR, sensor))
    for corner in CORNERS:
        names += [(obj.mjOBJ_BODY, f"wheel_{corner}"), (obj.mjOBJ_JOINT, f"suspension_{corner}"),
                  (obj.mjOBJ_JOINT, f"spin_{corner}"), (obj.mjOBJ_GEOM, f"tire_{corner}"),
                  (obj.mjOBJ_PAIR, f"contact_{corner}"), (obj.mjOBJ_ACTUATOR, f"drive_{corner}")]
    for corner in ("fl", "fr"):
        names += [
            (obj.mjOBJ_JOINT, f"steer_{corner}"),
            (obj.mjOBJ_ACTUATOR, f"steer_servo_{corner}"),
        ]
    for kind, name in names:
        assert mujoco.mj_name2id(m, kind, name) >= 0, name
    # joint order per corner: suspension slide, steer hinge (front), spin hinge
    wheel = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "wheel_fl")
    first = m.body_jntadr[wheel]
    kinds = [m.jnt_type[first + k] for k in range(m.body_jntnum[wheel])]
    assert kinds == [
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_HINGE,
        mujoco.mjtJoint.mjJNT_HINGE,
    ]
    assert mujoco.mj_id2name(m, obj.mjOBJ_JOINT, first + 1) == "steer_fl"


def test_ackermann_geometry_is_exact_and_invertible():
    L, W = SEDAN.wheelbase, SEDAN.track_width
    for steer in (-0.4, -0.1, 0.05, 0.3):
        left, right = ackermann_angles(steer, L, W)
        inner, outer = (left, right) if steer > 0 else (right, left)
        assert abs(inner) > abs(steer) > abs(outer)
        assert 1 / math.tan(abs(outer)) - 1 / math.tan(abs(inner)) == pytest.approx(W / L)
        assert bicycle_from_ackermann(left, right, L, W) == pytest.approx(steer, abs=1e-12)
    assert ackermann_angles(0.0, L, W) == (0.0, 0.0)


@pytest.mark.parametrize("tire", TIRES)
@pytest.mark.parametrize("name", PRESETS)
def test_sign_smoke_test_positive_steer_turns_left(name, tire):
    plant = MujocoPlant(PRESETS[name], tire=tire)
    speed = 10.0 if name == "thesis_sedan" else 3.0
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=speed, steer=0.1))
    before = plant.observe()
    after = plant.step(Command(steer=0.1, drive_force=0.0))
    lateral_accel = (after.v_y - before.v_y) / plant.dt + before.yaw_rate * before.v_x
    assert lateral_accel > 0 and after.v_y > 0 and after.yaw_rate > 0


def test_reset_reproduces_the_initial_observation():
    plant = MujocoPlant(SEDAN)
    initial = Observation(
        1.5, x=3.0, y=-2.0, yaw=2.5, v_x=7.0, v_y=0.3, yaw_rate=-0.2, steer=-0.1, roll=0.01
    )
    seen = plant.reset(initial)
    for field in ("time", "x", "y", "yaw", "v_x", "v_y", "yaw_rate", "steer", "roll"):
        assert getattr(seen, field) == pytest.approx(getattr(initial, field), abs=1e-9), field
    loads = plant.wheel_loads()
    assert np.all(loads > 0)


@pytest.mark.parametrize("name", PRESETS)
def test_car_settles_level_at_ride_height_and_stays_put(name):
    preset = PRESETS[name]
    plant = MujocoPlant(preset, tire="calibrated")
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=0.0))
    for _ in range(250):  # 1 s
        observation = plant.step(Command(0.0, 0.0))
    scale = preset.wheelbase
    assert math.hypot(observation.x, observation.y) < 1e-6 * scale
    assert abs(observation.v_x) < 1e-6 and abs(observation.yaw) < 1e-9
    assert abs(observation.roll) < 1e-6 and abs(plant.pitch) < 1e-6
    assert plant.data.sensordata[2] == pytest.approx(preset.cg_height, abs=1e-6 * scale)
    loads = plant.wheel_loads()
    assert loads.sum() == pytest.approx(preset.mass * GRAVITY, rel=1e-6)
    np.testing.assert_allclose(loads, plant.static_loads, rtol=1e-4)


def test_straight_line_drive_force_accelerates_at_f_over_m():
    plant = MujocoPlant(SEDAN)
    start = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=2.0))
    force = 2.0 * SEDAN.mass
    for _ in range(250):  # 1 s
        observation = plant.step(Command(0.0, force))
    accel = observation.v_x - start.v_x
    g = plant.geometry
    # the wheels' spin inertia adds sum(I / R^2) of apparent mass; drag is a few N here
    apparent_mass = SEDAN.mass + 4 * g.wheel_spin_inertia / g.wheel_radius**2
    assert accel == pytest.approx(force / apparent_mass, rel=0.02)
    assert accel == pytest.approx(force / SEDAN.mass, rel=0.08)
    assert abs(observation.y) < 1e-6 and abs(observation.yaw) < 1e-9
    braking = plant.step(Command(0.0, -10 * SEDAN.mass))  # clipped to accel_min
    assert plant.saturate(Command(0.0, -10 * SEDAN.mass))[1] == SEDAN.mass * SEDAN.accel_min
    assert braking.v_x < observation.v_x


@pytest.mark.parametrize("tire", TIRES)
def test_steady_circle_yaw_rate_matches_the_linear_bicycle(tire):
    steer = math.radians(3.0)
    plant = MujocoPlant(SEDAN, tire=tire)
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=8.0))
    observation = _hold_speed(plant, 8.0, steer, 1500)  # 6 s
    linear = (
        observation.v_x * steer / (SEDAN.wheelbase + SEDAN.understeer_gradient * observation.v_x**2)
    )
    ratio = observation.yaw_rate / linear
    print(f"\nsteady circle, {tire} tires: yaw rate / linear bicycle = {ratio:.4f}")
    assert ratio == pytest.approx(1.0, abs=0.25)
    assert ratio == pytest.approx(1.0, abs=0.05 if tire == "contact" else 0.01)
    forces, slips = plant.tire_forces(), plant.slip_angles()
    front = (forces[0, 1] + forces[1, 1]) / slips[:2].mean()
    rear = (forces[2, 1] + forces[3, 1]) / slips[2:].mean()
    lateral = forces[:, 1].sum()
    assert lateral == pytest.approx(SEDAN.mass * observation.v_x * observation.yaw_rate, rel=0.02)
    if tire == "calibrated":  # the preset's axle cornering stiffness, from MuJoCo's contact
        assert front == pytest.approx(SEDAN.tire.cornering_stiffness_front, rel=0.03)
        assert rear == pytest.approx(SEDAN.tire.cornering_stiffness_rear, rel=0.03)
    else:  # MuJoCo's own contact: nearly kinematic tires
        assert front > 4 * SEDAN.tire.cornering_stiffness_front
        assert rear > 4 * SEDAN.tire.cornering_stiffness_rear


@pytest.mark.parametrize("tire", TIRES)
def test_low_friction_patch_caps_the_lateral_acceleration(tire):
    steer = math.radians(10.0)  # asks for ~4.5 m/s^2 at 8 m/s
    results = {}
    for label, patches in (("dry", None), ("ice", [("ice", 0.0, 0.0, 500.0, 500.0, 0.3)])):
        plant = MujocoPlant(SEDAN, tire=tire, patches=patches)
        plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=8.0))
        observation = _hold_speed(plant, 8.0, steer, 500)
        lateral = []
        for _ in range(125):
            observation = _hold_speed(plant, 8.0, steer, 1)
            lateral.append(observation.v_x * observation.yaw_rate)
        results[label] = float(np.mean(lateral))
        if label == "ice":
            np.testing.assert_array_equal(plant.wheel_friction(), 0.3)
    assert results["dry"] > 4.0
    assert results["ice"] < 0.3 * GRAVITY * 1.05
    assert results["ice"] > 0.3 * GRAVITY * 0.8


def test_patch_friction_switches_per_wheel_by_position():
    plant = MujocoPlant(SEDAN, patches=[("oil", 12.0, 0.0, 4.0, 10.0, 0.2)])
    plant.reset(Observation(0.0, x=0.0, y=0.0, yaw=0.0, v_x=10.0))
    np.testing.assert_array_equal(plant.wheel_friction(), 1.0)
    seen_front_only = False
    for _ in range(500):  # 2 s, 20 m
        observation = plant.step(Command(0.0, 0.0))
        friction = plant.wheel_friction()
        if friction[0] == 0.2 and friction[2] == 1.0:
            seen_front_only = True
    assert seen_front_only
    assert observation.x > 16.0 and np.all(plant.wheel_friction() == 1.0)


def test_rollout_drives_the_mujoco_plant_like_the_model_plant():
    path = circle(15.0, speed=7.0)
    plant = MujocoPlant(SEDAN)
    trajectory = rollout(plant, make("stanley"), path, SEDAN, max_time=4.0)
    assert not trajectory.diverged
    cte = trajectory.columns["cte"]
    assert len(cte) == 1000 and np.all(np.isfinite(cte))
    assert np.sqrt(np.mean(cte[250:] ** 2)) < 0.5
    model = rollout(ModelPlant(SEDAN), make("stanley"), path, SEDAN, max_time=4.0)
    assert trajectory.columns["v_x"][-1] == pytest.approx(model.columns["v_x"][-1], rel=0.1)


def test_inputs_are_validated():
    with pytest.raises(ValueError, match="tire"):
        MujocoPlant(SEDAN, tire="pacejka")
    with pytest.raises(ValueError, match="patch"):
        MujocoPlant(SEDAN, patches=[("ice", 0.0, 0.0, -1.0, 1.0, 0.2)])
    with pytest.raises(ValueError, match="mu"):
        build_mjcf(SEDAN, mu=0.0)
    plant = MujocoPlant(SEDAN, substeps=2)
    with pytest.raises(RuntimeError, match="reset"):
        plant.step(Command(0.0, 0.0))
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=5.0))
    with pytest.raises(ValueError, match="multiple"):
        plant.step(Command(0.0, 0.0), dt=0.003)
    assert plant.step(Command(0.0, 0.0), dt=0.008).time == pytest.approx(0.008)
    with pytest.raises(ValueError, match="non-finite"):
        plant.step(Command(float("nan"), 0.0))
    assert plant.saturate(Command(1.0, 1e9)) == (SEDAN.steer_max, SEDAN.mass * SEDAN.accel_max)


@pytest.mark.parametrize("tire", TIRES)
def test_step_wall_time_is_reported(tire):
    plant = MujocoPlant(SEDAN, tire=tire)
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=8.0))
    start = time.perf_counter()
    for _ in range(500):
        plant.step(Command(0.05, 200.0))
    per_step = (time.perf_counter() - start) / 500
    print(f"\nMujocoPlant.step ({tire} tires, thesis_sedan): {1e3 * per_step:.3f} ms")
    assert per_step > 0  # reported, never asserted against a budget
