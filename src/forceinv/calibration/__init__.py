"""Calibrate the enhanced model's effective parameters against a plant.

The controllers' ``enhanced`` internal model starts from a preset, but a
plant (MuJoCo's soft-contact tires especially: ~10x stiffer than the preset
in cornering) behaves differently.  This package runs open-loop
identification manoeuvres on any plant (:mod:`.manoeuvres`), fits the
enhanced model's cornering stiffnesses, mu, steering lag, drag coefficient
and rolling resistance by bounded least squares on short simulation windows
(:mod:`.fit`), and writes the result as a parameter file (:mod:`.command`,
``forceinv calibrate``); :func:`forceinv.calibration.store.calibrated_params`
serves the shipped or cached result to the benchmark's
``enhanced_calibrated`` internal model.

    from forceinv.calibration import calibrate
    result = calibrate("thesis_sedan", plant="mujoco")
    print(result.table()); result.params  # VehicleParams

The fit itself (on logs you already have) is
:func:`forceinv.calibration.fit.fit` (the module ``fit``, not re-exported
as a name here so the module stays reachable as ``forceinv.calibration.fit``).
"""

from forceinv.calibration.fit import (
                                      CHANNELS,
                                      DEFAULT_FITTED,
                                      FIT_PARAMETERS,
                                      STAGES,
                                      CalibrationResult,
                                      PredictionError,
                                      evaluate,
                                      make_windows,
                                      steady_state_guess,
)
from forceinv.calibration.manoeuvres import (
                                      KINDS,
                                      ManoeuvreLog,
                                      ManoeuvreSpec,
                                      default_manoeuvres,
                                      run_all,
                                      run_manoeuvre,
)
from forceinv.calibration.pipeline import calibrate, description, fingerprint, make_plant

__all__ = [
    "CHANNELS",
    "DEFAULT_FITTED",
    "FIT_PARAMETERS",
    "STAGES",
    "CalibrationResult",
    "PredictionError",
    "evaluate",
    "make_windows",
    "steady_state_guess",
    "KINDS",
    "ManoeuvreLog",
    "ManoeuvreSpec",
    "default_manoeuvres",
    "run_all",
    "run_manoeuvre",
    "calibrate",
    "description",
    "fingerprint",
    "make_plant",
]
