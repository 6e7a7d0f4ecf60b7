"""A plant made of a forceinv vehicle model integrated with RK4.

Actuators saturate as the real car's would: the steer command is clipped to
+-steer_max and passes a first-order lag tau (the enhanced model's own lag
state, or a lag kept by the plant for models without one); the drive force is
clipped to m * [accel_min, accel_max], with the upper bound lowered above the
preset's ``accel_switch_speed`` (:mod:`forceinv.vehicle.drive_limit`, evaluated
at the speed v_x at the start of each step).  The brake and handbrake channels
(fractions 0..1, :mod:`forceinv.vehicle.longitudinal`) pass to the model's
four-channel kernel; with both 0 the plant integrates the two-channel kernel as
before.  Optional process noise (seeded) adds white acceleration noise to v_x,
v_y and r.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from forceinv.errors import CommandError, ContractError, ObservationError, OptionError
from forceinv.interfaces import Command, Observation, check_channel
from forceinv.params import VehicleParams
from forceinv.vehicle import dynamic, enhanced, integrators
from forceinv.vehicle.drive_limit import limit_drive_force_packed
from forceinv.vehicle.parameter_vector import ModelConfig

PLANT_MODELS = {"enhanced": enhanced, "dynamic": dynamic}


class ModelPlant:
    """A forceinv vehicle model (``enhanced`` by default) integrated with RK4 at ``dt``.

    It implements the :class:`~forceinv.interfaces.Plant` contract:
    ``reset(initial)``, then ``step(command, dt)``.
    """

    def __init__(self, params: VehicleParams, model: str = "enhanced",
                 config: ModelConfig | None = None, dt: float = 0.004,
                 process_noise: tuple[float, float, float] | float = 0.0, seed: int = 0,
                 substeps: int = 1):
        """Build the plant.

        Parameters
        ----------
        params : VehicleParams
            The simulated car.
        model : str, default "enhanced"
            The body-frame model integrated: ``"enhanced"`` (with its own
            steering lag, roll and load transfer) or ``"dynamic"`` (the
            single-track model; the plant then keeps a first-order steering lag).
        config : ModelConfig or None, default None
            Which layers of the enhanced model are on (None: all, the default config).
        dt : float, default 0.004
            [s] Step used when :meth:`step` is given none.
        process_noise : float or tuple of 3 floats, default 0.0
            Standard deviation of white acceleration noise [m/s^2, m/s^2,
            rad/s^2] on (v_x, v_y, yaw rate); 0 disables it.
        seed : int, default 0
            Seed of the noise generator, re-seeded on every :meth:`reset`.
        substeps : int, default 1
            RK4 steps per :meth:`step`.

        Raises
        ------
        OptionError
            When ``model`` is unknown or ``dt``, ``substeps`` or
            ``process_noise`` is out of range.
        """
        if model not in PLANT_MODELS:
            raise OptionError(f"unknown plant model {model!r}; choose one of "
                              f"{', '.join(PLANT_MODELS)}")
        if not (isinstance(dt, numbers.Real) and dt > 0 and math.isfinite(dt)):
            raise OptionError(f"invalid dt={dt!r}: must be a positive number of seconds")
        if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or substeps < 1:
            raise OptionError(f"invalid substeps={substeps!r}: must be an integer >= 1")
        self.params = params
        self.model = PLANT_MODELS[model]
        self.model_name = model
        self.config = config
        self.dt = dt
        self.substeps = substeps
        self._p = self.model.pack(params, config)
        noise = np.broadcast_to(np.asarray(process_noise, float), (3,)).copy()
        if np.any(noise < 0) or not np.all(np.isfinite(noise)):
            raise OptionError(f"invalid process_noise={process_noise!r}: must be finite and >= 0")
        self.noise = noise
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._lag_in_model = (
            self.model is enhanced and (config or enhanced.DEFAULT_CONFIG).steering_lag
        )
        self.state = np.zeros(len(self.model.STATE))
        self.steer = 0.0  # plant-side lag state for models without one
        self.time = 0.0
        self._ready = False

    @property
    def mu(self) -> float:
        return self.params.mu

    def reset(self, initial: Observation) -> Observation:
        """Place the car at ``initial`` and return what it observes there.

        Parameters
        ----------
        initial : Observation
            Time, pose, body velocities, road-wheel steer and roll to start from.

        Returns
        -------
        Observation
            The plant's observation at ``initial`` (equal to it, in the plant's precision).

        Raises
        ------
        ObservationError
            When ``initial`` has a non-finite field.
        """
        if not initial.is_finite():
            raise ObservationError(f"initial observation has non-finite values: {initial}")
        self._ready = True
        self._rng = np.random.default_rng(self.seed)
        state = np.zeros(len(self.model.STATE))
        state[:6] = (initial.x, initial.y, initial.yaw, initial.v_x, initial.v_y, initial.yaw_rate)
        if self.model is enhanced:
            state[enhanced.ROLL] = initial.roll
            state[enhanced.STEER] = initial.steer
        self.state = state
        self.steer = initial.steer
        self.time = initial.time
        return self.observe()

    def observe(self) -> Observation:
        """The current observation (no time passes)."""
        s = self.state
        if self.model is enhanced:
            steer = s[enhanced.STEER] if self._lag_in_model else self.steer
            roll = s[enhanced.ROLL]
        else:
            steer, roll = self.steer, 0.0
        return Observation(time=self.time, x=s[0], y=s[1], yaw=s[2], v_x=s[3], v_y=s[4],
                           yaw_rate=s[5], steer=float(steer), roll=float(roll))

    def saturate(self, command: Command) -> tuple[float, float]:
        """``command`` clipped to +-steer_max and to the drive limit at the current v_x
        (m [accel_min, accel_max], lowered above ``accel_switch_speed``): (steer, force)."""
        p = self.params
        steer = min(max(command.steer, -p.steer_max), p.steer_max)
        force = command.drive_force
        if not math.isnan(force):
            force = limit_drive_force_packed(self.state[3], force, self._p)
        if not (math.isfinite(steer) and math.isfinite(force)):
            raise CommandError(f"non-finite command {command}")
        return steer, force

    @staticmethod
    def brakes(command: Command) -> tuple[float, float]:
        """``command``'s (brake, handbrake), each checked to lie in [0, 1]; a command
        without them (a duck-typed two-channel one) has (0, 0).

        Raises
        ------
        CommandError
            When either is not a number in [0, 1] (NaN included).
        """
        return (check_channel("brake", getattr(command, "brake", 0.0)),
                check_channel("handbrake", getattr(command, "handbrake", 0.0)))

    def step(self, command: Command, dt: float | None = None) -> Observation:
        """Apply ``command`` for ``dt`` seconds and return the new observation.

        Parameters
        ----------
        command : Command
            Steer command [rad] and drive force [N]; both are saturated to the
            car's limits, the steer then passes the steering lag.  Brake and
            handbrake (0..1) act through the model's longitudinal layer.
        dt : float or None, default None
            [s] Duration of the step; None uses the plant's ``dt``.

        Returns
        -------
        Observation
            The state at ``time + dt``.

        Raises
        ------
        ContractError
            When called before :meth:`reset`.
        CommandError
            When ``command`` has a non-finite field or a brake or handbrake
            outside [0, 1].
        OptionError
            When ``dt`` is not a positive finite number.
        FloatingPointError
            When the integrated state becomes non-finite (the run diverged).
        """
        if not self._ready:
            raise ContractError("ModelPlant: call reset(initial) before step()")
        dt = self.dt if dt is None else dt
        if not (isinstance(dt, numbers.Real) and dt > 0 and math.isfinite(dt)):
            raise OptionError(f"invalid dt={dt!r}: must be a positive number of seconds")
        steer_cmd, force = self.saturate(command)
        brake, handbrake = self.brakes(command)
        braked = brake > 0.0 or handbrake > 0.0
        kernel = self.model.derivatives4_packed if braked else self.model.derivatives_packed
        h = dt / self.substeps
        for _ in range(self.substeps):
            if self._lag_in_model:
                road_steer = steer_cmd
            else:
                tau = self.params.steer_lag
                if tau > 0:
                    self.steer += (steer_cmd - self.steer) * (1.0 - math.exp(-h / tau))
                else:
                    self.steer = steer_cmd
                road_steer = self.steer
            if braked:
                model_command = np.array([force, road_steer, brake, handbrake])
            else:
                model_command = np.array([force, road_steer])
            self.state = integrators.rk4_step(kernel, self.state, model_command, self._p, h)
        if np.any(self.noise > 0):
            self.state[3:6] += self.noise * math.sqrt(dt) * self._rng.standard_normal(3)
        if not np.all(np.isfinite(self.state)):
            raise FloatingPointError(f"plant state became non-finite at t={self.time:.3f} s")
        self.time += dt
        return self.observe()
