"""The parameters of the ``enhanced_calibrated`` internal model.

:func:`calibrated_params` answers "what does a controller with the
calibrated enhanced model believe about this car on this plant":

* plant ``"model"``: the model plant *is* the enhanced model with the
  preset, so its calibration is the preset itself and this returns the
  preset unchanged (no fit is run).  ``tests/calibration`` checks the claim:
  fitting against ``ModelPlant`` from a perturbed start recovers the preset.
* plant ``"mujoco"``: the file shipped with the package,
  ``forceinv/presets/calibrated/<preset>_mujoco.toml`` (written by
  ``forceinv calibrate --plant mujoco --preset <preset> --out ...``), when
  its fingerprint matches the current preset, MuJoCo model and calibration
  recipe.  Otherwise (a user's own preset, another tire mode, a changed
  preset) the calibration comes from the cache, TOML files under
  ``$FORCEINV_CACHE`` (default ``$XDG_CACHE_HOME/forceinv`` or
  ``~/.cache/forceinv``) keyed by the fingerprint.  When it is not there
  either, :func:`calibrated_params` runs the calibration once, with a
  message on stderr, and caches the result (a file lock keeps parallel sweep
  workers from calibrating the same car twice); with ``calibrate=False``, as
  the internal-model resolver (:mod:`forceinv.internal_model`) and so every
  run asks, it raises a :class:`~forceinv.errors.ParameterError` instead
  whose message gives the ``forceinv calibrate`` command that writes the
  missing file.  Results are also memoised per process.
"""

from __future__ import annotations

import os
import sys
import tempfile
from importlib import resources
from pathlib import Path

from forceinv import params as parameters
from forceinv.errors import ParameterError
from forceinv.params import VehicleParams

CACHE_ENV = "FORCEINV_CACHE"
_MEMO: dict = {}


