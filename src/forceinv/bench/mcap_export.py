"""`forceinv export-mcap RUN_DIR`: a run's log as an MCAP file for Foxglove and other viewers.

Reads ``RUN_DIR/trajectory.parquet`` (written by ``forceinv run``, see
:mod:`forceinv.sim.trajectory`) and ``RUN_DIR/metrics.json`` when present, and
writes ``RUN_DIR/run.mcap`` (or ``--out FILE``) with the ``mcap`` package
(``pip install 'forceinv[mcap]'``).  Messages are JSON, each channel has a JSON
schema naming every field with its unit, and the log time of a message is the
simulated time of its control step in nanoseconds (the run starts at 0):

=========== =============================================================
topic       fields (besides ``time``, the simulated time [s])
=========== =============================================================
/pose       ``x``, ``y`` [m], ``yaw``, ``roll`` [rad] (ISO 8855)
/velocity   ``v_x``, ``v_y`` [m/s], ``yaw_rate`` [rad/s] (body frame)
/command    ``steer_command`` [rad], ``drive_force`` [N], ``steer`` [rad]
            (the measured road-wheel angle)
/tracking   ``cte`` [m], ``heading_error`` [rad], ``speed_ref`` [m/s],
            ``progress`` [m], ``ref_index``
/controller the controller's per-step ``info`` (nested keys as nested
            objects; a key the step did not have is left out, NaN is null)
            and ``step_wall_time`` [s]
/metrics    one message at the last step: the run's ``metrics.json``
=========== =============================================================

The parquet file's metadata (controller, path, preset, plant, mode, forceinv
version, command line) becomes an MCAP metadata record named ``forceinv``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from forceinv.errors import ForceinvError
from forceinv.files import atomic_write
from forceinv.sim.trajectory import INFO_PREFIX, STEP_TIME_COLUMN, Trajectory, TrajectoryFileError

TRAJECTORY_FILE = "trajectory.parquet"
METRICS_FILE = "metrics.json"
DEFAULT_OUT = "run.mcap"
SCHEMA_PREFIX = "forceinv."
"""Schemas are named ``forceinv.<Group>`` (e.g. ``forceinv.Pose``)."""

SIGNAL_GROUPS = {
    "/pose": ("Pose", ("x", "y", "yaw", "roll")),
    "/velocity": ("Velocity", ("v_x", "v_y", "yaw_rate")),
    "/command": ("Command", ("steer_command", "drive_force", "steer")),
    "/tracking": ("Tracking", ("cte", "heading_error", "speed_ref", "progress", "ref_index")),
}
"""Topic -> (schema name, trajectory columns) of the per-step signal channels."""

DESCRIPTIONS = {
    "time": "simulated time [s]",
    "x": "CG position, x [m]",
    "y": "CG position, y [m]",
    "yaw": "yaw angle, counter-clockwise positive [rad]",
    "roll": "roll angle [rad]",
    "v_x": "longitudinal body velocity [m/s]",
    "v_y": "lateral body velocity, positive left [m/s]",
    "yaw_rate": "yaw rate, counter-clockwise positive [rad/s]",
    "steer_command": "road-wheel steer command, positive left [rad]",
    "drive_force": "drive force command [N]",
    "steer": "measured road-wheel steer angle [rad]",
    "cte": "signed cross-track error to the tracked path, positive left [m]",
    "heading_error": "vehicle heading minus path heading [rad]",
    "speed_ref": "reference speed at the projection on the tracked path [m/s]",
    "progress": "arc length travelled along the tracked path since the start [m]",
    "ref_index": "index of the path sample starting the matched segment",
    STEP_TIME_COLUMN: "wall time of the controller step [s]",
}


class MissingDependencyError(ForceinvError, ImportError):
    """An optional package a command needs is not installed (the message names the extra)."""


def _mcap_writer():
    try:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap.writer import Writer
    except ImportError:
        raise MissingDependencyError(
            "forceinv export-mcap needs the mcap package: pip install 'forceinv[mcap]'"
        ) from None
    return Writer, MessageEncoding, SchemaEncoding


def _json_value(value):
    """A value as JSON can hold it: NaN and infinities become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _nanoseconds(seconds: float) -> int:
    return max(0, int(round(seconds * 1e9)))


def _number(description: str) -> dict:
    return {"type": ["number", "null"], "description": description}


def _group_schema(title: str, names) -> dict:
    properties = {"time": {"type": "number", "description": DESCRIPTIONS["time"]}}
    properties.update({name: _number(DESCRIPTIONS[name]) for name in names})
    return {"title": SCHEMA_PREFIX + title, "type": "object", "properties": properties,
            "required": ["time", *names]}


ARROW_TO_JSON = {"bool": "boolean", "double": "number", "string": "string",
                 "large_string": "string"}


