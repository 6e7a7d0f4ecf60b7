"""The tires of the MuJoCo plant (:mod:`.plant`): contact tuning and contact forces.

How MuJoCo makes a tire force.  Tangential contact friction is a soft
constraint.  Inside the friction cone each tangential row obeys
``R f = -B v - J qacc``: v the contact-point slip velocity, B the rows'
reference damping (``solref``/``solreffriction``) and R their regulariser,
``R = (1-d)/d * diagApprox / impratio`` (d the impedance ``solimp``, diagApprox
the contact's inverse weight ``body_invweight0``).  Writing ``J qacc = dv/dt -
b`` with ``b = (dJ/dt) qvel``, a contact behaves like a slip damper
``c = B / R`` with a relaxation time 1/B and a bias force ``b / R``; for a
rolling, yawing wheel ``b`` is about ``-r V`` sideways (r the yaw rate, V the
rolling speed), a phantom inertia 1/R per tire that needs centripetal force.
A tire rolling at V with slip angle alpha slips sideways at V tan(alpha), so
its cornering stiffness is ``c V``; the elliptic cone caps the force at
mu F_z (a friction circle).

``tire="contact"`` (default): MuJoCo's own contact softness (solref 0.02 s,
solimp 0.95).  c is constant, 2/(0.02 (1-d) diagApprox): ~2.1e5 N s/m per
thesis-sedan tire (tangent cornering stiffness 1.7e6 N/rad at 8 m/s, ~40x the
preset's 4e4 per tire) and ~490 N s/m per F1TENTH tire (~30x at 3 m/s): the
tires are nearly kinematic until they reach the friction circle, then slide
(Coulomb).  The bias adds the same slip r/B (B = 105 1/s) to every tire, which
shifts the body slip angle by ~r/105 but leaves the yaw response alone (the
secant stiffness F_y/alpha of an axle is then ~6x the preset's).

``tire="calibrated"``: the preset's linear tire on MuJoCo's contact.
Before every MuJoCo step each tire's ``solreffriction`` (direct form) is set so
``c = C / V``, C the preset's per-tire cornering stiffness (half the axle
value), load-sensitive ``C (F_z/F_z0)^(1-p)`` with p = ``load_exponent`` if
``load_sensitive``.  ``impratio`` is lowered (to ~0.05) so the phantom
inertia 1/R is a quarter of the static corner mass, and the bias force is
cancelled by an applied generalised force ``-J^T P b / R`` (P the ground-plane
projector, b from ``mj_jacDot`` corrected for the contact point's own motion
over the tire), faded out between 0.7 and 0.95 of the friction circle so the
net force stays within mu F_z.  The result is linear in slip angle and slip
ratio (longitudinal stiffness = C) up to the friction circle, with a
relaxation length V^2 / (C R) (0.15 m for the sedan at 8 m/s); the steady
circle reproduces the preset's axle stiffnesses (the plant tests hold it).  Below
``floor_speed`` the stiffness falls off as ``max_viscous * V``: the wheel-spin
row (small spin inertia, stiff damper) is explicit in the damping and goes
unstable above h A c R / (A + R) ~ 1, so c is capped at half that
(``floor_speed`` ~3 m/s for the thesis sedan, ~1.4 m/s for the F1TENTH car
at 4 ms; ``substeps=2`` halves it).

Per tire the plant keeps the normal load and friction use of the last solve (``_loads``,
``_saturation``, :meth:`ContactTires._read_contact_forces`), the friction coefficient under
it (``_friction``, from the friction patches) and the bias compensation force
(``_compensation``, calibrated tires).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forceinv.params import GRAVITY

TIRE_MODELS = ("contact", "calibrated")
PHANTOM_MASS_SHARE = 0.25
"""Calibrated tires: the contact's phantom inertia 1/R as a share of the static corner mass."""
STABILITY_FACTOR = 0.5
"""Calibrated tires: bound on h A c R / (A + R) for every tangential contact row."""
FADE_START, FADE_END = 0.7, 0.95
"""Calibrated tires: the bias compensation is full while a tire's constraint force is below
FADE_START mu F_z and off above FADE_END mu F_z (linear in between)."""


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class ContactTires:
    """The tires of :class:`~forceinv.plants.mujoco.plant.MujocoPlant` (a base class of it).

    Uses the plant's model and data, its wheels, tire geoms and contact pairs
    (``wheel_ids``, ``_geom_corner``, ``pair_ids``), static corner loads and
    positions, and its chassis state (``_chassis_state``, ``_wheel_steer``).
    :meth:`_init_tires` runs once when the plant is built.
    """

    def _init_tires(self) -> None:
        """The calibrated tires' stiffness and contact constants (module docstring): per-tire
        cornering stiffness, ``impratio``, the tangential regulariser R, the stable damping
        bound ``max_viscous`` and the ``floor_speed`` below which it binds."""
        p, g, m = self.params, self.geometry, self.model
        d = g.contact_impedance
        t = p.tire
        self.cornering_stiffness = np.array(
            [0.5 * t.cornering_stiffness_front] * 2 + [0.5 * t.cornering_stiffness_rear] * 2
        )
        self._load_power = 1.0 - t.load_exponent
        if self.tire == "calibrated":
            # Phantom inertia 1/R = PHANTOM_MASS_SHARE x static corner mass (R = R0 / impratio).
            normal_regulariser = (1 - d) / d * self._contact_weight
            corner_mass = self.static_loads / GRAVITY
            m.opt.impratio = float(np.mean(normal_regulariser * PHANTOM_MASS_SHARE * corner_mass))
        self._impratio = float(m.opt.impratio)
        self.friction_regulariser = (1 - d) / d * self._contact_weight / self._impratio
        inverse_mass = self._contact_inverse_mass()
        r = self.friction_regulariser
        self.max_viscous = (
            STABILITY_FACTOR * (inverse_mass + r) / (self.timestep * inverse_mass * r)
        )
        self.floor_speed = self.cornering_stiffness / self.max_viscous

    def _contact_inverse_mass(self) -> np.ndarray:
        """Largest horizontal inverse inertia J M^-1 J' at each tire contact (car at rest)."""
        m = self.model
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        result = np.empty(4)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        solved = np.zeros((2, m.nv))
        for i, body in enumerate(self.wheel_ids):
            point = data.xpos[body] - np.array([0.0, 0.0, self.geometry.wheel_radius])
            mujoco.mj_jac(m, data, jacp, jacr, point, body)
            horizontal = np.ascontiguousarray(jacp[:2])
            mujoco.mj_solveM(m, data, solved, horizontal)
            result[i] = np.linalg.eigvalsh(horizontal @ solved.T).max()
        return result

    def wheel_loads(self) -> np.ndarray:
        """Tire normal forces [N] (fl, fr, rl, rr) of the last solved step."""
        self._fresh_loads()
        return self._loads.copy()

    def slip_angles(self) -> np.ndarray:
        """Tire slip angles [rad] (fl, fr, rl, rr): delta_i - atan2(v_lat_i, v_long_i) at each hub.

        Positive slip gives a positive (leftward) lateral force in the linear range.
        """
        _, _, _, v_x, v_y, yaw_rate, _ = self._chassis_state()
        steer = self._wheel_steer()
        out = np.empty(4)
        for i in range(4):
            x_i, y_i = self.corner_xy[i]
            out[i] = steer[i] - math.atan2(v_y + yaw_rate * x_i, v_x - yaw_rate * y_i)
        return out

    def tire_forces(self) -> np.ndarray:
        """Ground forces on each tire in its wheel frame, rows (longitudinal, lateral, normal) [N].

        The longitudinal axis is the wheel heading (yaw + steer), lateral is
        90 degrees to its left.  Calibrated tires include the bias
        compensation (the net tire force the car feels).
        """
        self._fresh_loads()
        m, d = self.model, self.data
        world = np.zeros((4, 3))
        wrench = np.zeros(6)
        for k in range(d.ncon):
            geoms = d.contact.geom[k]
            corner = self._geom_corner.get(int(geoms[1]))
            sign = 1.0
            if corner is None:
                corner, sign = self._geom_corner.get(int(geoms[0])), -1.0
            if corner is None:
                continue
            mujoco.mj_contactForce(m, d, k, wrench)
            world[corner] += sign * (d.contact.frame[k].reshape(3, 3).T @ wrench[:3])
        world[:, :2] += self._compensation
        _, _, yaw, _, _, _, _ = self._chassis_state()
        steer = self._wheel_steer()
        out = np.empty((4, 3))
        for i in range(4):
            c, s = math.cos(yaw + steer[i]), math.sin(yaw + steer[i])
            out[i] = (
                c * world[i, 0] + s * world[i, 1],
                -s * world[i, 0] + c * world[i, 1],
                world[i, 2],
            )
        return out

    def wheel_friction(self) -> np.ndarray:
        """The friction coefficient each tire is on now (fl, fr, rl, rr)."""
        return self._friction.copy()

    def tire_viscous_coefficients(self) -> np.ndarray:
        """c = B / R [N s/m] of each tire's tangential contact rows as now set.

        A tire rolling at V then has the cornering stiffness c V [N/rad].
        """
        m, d = self.model, self.geometry.contact_impedance
        out = np.empty(4)
        for i, pair in enumerate(self.pair_ids):
            ref = m.pair_solreffriction[pair]
            if ref[0] == 0 and ref[1] == 0:
                ref = m.pair_solref[pair]
            damping = 2.0 / (d * max(ref[0], 2 * self.timestep)) if ref[1] > 0 else -ref[1] / d
            out[i] = damping / self.friction_regulariser[i]
        return out

    @property
    def _tires_need_state(self) -> bool:
        """Calibrated tires and friction patches update every step; MuJoCo's own dry
        contact needs nothing, so the per-tire bookkeeping then waits for a diagnostic call."""
        return self.tire == "calibrated" or bool(self.patches)

    def _fresh_loads(self) -> None:
        if getattr(self, "_loads_stale", False):
            mujoco.mj_forward(self.model, self.data)  # re-solve the current contacts
            self._read_contact_forces()
            self._loads_stale = False

    def _read_contact_forces(self) -> None:
        """Normal loads and friction use |f_t| / (mu f_n) per tire (valid right after a solve)."""
        d = self.data
        loads = np.zeros(4)
        saturation = np.zeros(4)
        if d.ncon:
            geoms = d.contact.geom
            addresses = d.contact.efc_address
            for k in range(d.ncon):
                corner = self._geom_corner.get(
                    int(geoms[k, 0]), self._geom_corner.get(int(geoms[k, 1]))
                )
                adr = int(addresses[k])
                if corner is None or adr < 0:
                    continue
                f = d.efc_force[adr : adr + 3]
                loads[corner] += f[0]
                if f[0] > 0:
                    saturation[corner] = math.hypot(f[1], f[2]) / (self._friction[corner] * f[0])
        self._loads = loads
        self._saturation = saturation

    def _update_tires(self) -> None:
        """Per-tire friction (patches) and, for calibrated tires, the contact damping.

        Runs between mj_step2 and mj_step1 (and before mj_forward in reset),
        from qpos/qvel, so the next constraint build uses the current state.
        """
        m = self.model
        x, y, yaw, v_x, v_y, yaw_rate, _ = self._chassis_state()
        c, s = math.cos(yaw), math.sin(yaw)
        steer = self._wheel_steer()
        calibrated = self.tire == "calibrated"
        for i, pair in enumerate(self.pair_ids):
            x_i, y_i = self.corner_xy[i]
            mu = self._mu
            if self.patches:
                wx, wy = x + c * x_i - s * y_i, y + s * x_i + c * y_i
                for patch in self.patches:
                    if patch.contains(wx, wy):
                        mu = patch.mu
            if mu != self._friction[i]:
                self._friction[i] = mu
                m.pair_friction[pair, 0] = mu
                m.pair_friction[pair, 1] = mu
            if calibrated:
                v_long = v_x - yaw_rate * y_i
                v_lat = v_y + yaw_rate * x_i
                v_roll = abs(v_long * math.cos(steer[i]) + v_lat * math.sin(steer[i]))
                stiffness = self.cornering_stiffness[i]
                if self.load_sensitive:
                    ratio = self._loads[i] / self.static_loads[i]
                    if ratio > 0.0:
                        stiffness *= min(max(ratio, 0.05), 3.0) ** self._load_power
                viscous = min(stiffness / max(v_roll, 1e-3), self.max_viscous[i])
                # direct form: B = -solreffriction[1] / d and c = B / R
                direct = viscous * self.friction_regulariser[i] * self.geometry.contact_impedance
                m.pair_solreffriction[pair, 0] = 0.0
                m.pair_solreffriction[pair, 1] = -direct

    def _compensate_bias(self) -> None:
        """Cancel the contact rows' velocity-product bias b / R (calibrated tires).

        b = (dJ/dt) qvel of the contact point (a point that stays under the
        hub, so the material-point Jacobian derivative is corrected by the
        point's own motion over the tire), projected on the ground plane.
        """
        m, d = self.model, self.data
        total = np.zeros(m.nv)
        self._compensation[:] = 0.0
        if d.ncon:
            geoms = d.contact.geom
            addresses = d.contact.efc_address
            positions = d.contact.pos
            jacp, jacr, jacp_dot, jacr_dot = self._jacp, self._jacr, self._jacp_dot, self._jacr_dot
            for k in range(d.ncon):
                corner = self._geom_corner.get(
                    int(geoms[k, 0]), self._geom_corner.get(int(geoms[k, 1]))
                )
                adr = int(addresses[k])
                if corner is None or adr < 0:
                    continue
                fade = (FADE_END - self._saturation[corner]) / (FADE_END - FADE_START)
                if fade <= 0.0:
                    continue
                body = self.wheel_ids[corner]
                point = positions[k]
                mujoco.mj_jac(m, d, jacp, jacr, point, body)
                mujoco.mj_jacDot(m, d, jacp_dot, jacr_dot, point, body)
                omega = jacr @ d.qvel
                centripetal = _cross(omega, _cross(omega, point - d.xpos[body]))
                bias = jacp_dot[:2] @ d.qvel
                bias[0] -= centripetal[0]
                bias[1] -= centripetal[1]
                force = -min(fade, 1.0) / d.efc_R[adr + 1] * bias  # a point force at the contact
                self._compensation[corner] = force
                total += jacp[:2].T @ force
        d.qfrc_applied[:] = total
