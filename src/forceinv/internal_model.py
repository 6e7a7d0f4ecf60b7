"""The internal model: the vehicle model a controller believes in, resolved once.

A controller's *internal model* (thesis sec. 5.1, Table 12) is a vehicle
model with the parameters the controller assumes, which may differ from the
plant's (a mismatched or calibrated parameter set, an assumed mu).  It is
chosen by name from :data:`INTERNAL_MODELS`, a table with one
:class:`ModelKind` per name:

* ``"kinematic"``: :mod:`forceinv.vehicle.kinematic_body` (no tires, no grip limit);
* ``"kinematic_friction"``: the same with ``friction_limited=True``
  (a_y = mu g tanh(a_y,kin / mu g));
* ``"dynamic"``: :mod:`forceinv.vehicle.dynamic` (Fiala axles, eq. 11-32);
* ``"enhanced"``: :mod:`forceinv.vehicle.enhanced` with a
  :class:`~forceinv.vehicle.parameter_vector.ModelConfig` (default: every
  layer on, Pacejka tires: the model the default ModelPlant integrates);
* ``"enhanced_calibrated"``: the enhanced model with the parameters
  calibrated for the plant (:func:`forceinv.calibration.store.calibrated_params`):
  the preset itself on the model plant, the shipped (or cached) calibration
  on MuJoCo.  A calibration that does not exist yet is an error naming
  ``forceinv calibrate``; resolving an internal model never runs one.

:func:`resolve_internal_model` turns a name (or an :class:`InternalModel`)
and parameters (:class:`~forceinv.params.VehicleParams`, a preset name or a
TOML parameter file) into an :class:`InternalModel`: the model module and its
packed parameter vector, ready for the compiled kernels.  Every model-based
consumer (inverse controllers, MAP, Kapania-Gerdes, the steady-state
analysis, the benchmark) resolves through it; a new model (e.g. a
residual-augmented one) is one more row in :data:`INTERNAL_MODELS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from types import MappingProxyType, ModuleType

import numpy as np

from forceinv import params as params_module
from forceinv.errors import OptionError, ParameterError
from forceinv.params import VehicleParams
from forceinv.vehicle import dynamic, enhanced, kinematic_body
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig

__all__ = [
    "CONTROLLER_OPTIONS",
    "INTERNAL_MODELS",
    "InternalModel",
    "InternalModelChoice",
    "ModelKind",
    "check_config",
    "check_model_name",
    "internal_model_names",
    "resolve_internal_model",
    "resolve_params",
]

CONTROLLER_OPTIONS = ("internal_model", "internal_params", "internal_config")
"""The keywords a model-based controller takes for its internal model (see
:class:`InternalModelChoice`)."""

PLANTS = ("model", "mujoco")
"""The plants a calibrated internal model can be calibrated for."""


def _plant_params(params: VehicleParams, plant: str) -> VehicleParams:
    """The parameters as given (every model but the calibrated one)."""
    return params


def _calibrated_params(params: VehicleParams, plant: str) -> VehicleParams:
    """The enhanced model's parameters calibrated for ``plant`` (never runs a calibration)."""
    # The store lives in bench/ (it knows the plants and the shipped files); imported here,
    # lazily, so that this module stays below control/ and bench/.
    from forceinv.calibration import store as calibration_store

    return calibration_store.calibrated_params(params, plant, calibrate=False)


@dataclass(frozen=True)
class ModelKind:
    """One row of the internal-model table: how a name becomes a module and a packed vector."""

    module: ModuleType
    """The model module (its compiled ``derivatives_packed``, ``STATE`` layout, ``pack``)."""
    pack: Callable[[VehicleParams, ModelConfig | None], np.ndarray] = field(repr=False)
    """Packs the parameters (and the configuration, where the model takes one)."""
    takes_config: bool = False
    """Whether a :class:`ModelConfig` applies (the enhanced model's layers and tire law)."""
    friction_limited: bool = True
    """Whether the model caps the lateral force at the grip (False only for ``kinematic``)."""
    parameters: Callable[[VehicleParams, str], VehicleParams] = field(
        default=_plant_params, repr=False)
    """(given parameters, plant) -> the parameters the model uses."""
    family: str = ""
    """The base model's name for consumers that take names only (default: the row's own)."""


def _pack_enhanced(params: VehicleParams, config: ModelConfig | None) -> np.ndarray:
    return enhanced.pack(params, config)


