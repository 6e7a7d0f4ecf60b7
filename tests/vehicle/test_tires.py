import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.vehicle import tires

STIFFNESS, LOAD, MU = 80000.0, 7357.5, 0.9
slips = st.floats(-1.5, 1.5, allow_nan=False)
loads = st.floats(100.0, 20000.0)


def _all_laws(slip, load):
    yield "linear", tires.linear_lateral(slip, load, STIFFNESS, MU)
    yield "fiala", tires.fiala_lateral(slip, load, STIFFNESS, MU)
    yield "pacejka", tires.pacejka_lateral(slip, load, STIFFNESS, MU, LOAD, 1.9, 0.97, 0.3)
    yield "dugoff", tires.dugoff_lateral(slip, load, STIFFNESS, MU)


def test_fiala_is_continuous_at_the_slip_threshold():
    threshold = math.atan(3.0 * MU * LOAD / STIFFNESS)
    below = tires.fiala_lateral(threshold * (1 - 1e-9), LOAD, STIFFNESS, MU)[0]
    above = tires.fiala_lateral(threshold * (1 + 1e-9), LOAD, STIFFNESS, MU)[0]
    assert below == pytest.approx(MU * LOAD, rel=1e-6)
    assert above == pytest.approx(MU * LOAD, rel=1e-12)


@given(slips, loads)
def test_saturating_laws_never_exceed_mu_fz(slip, load):
    for name, (force, _, _) in _all_laws(slip, load):
        if name != "linear":
            assert abs(force) <= MU * load * (1 + 1e-12), name


@given(slips, loads)
def test_force_has_the_sign_of_the_slip(slip, load):
    threshold = math.atan(3.0 * MU * load / STIFFNESS)
    for name, (force, _, _) in _all_laws(slip, load):
        if name == "pacejka" and abs(slip) > threshold * 3:
            # Magic Formula with C > 1 falls off past its peak but keeps its sign for
            # moderate slips
            continue
        assert force * slip >= 0.0, name


def test_linear_range_slopes_equal_cornering_stiffness():
    for name, (force, slope, _) in _all_laws(1e-6, LOAD):
        assert slope == pytest.approx(STIFFNESS, rel=1e-5), name
        assert force == pytest.approx(STIFFNESS * 1e-6, rel=1e-5), name


def test_pacejka_stiffness_depends_on_load_with_exponent_p():
    # B C D = C_alpha (F_z / F_z,nom)^(1 - p), eq. (34)
    slope = tires.pacejka_lateral(1e-7, 2 * LOAD, STIFFNESS, MU, LOAD, 1.9, 0.97, 0.3)[1]
    assert slope == pytest.approx(STIFFNESS * 2**0.7, rel=1e-6)


def test_dugoff_is_continuous_at_lambda_one():
    tau = MU * LOAD / (2 * STIFFNESS)
    slip = math.atan(tau)
    below = tires.dugoff_lateral(slip * (1 - 1e-10), LOAD, STIFFNESS, MU)[0]
    above = tires.dugoff_lateral(slip * (1 + 1e-10), LOAD, STIFFNESS, MU)[0]
    assert below == pytest.approx(above, rel=1e-8)
    assert below == pytest.approx(0.5 * MU * LOAD, rel=1e-8)


@given(st.floats(-0.6, 0.6), st.floats(2000.0, 12000.0))
def test_partials_match_central_differences(slip, load):
    h_slip, h_load = 1e-7, 1e-3
    for name, (_force, dslip, dload) in _all_laws(slip, load):
        plus = dict(_all_laws(slip + h_slip, load))[name][0]
        minus = dict(_all_laws(slip - h_slip, load))[name][0]
        if (
            abs(abs(math.tan(slip)) - 3 * MU * load / STIFFNESS) < 1e-4
            or abs(2 * STIFFNESS * abs(math.tan(slip)) - MU * load) < 10
        ):
            continue  # at a branch point the one-sided slopes differ
        assert dslip == pytest.approx((plus - minus) / (2 * h_slip), rel=1e-4, abs=1e-2), name
        plus = dict(_all_laws(slip, load + h_load))[name][0]
        minus = dict(_all_laws(slip, load - h_load))[name][0]
        assert dload == pytest.approx((plus - minus) / (2 * h_load), rel=1e-4, abs=1e-6), name


def test_no_load_no_force():
    for _, (force, dslip, dload) in _all_laws(0.1, 0.0):
        assert (force, dslip, dload) == (0.0, 0.0, 0.0)


@given(st.floats(-3e4, 3e4), slips, loads)
def test_combined_force_stays_in_the_friction_circle(demand, slip, load):
    lateral = tires.fiala_lateral(slip, load, STIFFNESS, MU)[0]
    longitudinal = tires.friction_limited_longitudinal(demand, lateral, load, MU)[0]
    assert math.hypot(longitudinal, lateral) <= MU * load * (1 + 1e-9)
    assert abs(longitudinal) <= abs(demand)
    assert longitudinal * demand >= 0.0


def test_friction_circle_passes_small_demands_through():
    assert tires.friction_limited_longitudinal(100.0, 1000.0, LOAD, MU)[:2] == (100.0, 1.0)
    limited = tires.friction_limited_longitudinal(1e5, 3000.0, LOAD, MU)[0]
    assert limited == pytest.approx(np.sqrt((MU * LOAD) ** 2 - 3000.0**2))
