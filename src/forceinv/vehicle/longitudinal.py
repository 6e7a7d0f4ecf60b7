"""The longitudinal layer: service brake and handbrake of the planar models.

The enhanced and dynamic single tracks take two channels more than the drive
force and the steer (:class:`forceinv.interfaces.Command`): ``brake`` b and
``handbrake`` h, both fractions 0..1.  This module holds the parts of their
force law that are not the tire law; :func:`forceinv.vehicle.planar.planar_forces4`
puts them together with it.  The law, per axle (i = f, r):

* **Brake force.**  At the contact the service brake asks for
  ``B_f = b F_bmax beta`` on the front axle and ``B_r = b F_bmax (1 - beta)``
  on the rear (``brake_force_max`` F_bmax, ``brake_bias`` beta: a fixed
  front/rear proportioning, as Rajamani's *Vehicle Dynamics and Control*
  treats brake force distribution); the handbrake adds ``h T_hb / R_w`` on the
  rear (``handbrake_torque`` T_hb on the rear axle, R_w the wheel radius
  :attr:`~forceinv.params.VehicleParams.wheel_radius`).
* **It opposes motion and never reverses a stopped car.**  The axle's
  longitudinal demand is ``X_i = w_i F_in - B_i s(v_i)``, w_i the drive share
  and v_i the axle's rolling speed in the wheel frame, with the smoothed sign
  ``s(v) = v / sqrt(v^2 + v_eps^2)`` (:data:`BRAKE_REGULARISATION_SPEED`
  v_eps): a brake holds a car at v = 0 and does not push it backwards.  The
  regularisation keeps the rate finite for a fixed-step integrator: the
  braked speed relaxes towards 0 with time constant ``v_eps m / B`` instead of
  flipping sign.
* **A rolling axle** delivers X_i within the friction circle left by its
  lateral force (eq. 19-20, the same lateral-priority limit as the drive force).
* **Wheel lock.**  When the road cannot deliver a braking demand (the
  friction circle clips an X_i that opposes the rolling direction and has a
  brake on it), the brake torque exceeds what the road can put back into the
  wheel and the wheel stops turning.  A locked axle slides: its force is the
  friction circle's full ``mu F_z`` opposite the contact patch's sliding
  velocity, ``F = -mu F_z v_c / sqrt(|v_c|^2 + v_eps^2)`` (v_c the contact's
  velocity (v_x, v_y + a r) front or (v_x, v_y - b r) rear, in the wheel frame),
  the limit of Pacejka's combined slip at slip ratio -1 (*Tire and Vehicle
  Dynamics*, combined slip: a fully sliding tire's force lies on the friction
  circle, opposite the sliding velocity).  The lateral force is then only the
  sideways share of mu F_z, so the axle loses its lateral grip as a locked
  wheel does: the handbrake in a corner makes the car oversteer.
* **Load transfer** (eq. 16) takes the braking force the axles can deliver,
  ``sum_i min(B_i, mu F_zi0) s(v_x)``, beside the drive force.

Every part is switchable (:class:`~forceinv.vehicle.parameter_vector.ModelConfig`):
``brakes`` (off: both channels ignored) and ``wheel_lock`` (off: a braking
demand is friction-limited like the drive force and no wheel locks).  With
b = h = 0 the layer is exactly absent: the two-channel kernels compute bit for
bit what they computed before it existed.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.vehicle import parameter_vector as pv

BRAKE_REGULARISATION_SPEED = 0.1
"""Speed v_eps [m/s] of the smoothed sign v / sqrt(v^2 + v_eps^2) that lets a brake (and a
locked wheel's sliding force) vanish at standstill instead of reversing the car."""


@njit(cache=True, error_model="numpy")
def smooth_sign(speed):
    """s(v) = v / sqrt(v^2 + v_eps^2), v_eps = :data:`BRAKE_REGULARISATION_SPEED`."""
    return speed / math.sqrt(speed * speed
                             + BRAKE_REGULARISATION_SPEED * BRAKE_REGULARISATION_SPEED)


@njit(cache=True, error_model="numpy")
def axle_brake_forces(brake, handbrake, p):
    """(B_f, B_r): the braking force each axle asks for at its contacts [N], >= 0.

    ``brake`` splits b F_bmax by the bias; ``handbrake`` adds h T_hb / R_w on the rear.
    Both are 0 with the brakes layer off.
    """
    if p[pv.P_BRAKES] < 0.5:
        return 0.0, 0.0
    service = brake * p[pv.P_BRAKE_FORCE_MAX]
    bias = p[pv.P_BRAKE_BIAS]
    rear = (1.0 - bias) * service + handbrake * p[pv.P_HANDBRAKE_TORQUE] / p[pv.P_WHEEL_RADIUS]
    return bias * service, rear


@njit(cache=True, error_model="numpy")
def braking_transfer_force(v_x, brake_front, brake_rear, p):
    """The braking force the load transfer sees [N]: each axle's demand capped at its static
    grip mu F_z0 (a locked axle brakes no harder), times s(v_x)."""
    mu = p[pv.P_MU]
    force = (min(brake_front, mu * p[pv.P_LOAD_FRONT])
             + min(brake_rear, mu * p[pv.P_LOAD_REAR]))
    return force * smooth_sign(v_x)


@njit(cache=True, error_model="numpy")
def locks(demand, delivered, brake_force, rolling_speed, p):
    """True when a braked axle locks: its brake asks for more than the road delivers.

    ``demand`` is the axle's longitudinal demand X, ``delivered`` what the friction
    circle lets through (X itself when it fits), ``brake_force`` B >= 0.  The demand
    must oppose the rolling direction (a brake, not the drive, is what is clipped).
    """
    if p[pv.P_WHEEL_LOCK] < 0.5 or brake_force <= 0.0 or delivered == demand:
        return False
    return demand < 0.0 if rolling_speed >= 0.0 else demand > 0.0


@njit(cache=True, error_model="numpy")
def locked_axle(v_long, v_lat, load, dload_ddrive, mu):
    """The sliding force of a locked axle in its wheel frame and its partials.

    ``F = -mu F_z (v_long, v_lat) / sqrt(v_long^2 + v_lat^2 + v_eps^2)``, (v_long, v_lat)
    the contact's velocity in the wheel frame.  Returns (F_x, F_y, dF_x/dF_in,
    dF_y/dF_in, dF_x/dslip, dF_y/dslip) in the layout of the planar kernel's axles:
    F_in moves the load by ``dload_ddrive`` (eq. 16), and a steer change turns the
    wheel frame under a contact velocity that is fixed in the body, so
    d(F_x)/d(delta) = F_y and d(F_y)/d(delta) = -F_x.
    """
    if load <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    norm = math.sqrt(v_long * v_long + v_lat * v_lat
                     + BRAKE_REGULARISATION_SPEED * BRAKE_REGULARISATION_SPEED)
    fx = -mu * load * v_long / norm
    fy = -mu * load * v_lat / norm
    return fx, fy, fx / load * dload_ddrive, fy / load * dload_ddrive, fy, -fx


__all__ = ["BRAKE_REGULARISATION_SPEED", "axle_brake_forces", "braking_transfer_force",
           "locked_axle", "locks", "smooth_sign"]
