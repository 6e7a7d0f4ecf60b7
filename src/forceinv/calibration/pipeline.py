"""Calibration end to end: plant -> manoeuvres -> fit -> parameter file.

:func:`calibrate` runs the default training and held-out manoeuvres on a
plant built from a preset and fits the enhanced model
(:func:`forceinv.calibration.fit.fit`).  :func:`fingerprint` identifies
what a calibration was computed from (the preset's values, the plant and
its settings, the MuJoCo model text, the calibration recipe version), so a
stored result can be checked against the current code and presets;
:func:`description` is the provenance text written into the parameter file.
"""

from __future__ import annotations

import hashlib
import json
import math
import re

from forceinv import params as parameters
from forceinv.calibration.fit import DEFAULT_FITTED, CalibrationResult
from forceinv.calibration.fit import fit as fit_model
from forceinv.calibration.manoeuvres import default_manoeuvres, run_all, run_manoeuvre
from forceinv.errors import OptionError
from forceinv.params import VehicleParams
from forceinv.vehicle import enhanced

PLANTS = ("mujoco", "model")
TIRES = ("contact", "calibrated")
DEFAULT_PLANT_MU = 1.0
"""MuJoCo ground friction used for calibration (as the benchmark's plant, thesis sec. 8.7)."""
DEFAULT_DT = 0.004
CALIBRATION_VERSION = 1
"""Bump when the manoeuvres or the fit change, so stored calibrations are recomputed."""
_FINGERPRINT = re.compile(r"fingerprint ([0-9a-f]{16})")


def check_settings(plant: str, tire: str | None, plant_mu: float | None, dt: float = DEFAULT_DT):
    """Validated (plant, tire, plant_mu, dt); a clear ValueError for bad input."""
    if plant not in PLANTS:
        raise OptionError(f"unknown plant {plant!r}; choose one of {', '.join(PLANTS)}")
    if plant == "model":
        if tire is not None:
            raise OptionError(f"tire={tire!r} applies only to the mujoco plant (the model plant "
                             "is the enhanced model itself)")
        if plant_mu is not None:
            raise OptionError("plant_mu applies only to the mujoco plant (the model plant uses the "
                             "preset's mu)")
        tire, plant_mu = None, None
    else:
        tire = "contact" if tire is None else tire
        if tire not in TIRES:
            raise OptionError(f"unknown tire mode {tire!r}; choose one of {', '.join(TIRES)}")
        plant_mu = DEFAULT_PLANT_MU if plant_mu is None else plant_mu
        if isinstance(plant_mu, bool) or not isinstance(plant_mu, (int, float)) \
                or not (math.isfinite(plant_mu) and 0 < plant_mu <= 3):
            raise OptionError(f"invalid plant_mu={plant_mu!r}: must be a number in (0, 3]")
        plant_mu = float(plant_mu)
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise OptionError(f"invalid dt={dt!r}: must be > 0 s")
    return plant, tire, plant_mu, float(dt)


def make_plant(plant: str, preset: VehicleParams, tire: str | None = None,
               plant_mu: float | None = None, dt: float = DEFAULT_DT):
    """The plant a calibration runs on: ``MujocoPlant`` or ``ModelPlant`` (enhanced, no noise)."""
    plant, tire, plant_mu, dt = check_settings(plant, tire, plant_mu, dt)
    if plant == "mujoco":
        from forceinv.plants.mujoco import MujocoPlant
        return MujocoPlant(preset, mu=plant_mu, dt=dt, tire=tire)
    from forceinv.plants import ModelPlant
    return ModelPlant(preset, dt=dt)


def plant_label(plant: str, tire: str | None = None, plant_mu: float | None = None,
                dt: float = DEFAULT_DT) -> str:
    plant, tire, plant_mu, dt = check_settings(plant, tire, plant_mu, dt)
    if plant == "mujoco":
        return f"MujocoPlant(tire={tire}, mu={plant_mu:g}, dt={dt:g} s)"
    return f"ModelPlant(enhanced, dt={dt:g} s)"