INTERNAL_MODELS: MappingProxyType[str, ModelKind] = MappingProxyType({
    "kinematic": ModelKind(
        kinematic_body, lambda p, _: kinematic_body.pack(p, friction_limited=False),
        friction_limited=False),
    "kinematic_friction": ModelKind(
        kinematic_body, lambda p, _: kinematic_body.pack(p, friction_limited=True)),
    "dynamic": ModelKind(dynamic, lambda p, _: dynamic.pack(p)),
    "enhanced": ModelKind(enhanced, _pack_enhanced, takes_config=True),
    "enhanced_calibrated": ModelKind(enhanced, _pack_enhanced, takes_config=True,
                                     parameters=_calibrated_params, family="enhanced"),
})
"""Internal-model name -> :class:`ModelKind` (read-only)."""


def internal_model_names() -> tuple[str, ...]:
    """The names :func:`resolve_internal_model` accepts, in table order."""
    return tuple(INTERNAL_MODELS)


@dataclass(frozen=True, eq=False)
class InternalModel:
    """A resolved internal model: name, parameters, configuration, module and packed vector.

    Built by :func:`resolve_internal_model`; immutable, so one instance can
    serve many controllers and runs.  ``config`` is the enhanced model's
    configuration (``None`` for the other models).
    """

    name: str
    """The registry name (a key of :data:`INTERNAL_MODELS`)."""
    params: VehicleParams
    """The parameters the model believes in (after calibration and an assumed mu)."""
    config: ModelConfig | None
    """The enhanced model's layers and tire law; ``None`` for the other models."""
    module: ModuleType = field(repr=False)
    """The model module whose compiled kernels take :attr:`packed`."""
    packed: np.ndarray = field(repr=False)
    """The packed parameter vector (do not modify: it is shared)."""

    @property
    def kind(self) -> ModelKind:
        return INTERNAL_MODELS[self.name]

    @property
    def family(self) -> str:
        """The base model's name (``"enhanced"`` for ``"enhanced_calibrated"``)."""
        return self.kind.family or self.name

    @property
    def is_kinematic(self) -> bool:
        """True for the tire-less kinematic models."""
        return self.module is kinematic_body

    @property
    def friction_limited(self) -> bool:
        """Whether the model caps the lateral force at the grip."""
        return self.kind.friction_limited

    @property
    def tire(self) -> str | None:
        """The lateral tire law (``None`` for the kinematic models, which have no tires)."""
        if self.is_kinematic:
            return None
        if self.module is dynamic:
            return dynamic.CONFIG.tire
        return (self.config or enhanced.DEFAULT_CONFIG).tire

    @property
    def has_roll(self) -> bool:
        """Whether the enhanced model's roll layer is on."""
        return self.module is enhanced and self.packed[pv.P_ROLL] > 0.5

    @property
    def key(self) -> tuple:
        """Hashable identity (for caches of derived tables)."""
        return (self.name, self.params, self.config)

    def controller_options(self) -> dict:
        """The flat controller options (``internal_model`` name, ``internal_params``,
        ``internal_config``) that resolve to this model, for controllers that take names."""
        options = {"internal_model": self.family, "internal_params": self.params}
        if self.config is not None and self.config is not enhanced.DEFAULT_CONFIG:
            options["internal_config"] = self.config
        return options


def resolve_params(spec) -> VehicleParams:
    """Vehicle parameters from :class:`VehicleParams`, a preset name or a TOML file path.

    Parameters
    ----------
    spec : VehicleParams, str or pathlib.Path
        The parameters, a shipped preset's name or a parameter file.

    Returns
    -------
    VehicleParams

    Raises
    ------
    ParameterError
        For another type; an unknown preset or a bad file raises the
        ``ValueError`` of :func:`forceinv.params.resolve`.
    """
    if isinstance(spec, VehicleParams):
        return spec
    if isinstance(spec, (str, FilePath)):
        return params_module.resolve(spec)
    raise ParameterError(f"internal parameters must be VehicleParams, a preset name or a parameter "
                         f"file path, got {type(spec).__name__}")


def check_model_name(model) -> str:
    """``model`` if it names a row of :data:`INTERNAL_MODELS`; else one OptionError."""
    if not isinstance(model, str) or model not in INTERNAL_MODELS:
        raise OptionError(f"unknown internal model {model!r}; choose one of "
                          f"{', '.join(INTERNAL_MODELS)}")
    return model


def check_config(model: str, config) -> ModelConfig | None:
    """``config`` if it is ``None`` or a ModelConfig the model ``model`` takes; else OptionError."""
    if config is None:
        return None
    if not isinstance(config, ModelConfig):
        raise OptionError(f"internal_config must be a ModelConfig, got {type(config).__name__}")
    if not INTERNAL_MODELS[model].takes_config:
        raise OptionError(f"a ModelConfig applies only to the 'enhanced' internal models, "
                          f"not {model!r}")
    return config