def cache_dir() -> Path:
    """Where calibrations that are not shipped are cached."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "forceinv"


def shipped_path(preset_name: str, plant: str = "mujoco", tire: str = "contact"):
    """The shipped calibration file for a shipped preset (a Traversable), or None."""
    suffix = "" if tire == "contact" else f"_{tire}"
    entry = (
        resources.files("forceinv")
        / "presets"
        / "calibrated"
        / f"{preset_name}_{plant}{suffix}.toml"
    )
    return entry if entry.is_file() else None


def _read(text: str, source: str) -> tuple[VehicleParams, str]:
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not a valid TOML file ({exc})") from None
    return parameters.from_dict(data, source=source), str(data.get("description", ""))


def _warn(message: str) -> None:
    print(f"forceinv: {message}", file=sys.stderr)


def _calibrate(preset: VehicleParams, preset_name: str, tire: str, plant_mu: float):
    """Run the calibration (a seam for tests): returns (params, description)."""
    from forceinv.calibration import pipeline

    result = pipeline.calibrate(preset, "mujoco", tire, plant_mu,
                                progress=lambda message: _warn(f"calibration: {message}"))
    return result.params, pipeline.description(result, preset_name)


def _write_atomically(params: VehicleParams, path: Path, description: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    os.close(handle)
    try:
        parameters.save(params, temporary, description=description)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


class _FileLock:
    """An exclusive lock on ``path`` (POSIX flock; a no-op where fcntl is missing)."""

    def __init__(self, path: Path):
        self.path, self.handle = path, None

    def __enter__(self):
        if self.handle is not None:  # already held
            return self
        try:
            import fcntl
        except ImportError:  # Windows: no lock, at worst two workers calibrate the same car
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.handle = open(self.path, "a")
        fcntl.flock(self.handle, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        if self.handle is not None:
            import fcntl
            fcntl.flock(self.handle, fcntl.LOCK_UN)
            self.handle.close()
        return False


def calibrated_params(preset, plant: str, *, tire: str = "contact",
                      plant_mu: float | None = None, calibrate: bool = True) -> VehicleParams:
    """Parameters of the ``enhanced_calibrated`` internal model for ``preset`` on ``plant``.

    See the module docstring for where the values come from.

    Parameters
    ----------
    preset : str, pathlib.Path or VehicleParams
        A preset name, a TOML parameter file or the parameters themselves.
    plant : {"model", "mujoco"}
        The plant the calibration is for.
    tire, plant_mu
        The MuJoCo plant's tire mode and friction (default: contact tires,
        mu 1.0, as the benchmark's plant).
    calibrate : bool
        Run (and cache) the calibration when neither a shipped nor a cached
        one matches (default); ``False`` raises instead.

    Returns
    -------
    VehicleParams

    Raises
    ------
    ParameterError
        With ``calibrate=False``, when the calibration does not exist yet
        (the message gives the ``forceinv calibrate`` command).
    ValueError
        An unknown plant, tire mode or preset, or a bad ``plant_mu``.
    """
    from forceinv.calibration import pipeline

    mujoco = plant == "mujoco"
    plant, tire, plant_mu, dt = pipeline.check_settings(plant, tire if mujoco else None,
                                                        plant_mu if mujoco else None)
    base = parameters.resolve(preset)
    if plant == "model":
        return base
    key = (base.name if isinstance(preset, VehicleParams) else str(preset), base, tire, plant_mu)
    if key in _MEMO:
        return _MEMO[key]
    expected = pipeline.fingerprint(base, plant, tire, plant_mu, dt)
    presets = parameters.preset_names()
    # Parameters given as values find the shipped file by their name; the fingerprint
    # decides whether it is theirs (a changed copy of a preset silently is not).
    by_value = isinstance(preset, VehicleParams)
    shipped_name = base.name if by_value else str(preset)
    name = shipped_name if shipped_name in presets else base.name
    result = None
    entry = shipped_path(name, plant, tire) if shipped_name in presets else None
    if entry is not None:
        shipped, text = _read(entry.read_text(), f"shipped calibration {entry.name}")
        if pipeline.stored_fingerprint(text) == expected:
            result = shipped
        elif not by_value:
            action = "recalibrating" if calibrate else "looking for a cached calibration"
            _warn(f"the shipped calibration {entry.name} was made for other preset values, MuJoCo "
                  f"model or calibration recipe; {action} (regenerate it with: "
                  f"forceinv calibrate --plant mujoco --preset {name} --out "
                  f"src/forceinv/presets/calibrated/{entry.name})")
    if result is None:
        result = _cached_or_calibrate(base, name, tire, plant_mu, expected, calibrate)
    _MEMO[key] = result
    return result


def cache_path(name: str, tire: str, fingerprint: str) -> Path:
    """Where the cached MuJoCo calibration of ``name`` with ``tire`` and ``fingerprint`` lives."""
    return cache_dir() / "calibrated" / f"{name}_mujoco_{tire}_{fingerprint}.toml"


def _missing(path: Path, name: str, tire: str, plant_mu: float) -> ParameterError:
    command = f"forceinv calibrate --plant mujoco --preset {name}"
    if tire != "contact":
        command += f" --tire {tire}"
    if plant_mu != 1.0:
        command += f" --plant-mu {plant_mu:g}"
    return ParameterError(f"no calibration of preset {name} for MuJoCo (tire={tire}, "
                          f"mu={plant_mu:g}) yet; make it first (about a minute) with: "
                          f"{command} --out {path}")


def _cached_or_calibrate(base: VehicleParams, name: str, tire: str, plant_mu: float,
                         expected: str, calibrate: bool = True) -> VehicleParams:
    path = cache_path(name, tire, expected)

    def cached():
        if path.is_file():
            try:
                params, _ = _read(path.read_text(), str(path))
                return params
            except ValueError as exc:
                _warn(f"ignoring a broken cached calibration: {exc}")
        return None

    found = cached()
    if found is not None:
        return found
    if not calibrate:
        raise _missing(path, name, tire, plant_mu)
    lock = _FileLock(path.with_suffix(".lock"))
    try:
        lock.__enter__()
    except OSError as exc:
        _warn(
            f"cannot use the calibration cache {path.parent} ({exc}); calibrating without caching"
        )
        return _calibrate(base, name, tire, plant_mu)[0]
    with lock:
        found = cached()  # another process may have finished while this one waited
        if found is not None:
            return found
        _warn(f"no calibration of preset {name} for MuJoCo (tire={tire}, mu={plant_mu:g}) yet: "
              f"calibrating once (about a minute), cached at {path}")
        params, description = _calibrate(base, name, tire, plant_mu)
        try:
            _write_atomically(params, path, description)
        except OSError as exc:
            _warn(f"could not cache the calibration at {path} ({exc})")
        return params


def clear_memo() -> None:
    """Forget the per-process results (tests)."""
    _MEMO.clear()


__all__ = ["calibrated_params", "cache_dir", "cache_path", "shipped_path", "clear_memo",
           "CACHE_ENV"]
