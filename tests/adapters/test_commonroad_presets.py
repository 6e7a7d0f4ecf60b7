"""The cr_* presets against CommonRoad's own parameters (commonroad-vehicle-models).

Skips when the package (a test extra) is not installed.  CommonRoad stores DOT
imperial values converted with slightly different factors, hence rel=1e-9.
"""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.vehicle import single_track

vehiclemodels = pytest.importorskip(
    "vehiclemodels", reason="commonroad-vehicle-models is not installed (pip install "
                            "'forceinv[test]')")
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1  # noqa: E402
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2  # noqa: E402
from vehiclemodels.parameters_vehicle3 import parameters_vehicle3  # noqa: E402
from vehiclemodels.parameters_vehicle4 import parameters_vehicle4  # noqa: E402
from vehiclemodels.utils.acceleration_constraints import acceleration_constraints  # noqa: E402
from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st  # noqa: E402

PRESETS = {"cr_ford_escort": parameters_vehicle1, "cr_bmw_320i": parameters_vehicle2,
           "cr_vw_vanagon": parameters_vehicle3}
REL = 1e-9


def _with_commonroad_limits(preset, cr):
    """The preset with CommonRoad's longitudinal limits (the shipped presets leave them off)."""
    lon = cr.longitudinal
    return preset.replace(accel_switch_speed=lon.v_switch, speed_min=lon.v_min,
                          speed_max=lon.v_max, body_width=cr.w, body_length=cr.l)


@pytest.mark.parametrize("name", PRESETS)
def test_single_track_parameters_match_commonroad(name):
    preset, cr = params.load_preset(name), PRESETS[name]()
    approx = lambda value: pytest.approx(value, rel=REL)  # noqa: E731
    assert preset.mass == approx(cr.m)
    assert preset.yaw_inertia == approx(cr.I_z)
    assert (preset.cg_to_front, preset.cg_to_rear) == (approx(cr.a), approx(cr.b))
    assert preset.wheelbase == approx(cr.a + cr.b)
    assert preset.cg_height == approx(cr.h_s)  # the ST model's h is h_s
    assert preset.mu == approx(cr.tire.p_dy1)
    coefficient = -cr.tire.p_ky1 / cr.tire.p_dy1  # C_Sf = C_Sr in CommonRoad's ST model
    assert preset.tire.cornering_stiffness_front / (preset.mu * preset.static_load_front) == (
        approx(coefficient))
    assert preset.tire.cornering_stiffness_rear / (preset.mu * preset.static_load_rear) == (
        approx(coefficient))
    assert preset.steer_max == approx(cr.steering.max) and cr.steering.min == -cr.steering.max
    assert preset.steer_rate_max == approx(cr.steering.v_max)
    assert preset.accel_max == approx(cr.longitudinal.a_max)
    assert preset.accel_min == approx(-cr.longitudinal.a_max)
    assert preset.track_width == approx(0.5 * (cr.T_f + cr.T_r))
    assert preset.roll_inertia == approx(cr.I_Phi_s)
    assert preset.drive_split == cr.T_se
    # the shipped presets keep the thesis' low-speed switch and no CommonRoad drive limit
    # (docs/ecosystem.md): their benchmark results predate these fields
    assert preset.kinematic_switch_speed == 0.5
    assert preset.accel_switch_speed is None


@pytest.mark.parametrize("name", PRESETS)
def test_our_single_track_model_is_commonroads(name):
    cr = PRESETS[name]()
    preset = _with_commonroad_limits(params.load_preset(name), cr)
    rng = np.random.default_rng(7)
    for _ in range(200):
        # above both low-speed switches (CommonRoad 0.1 m/s, ours 0.5 m/s)
        state = [rng.uniform(-50, 50), rng.uniform(-50, 50),
                 rng.uniform(-0.9, 0.9) * cr.steering.max,
                 rng.uniform(1.0, cr.longitudinal.v_max + 5.0), rng.uniform(-math.pi, math.pi),
                 rng.uniform(-0.5, 0.5), rng.uniform(-0.1, 0.1)]
        command = [rng.uniform(-1.0, 1.0), rng.uniform(-15.0, 15.0)]
        ours = single_track.derivatives(state, command, preset)
        theirs = np.array(vehicle_dynamics_st(list(state), list(command), cr))
        np.testing.assert_allclose(ours, theirs, rtol=1e-7, atol=1e-9)