def resolve_internal_model(model="enhanced", params=None, config: ModelConfig | None = None, *,
                           plant: str = "model", mu: float | None = None) -> InternalModel:
    """Resolve an internal model by name with its parameters, packed once.

    Parameters
    ----------
    model : str or InternalModel
        A name from :data:`INTERNAL_MODELS`, or an :class:`InternalModel`
        (returned as is; then ``params``, ``config`` and ``mu`` must be unset).
    params : VehicleParams, str or pathlib.Path
        The parameters the model believes in: a parameter set, a preset name
        or a TOML parameter file.  Required with a name.
    config : ModelConfig, optional
        The enhanced model's layers and tire law (default: every layer on,
        Pacejka tires); only for the enhanced models.
    plant : {"model", "mujoco"}
        The plant a calibrated model (``"enhanced_calibrated"``) is
        calibrated for; ignored by the other models.
    mu : float, optional
        An assumed friction coefficient replacing the parameters' mu (after
        calibration), as in thesis Table 14.

    Returns
    -------
    InternalModel

    Raises
    ------
    OptionError
        An unknown name, a configuration for a model that takes none, an
        unknown plant, a non-positive ``mu``, or options beside an InternalModel.
    ParameterError
        Missing or invalid parameters, or a calibration that does not exist
        yet (the message names ``forceinv calibrate``).
    """
    if isinstance(model, InternalModel):
        if params is not None or config is not None or mu is not None:
            raise OptionError(f"the internal model {model.name!r} is already resolved; "
                              "give no parameters, configuration or mu with it")
        return model
    name = check_model_name(model)
    kind = INTERNAL_MODELS[name]
    config = check_config(name, config)
    if plant not in PLANTS:
        raise OptionError(f"unknown plant {plant!r}; choose one of {', '.join(PLANTS)}")
    if params is None:
        raise ParameterError(f"internal model {name!r} needs vehicle parameters")
    vehicle = kind.parameters(resolve_params(params), plant)
    if mu is not None:
        if not (isinstance(mu, (int, float)) and mu > 0 and np.isfinite(mu)):
            raise OptionError(f"invalid mu={mu!r}: must be > 0")
        vehicle = vehicle.replace(mu=mu)
    if kind.takes_config:
        config = config or enhanced.DEFAULT_CONFIG
    return InternalModel(name, vehicle, config, kind.module, kind.pack(vehicle, config))


@dataclass(frozen=True)
class InternalModelChoice:
    """A controller's internal-model options, checked at construction, resolved at reset.

    Controllers take ``internal_model`` (a name or an :class:`InternalModel`),
    ``internal_params`` (default: the parameters the controller is reset
    with, i.e. the model knows the plant; pass others to study mismatch) and
    ``internal_config``; :meth:`from_options` checks them once and
    :meth:`resolve` turns them into the :class:`InternalModel` at reset.
    """

    model: str | InternalModel = "enhanced"
    """The internal model's name, or a resolved internal model."""
    params: VehicleParams | None = None
    """The parameters it believes in (``None``: those given to ``reset``)."""
    config: ModelConfig | None = None
    """The enhanced model's layers and tire law (``None``: every layer on)."""

    @classmethod
    def from_options(cls, model="enhanced", params=None, config=None) -> InternalModelChoice:
        """Check a controller's ``internal_model``, ``internal_params``, ``internal_config``.

        Parameters
        ----------
        model : str or InternalModel
            A name from :data:`INTERNAL_MODELS` or a resolved internal model.
        params : VehicleParams, str or pathlib.Path, optional
            A parameter set, preset name or TOML file (not with an InternalModel).
        config : ModelConfig, optional
            For the enhanced models (not with an InternalModel).

        Returns
        -------
        InternalModelChoice

        Raises
        ------
        OptionError
            An unknown name, a misplaced configuration, or parameters or a
            configuration beside an InternalModel.
        ParameterError
            Parameters that do not resolve.
        """
        if isinstance(model, InternalModel):
            if params is not None or config is not None:
                raise OptionError(f"the internal model {model.name!r} is already resolved; "
                                  "give no internal_params or internal_config with it")
            return cls(model)
        name = check_model_name(model)
        return cls(
            name, None if params is None else resolve_params(params), check_config(name, config)
        )

    @property
    def name(self) -> str:
        """The internal model's registry name."""
        return self.model.name if isinstance(self.model, InternalModel) else self.model

    def resolve(self, default_params: VehicleParams) -> InternalModel:
        """The internal model, with ``default_params`` where no parameters were given."""
        if isinstance(self.model, InternalModel):
            return self.model
        return resolve_internal_model(self.model, self.params or default_params, self.config)