def _controller_schema(file: Path) -> dict:
    """The JSON schema of /controller from the parquet file's info columns and their types."""
    import pyarrow.parquet as pq

    properties: dict = {"time": {"type": "number", "description": DESCRIPTIONS["time"]}}
    for field in pq.read_schema(file):
        if field.name == STEP_TIME_COLUMN:
            properties[field.name] = _number(DESCRIPTIONS[STEP_TIME_COLUMN])
        if not field.name.startswith(INFO_PREFIX):
            continue
        *outer, leaf = field.name[len(INFO_PREFIX):].split(".")
        target = properties
        for part in outer:
            target = target.setdefault(part, {"type": "object", "properties": {}})["properties"]
        kind = ARROW_TO_JSON.get(str(field.type), "string")
        target[leaf] = {"type": [kind, "null"], "description": f"controller info {kind}"}
    return {"title": SCHEMA_PREFIX + "Controller", "type": "object", "properties": properties,
            "required": ["time"]}


def _clean(value):
    """Nested info with NaN as null."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    return _json_value(value)


def _metrics_schema(metrics: dict) -> dict:
    properties = {}
    for key, value in metrics.items():
        if isinstance(value, bool):
            properties[key] = {"type": "boolean"}
        elif isinstance(value, (int, float)):
            properties[key] = {"type": ["number", "null"]}
        elif isinstance(value, str):
            properties[key] = {"type": "string"}
        else:  # null in metrics.json: a NaN number
            properties[key] = {"type": ["number", "string", "boolean", "null"]}
    return {"title": SCHEMA_PREFIX + "Metrics", "type": "object", "properties": properties}


def export_mcap(run_dir, out=None) -> Path:
    """Write the MCAP file of a ``forceinv run`` output folder.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        The folder holding ``trajectory.parquet`` (and, optionally, ``metrics.json``).
    out : str or pathlib.Path, optional
        The MCAP file to write (default ``run_dir/run.mcap``); written atomically.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    MissingDependencyError
        When the ``mcap`` package is not installed.
    TrajectoryFileError
        When ``run_dir`` holds no ``trajectory.parquet`` or it is not a forceinv trajectory.
    OSError
        When ``metrics.json`` is unreadable or the output cannot be written.
    """
    from forceinv import __version__

    Writer, MessageEncoding, SchemaEncoding = _mcap_writer()
    run_dir = Path(run_dir)
    source = run_dir / TRAJECTORY_FILE
    if not source.is_file():
        where = "is not a folder" if not run_dir.is_dir() else f"has no {TRAJECTORY_FILE}"
        raise TrajectoryFileError(f"{run_dir} {where}: export-mcap reads the "
                                  f"{TRAJECTORY_FILE} that forceinv run writes")
    trajectory = Trajectory.from_parquet(source)
    metrics = None
    if (run_dir / METRICS_FILE).is_file():
        try:
            metrics = json.loads((run_dir / METRICS_FILE).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise TrajectoryFileError(f"{run_dir / METRICS_FILE}: not JSON ({exc})") from None
    out = Path(out) if out is not None else run_dir / DEFAULT_OUT
    times = trajectory["time"]
    log_times = [_nanoseconds(t) for t in times]
    with atomic_write(out, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="", library=f"forceinv {__version__}")

        def channel(topic: str, schema: dict) -> int:
            schema_id = writer.register_schema(name=schema["title"],
                                               encoding=SchemaEncoding.JSONSchema,
                                               data=json.dumps(schema).encode())
            return writer.register_channel(topic=topic, message_encoding=MessageEncoding.JSON,
                                           schema_id=schema_id)

        def publish(channel_id: int, row: int, log_time: int, message: dict) -> None:
            writer.add_message(channel_id=channel_id, log_time=log_time,
                               data=json.dumps(message, allow_nan=False).encode(),
                               publish_time=log_time, sequence=row)

        for topic, (title, names) in SIGNAL_GROUPS.items():
            channel_id = channel(topic, _group_schema(title, names))
            columns = [trajectory[name] for name in names]
            for row, log_time in enumerate(log_times):
                message = {"time": float(times[row])}
                message.update({name: _json_value(float(values[row]))
                                for name, values in zip(names, columns, strict=True)})
                publish(channel_id, row, log_time, message)
        if trajectory.info or len(trajectory.step_times):
            channel_id = channel("/controller", _controller_schema(source))
            for row, log_time in enumerate(log_times):
                message = {"time": float(times[row])}
                if len(trajectory.step_times):
                    message[STEP_TIME_COLUMN] = _json_value(float(trajectory.step_times[row]))
                if trajectory.info:
                    message.update(_clean(trajectory.info[row]))
                publish(channel_id, row, log_time, message)
        if metrics is not None:
            channel_id = channel("/metrics", _metrics_schema(metrics))
            publish(channel_id, 0, log_times[-1] if log_times else 0,
                    {k: _clean(v) for k, v in metrics.items()})
        description = {"path_name": trajectory.path_name, "controller": trajectory.controller,
                       "completed": str(trajectory.completed).lower(),
                       "diverged": str(trajectory.diverged).lower(),
                       "stop_reason": trajectory.stop_reason, **trajectory.metadata}
        writer.add_metadata("forceinv", {k: str(v) for k, v in description.items()})
        writer.finish()
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                        help="a forceinv run output folder (holding trajectory.parquet)")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"the MCAP file to write (default RUN_DIR/{DEFAULT_OUT})")


def run(args) -> int:
    file = export_mcap(args.run_dir, args.out)
    print(f"wrote {file}")
    return 0


__all__ = ["MissingDependencyError", "SIGNAL_GROUPS", "export_mcap"]