def fingerprint(preset: VehicleParams, plant: str, tire: str | None = None,
                plant_mu: float | None = None, dt: float = DEFAULT_DT) -> str:
    """16 hex digits naming everything a calibration result depends on."""
    plant, tire, plant_mu, dt = check_settings(plant, tire, plant_mu, dt)
    data = preset.to_dict()
    data.pop("name", None)
    # The brake channels change nothing the calibration manoeuvres (brake = handbrake = 0) see.
    for name in parameters.ACTUATION_FIELDS:
        data["vehicle"].pop(name, None)
    source = {"preset": data, "plant": plant, "tire": tire, "plant_mu": plant_mu, "dt": dt,
              "version": CALIBRATION_VERSION}
    if plant == "mujoco":
        unnamed = preset.replace(name="calibration")  # the MJCF carries the name; values matter
        xml = make_plant(plant, unnamed, tire, plant_mu, dt).xml
        source["mjcf"] = hashlib.sha256(xml.encode()).hexdigest()
    text = json.dumps(source, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stored_fingerprint(description: str) -> str | None:
    """The fingerprint written into a calibrated parameter file's description, if any."""
    match = _FINGERPRINT.search(description or "")
    return match.group(1) if match else None


def calibrate(preset: str | VehicleParams, plant: str = "mujoco", tire: str | None = None,
              plant_mu: float | None = None, *, reduced: bool = False, dt: float = DEFAULT_DT,
              fitted=DEFAULT_FITTED, staged: bool = True, initial=None,
              progress=None) -> CalibrationResult:
    """Run the default manoeuvres on the plant and fit the enhanced model.

    ``preset`` is a preset name, a TOML path or parameters.  ``progress`` is
    an optional callable taking a message (e.g. print to stderr); when it is
    given, the manoeuvres' simulated time is also reported on stderr by a
    :class:`~forceinv.progress.Progress` line (silenced by
    :func:`forceinv.progress.set_quiet`).
    """
    base = parameters.resolve(preset)
    plant, tire, plant_mu, dt = check_settings(plant, tire, plant_mu, dt)
    say = progress or (lambda message: None)
    system = make_plant(plant, base, tire, plant_mu, dt)
    train_specs = default_manoeuvres(base, "train", reduced)
    heldout_specs = default_manoeuvres(base, "heldout", reduced)
    say(f"running {len(train_specs)} training and {len(heldout_specs)} held-out manoeuvres "
        f"({sum(s.duration for s in train_specs + heldout_specs):.0f} s simulated) on "
        f"{plant_label(plant, tire, plant_mu, dt)}")
    if progress is None:
        train = run_all(system, base, train_specs, dt)
        heldout = run_all(system, base, heldout_specs, dt)
    else:
        train, heldout = _run_counted(system, base, train_specs, heldout_specs, dt)
    say("fitting the enhanced model")
    result = fit_model(train, base, heldout, fitted=fitted, staged=staged, initial=initial,
                         config=enhanced.DEFAULT_CONFIG)
    result.plant = plant_label(plant, tire, plant_mu, dt)
    result.fingerprint = fingerprint(base, plant, tire, plant_mu, dt)
    result.settings = {"plant": plant, "tire": tire, "plant_mu": plant_mu, "dt": dt,
                       "reduced": reduced, "staged": staged}
    result.train_logs, result.heldout_logs = train, heldout
    result.params = result.params.replace(name=f"{base.name}_{plant}_calibrated")
    return result


def _run_counted(system, base: VehicleParams, train_specs, heldout_specs, dt: float):
    """:func:`run_all` on both manoeuvre sets, counting their simulated seconds on a
    :class:`~forceinv.progress.Progress` line."""
    from forceinv.progress import Progress

    total = sum(spec.duration for spec in train_specs + heldout_specs)
    logs: dict[str, list] = {"train": [], "heldout": []}
    with Progress(total, "calibrate: manoeuvres", unit="s") as bar:
        for part, specs in (("train", train_specs), ("heldout", heldout_specs)):
            for spec in specs:
                logs[part].append(run_manoeuvre(system, base, spec, dt))
                bar.update(spec.duration, note=f"{part} {spec.kind}")
    return logs["train"], logs["heldout"]


def command_line(result: CalibrationResult, preset_name: str, out: str = "FILE.toml") -> str:
    s = result.settings
    parts = ["forceinv calibrate", f"--plant {s['plant']}", f"--preset {preset_name}"]
    if s["plant"] == "mujoco":
        parts.append(f"--tire {s['tire']}")
        if s["plant_mu"] != DEFAULT_PLANT_MU:
            parts.append(f"--plant-mu {s['plant_mu']:g}")
    if s.get("reduced"):
        parts.append("--reduced")
    parts.append(f"--out {out}")
    return " ".join(parts)


def description(result: CalibrationResult, preset_name: str, out: str = "FILE.toml") -> str:
    """Date-free provenance for the parameter file."""
    config = result.config
    fitted = ", ".join(result.fitted)
    text = (
        f"Enhanced-model ({config.tire} tires) parameters calibrated against {result.plant} "
        f"for preset {preset_name} [fingerprint {result.fingerprint}, "
        f"recipe v{CALIBRATION_VERSION}]. "
        f"Fitted by {'staged' if result.settings.get('staged', True) else 'joint'} bounded least "
        f"squares on {result.fit_horizon:.2f} s simulation windows: {fitted}; every other value "
        f"is the preset's. Prediction error over {result.eval_horizon:.2f} s windows, normalised "
        f"(1 = predict no change), preset -> calibrated: training "
        f"{result.train_before.normalized:.3f} -> {result.train_after.normalized:.3f}"
    )
    if result.heldout_after is not None:
        text += (
            f", held-out {result.heldout_before.normalized:.3f} -> "
            f"{result.heldout_after.normalized:.3f}"
        )
    text += f". Generated by: {command_line(result, preset_name, out)}"
    return text


__all__ = [
    "PLANTS",
    "TIRES",
    "DEFAULT_PLANT_MU",
    "CALIBRATION_VERSION",
    "check_settings",
    "make_plant",
    "plant_label",
    "fingerprint",
    "stored_fingerprint",
    "calibrate",
    "command_line",
    "description",
]
