"""The brake and handbrake channels of the MuJoCo plant (:mod:`.plant`).

Brakes.  ``Command.brake`` b puts a brake torque on every wheel's spin hinge:
b ``brake_force_max`` R split ``brake_bias`` to the front axle and the rest to
the rear, equal left/right (R the rolling radius, so an unlocked car brakes
with the force the model brakes with); ``Command.handbrake`` h adds
h ``handbrake_torque`` / 2 on each rear hinge.  Each torque is the hinge's
dry friction (MuJoCo's ``frictionloss``, set per step on the spin dof): a
constraint that opposes the wheel's spin with at most that torque, so a brake
never spins a wheel backwards and holds a stopped car.  The constraint is soft
(``BRAKE_SOLREF``, ``BRAKE_SOLIMP``): below the torque limit it acts as a stiff
damper on the spin, which smooths the torque through zero spin.  Wheel spin is
a real degree of freedom: when the brake torque is larger than the torque the
road can put back through the tire (mu F_z R), the wheel stops turning and the
tire slides on its friction circle.  Locking emerges from the contact.

A sliding tire on MuJoCo's soft elliptic cone.  A tangential row asks for the
reference acceleration B |v_t| (v_t the contact's slip velocity); when that is
far more than its friction limit produces, (A + R) mu f_n (A the row's inverse
inertia), the solver raises the normal force to widen the cone, and a tire
that slides fast (a locked wheel at road speed) is pushed off the ground and
hops.  While any brake is on, each tire's tangential damping B is therefore
capped before every constraint build so that B |v_t| is at most
``SLIDING_DEMAND`` (A + R) mu F_z (F_z the tire's last load, or its static
one while it is off the ground): a rolling tire, whose demand is below the
cap, is untouched, and a sliding one still saturates on its friction circle,
with far less of the spurious lift (a locked wheel still leaves the ground for
a step now and then, but it stays locked instead of spinning up at every
landing).  With the brakes released the tires are as without brakes.  A new
brake value rebuilds the step's constraints (one extra ``mj_step1``); with
b = h = 0 nothing is added and the plant steps exactly as without brakes.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forceinv.interfaces import Command, check_channel

BRAKE_SOLREF = 2.0
"""Time constant of the brake (spin-hinge frictionloss) constraint, in MuJoCo timesteps
(2 is the smallest MuJoCo accepts), damping ratio 1."""
BRAKE_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
"""Impedance of the brake constraint: near-hard, so a locked wheel creeps little."""
SLIDING_DEMAND = 1.0
"""Braked car: a tire's tangential reference acceleration B |v_t| is capped at this many times
(A + R) mu F_z, the acceleration its friction limit mu F_z produces (module docstring)."""


class BrakeChannels:
    """The brakes of :class:`~forceinv.plants.mujoco.plant.MujocoPlant` (a base class of it).

    Uses the plant's model and data, its spin-hinge dofs ``_spin_qvel``, its tire
    contact pairs and their own friction references ``_contact_solreffriction``, and
    the tire state of :class:`~forceinv.plants.mujoco.contact_tires.ContactTires`
    (``_loads``, ``_friction``, ``_update_tires``).  :meth:`_init_brakes` runs once
    when the plant is built.
    """

    def _init_brakes(self) -> None:
        """The brake and handbrake torques per unit command on the spin hinges, and the
        hinges' brake constraint (BRAKE_SOLREF, BRAKE_SOLIMP); brakes released."""
        p, m = self.params, self.model
        # Brakes: torque per unit brake (bias, R) and handbrake on the spin hinges.
        bias = p.brake_bias
        self._brake_torque_share = (
            np.array([0.5 * bias] * 2 + [0.5 * (1.0 - bias)] * 2)
            * p.brake_force_limit * self.rolling_radius
        )
        self._handbrake_torque_share = np.array([0.0, 0.0, 0.5, 0.5]) * p.handbrake_torque_limit
        for dof in self._spin_qvel:
            m.dof_solref[dof] = (BRAKE_SOLREF * self.timestep, 1.0)
            m.dof_solimp[dof] = BRAKE_SOLIMP
        self._brake_torques = np.zeros(4)

    def brake_torques(self, command: Command) -> np.ndarray:
        """The brake torque limit [N m] on each spin hinge (fl, fr, rl, rr) for ``command``.

        Parameters
        ----------
        command : Command
            Its ``brake`` and ``handbrake`` (0 when it has none).

        Returns
        -------
        numpy.ndarray
            b ``brake_force_max`` R by ``brake_bias`` and axle side, plus h
            ``handbrake_torque`` / 2 on each rear wheel.

        Raises
        ------
        CommandError
            When the brake or handbrake is not a number in [0, 1] (NaN included).
        """
        brake = check_channel("brake", getattr(command, "brake", 0.0))
        handbrake = check_channel("handbrake", getattr(command, "handbrake", 0.0))
        return brake * self._brake_torque_share + handbrake * self._handbrake_torque_share

    def _set_brake_torques(self, torques: np.ndarray) -> None:
        m = self.model
        for dof, torque in zip(self._spin_qvel, torques, strict=True):
            m.dof_frictionloss[dof] = torque
        self._brake_torques = np.array(torques, dtype=float)

    @property
    def _braking(self) -> bool:
        return bool(np.any(self._brake_torques > 0.0))

    def _cap_sliding_tires(self) -> None:
        """Cap each tire's tangential reference acceleration at SLIDING_DEMAND (A + R) mu F_z.

        Runs where :meth:`_update_tires` runs (after it), so the next constraint build uses
        it; A and R are the tire's tangential row of the last build, v_t its contact point's
        velocity now (the wheel's material point at the contact, in the contact frame).  A
        tire off the ground keeps its last setting, so it lands with the damping it slid with.
        """
        m, d = self.model, self.data
        if d.ncon == 0:
            return
        impedance = self.geometry.contact_impedance
        contact = d.contact  # one wrapper for the loop (building it costs more than the math)
        geom_pairs, addresses = contact.geom.tolist(), contact.efc_address.tolist()
        positions, frames = contact.pos, contact.frame
        qvel, diag_a, regulariser = d.qvel, d.efc_diagA, d.efc_R
        solreffriction = m.pair_solreffriction
        capped = set()
        for k, (first, second) in enumerate(geom_pairs):
            corner = self._geom_corner.get(first, self._geom_corner.get(second))
            adr = addresses[k]
            if corner is None or adr < 0 or corner in capped:
                continue
            capped.add(corner)
            pair = self.pair_ids[corner]
            if self.tire == "contact":
                solreffriction[pair] = self._contact_solreffriction[corner]
            mujoco.mj_jac(m, d, self._jacp, None, positions[k], self.wheel_ids[corner])
            velocity = self._jacp @ qvel
            frame = frames[k]
            slip = math.hypot(frame[3:6] @ velocity, frame[6:9] @ velocity)
            load = self._loads[corner] if self._loads[corner] > 0.0 else self.static_loads[corner]
            cap = (SLIDING_DEMAND * (diag_a[adr + 1] + regulariser[adr + 1])
                   * self._friction[corner] * load / max(slip, 1e-9))
            if cap < self._friction_damping(pair):
                solreffriction[pair, 0] = 0.0
                solreffriction[pair, 1] = -cap * impedance

    def _friction_damping(self, pair: int) -> float:
        """B of a contact pair's tangential rows as now set (direct form: -solreffriction[1]/d)."""
        m, impedance = self.model, self.geometry.contact_impedance
        ref = m.pair_solreffriction[pair]
        if ref[0] == 0 and ref[1] == 0:
            ref = m.pair_solref[pair]
        if ref[1] > 0:
            return 2.0 / (impedance * max(ref[0], 2 * self.timestep))
        return -ref[1] / impedance

    def _release_sliding_cap(self) -> None:
        """Brakes released: every tire's contact damping as without brakes."""
        if self.tire == "calibrated":
            self._update_tires()
        else:
            for pair, ref in zip(self.pair_ids, self._contact_solreffriction, strict=True):
                self.model.pair_solreffriction[pair] = ref