def test_the_drive_limit_is_commonroads_acceleration_constraints():
    cr = parameters_vehicle2()
    preset = _with_commonroad_limits(params.load_preset("cr_bmw_320i"), cr)
    rng = np.random.default_rng(11)
    speeds = np.concatenate([rng.uniform(-20, 60, 300), [cr.longitudinal.v_switch,
                                                         cr.longitudinal.v_min,
                                                         cr.longitudinal.v_max]])
    for speed in speeds:
        for accel in (*rng.uniform(-20, 20, 3), 0.0, 11.5, -11.5):
            state = np.zeros(7)
            state[single_track.V] = speed
            ours = single_track.limited_commands(state, np.array([0.0, accel]),
                                                 single_track.pack(preset))[1]
            assert ours == pytest.approx(acceleration_constraints(speed, accel, cr.longitudinal),
                                         rel=1e-12, abs=1e-12)


def test_vehicle_4_has_no_single_track_parameter_set():
    # the semi-trailer truck: kinematic single track with on-axle trailer only (no mass,
    # inertia, CG height or tire), so there is no cr_ preset for it (docs/ecosystem.md)
    truck = parameters_vehicle4()
    assert truck.m is None and truck.I_z is None and truck.h_s is None
    assert truck.a == truck.b == 1.8 and truck.trailer.l_wb == 8.1
    assert not [name for name in params.preset_names() if "truck" in name or "vehicle4" in name]


@pytest.mark.parametrize("speed", [0.05, 0.2, 0.45])
def test_kinematic_switch_speed_0_1_reproduces_commonroad_at_low_speed(speed):
    # CommonRoad switches to the kinematic model below 0.1 m/s, forceinv's presets at 0.5 m/s;
    # the field makes CommonRoad's switch a parameter (states kinematically consistent)
    cr = parameters_vehicle2()
    preset = _with_commonroad_limits(params.load_preset("cr_bmw_320i"), cr).replace(
        kinematic_switch_speed=0.1)
    rng = np.random.default_rng(5)
    for _ in range(50):
        steer = rng.uniform(-0.5, 0.5)
        slip = math.atan(cr.b * math.tan(steer) / (cr.a + cr.b))
        yaw_rate = speed * math.cos(slip) * math.tan(steer) / (cr.a + cr.b)
        state = [0.0, 0.0, steer, speed, rng.uniform(-3, 3), yaw_rate, slip]
        command = [rng.uniform(-0.4, 0.4), rng.uniform(-5.0, 5.0)]
        ours = single_track.derivatives(state, command, preset)
        theirs = np.array(vehicle_dynamics_st(list(state), list(command), cr))
        if speed >= 0.1:
            np.testing.assert_allclose(ours, theirs, rtol=1e-7, atol=1e-9)
            continue
        # kinematic branch: vehiclemodels 3.0.2 writes d(beta)/dt with (tan^2(delta) b/L)^2
        # where the derivative of beta = atan(b tan(delta) / L) has (b tan(delta) / L)^2;
        # forceinv keeps the exact derivative (and the yaw acceleration that uses it)
        np.testing.assert_allclose(ours[:5], theirs[:5], rtol=1e-7, atol=1e-9)
        rate = command[0] if abs(steer) < cr.steering.max else 0.0
        h = 1e-6
        exact = (math.atan(cr.b * math.tan(steer + h) / (cr.a + cr.b))
                 - math.atan(cr.b * math.tan(steer - h) / (cr.a + cr.b))) / (2 * h) * rate
        assert ours[single_track.SLIP] == pytest.approx(exact, rel=1e-6, abs=1e-12)
