"""The log of one closed-loop run, with CSV export and a parquet file that keeps everything.

The parquet file (:meth:`Trajectory.to_parquet`, read back by
:meth:`Trajectory.from_parquet`) holds, one row per control step:

* the :data:`COLUMNS` of the CSV (float64), then any further columns of the log;
* ``step_wall_time``: the wall time of the ``controller.step`` call [s];
* the controller's ``info`` diagnostics, flattened (:func:`flatten_info`) into
  columns named ``info.<key>`` (a nested dict gives ``info.<key>.<subkey>``):
  a key whose values are all bools is a bool column, one whose values are
  numbers (bools among them as 0 / 1) a float64 column, anything else a string
  column; a step without the key holds null there (a NaN the controller wrote
  stays NaN);
* key-value metadata (:data:`METADATA_KEYS` and whatever the writer adds, such
  as the run's controller, path, preset, plant, mode and command line).
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from forceinv.errors import ForceinvError
from forceinv.files import atomic_write

COLUMNS = ("time", "x", "y", "yaw", "v_x", "v_y", "yaw_rate", "steer", "roll",
           "steer_command", "drive_force", "ref_index", "progress", "cte", "heading_error",
           "speed_ref")
STEP_TIME_COLUMN = "step_wall_time"
"""Parquet column of :attr:`Trajectory.step_times` [s]."""
INFO_PREFIX = "info."
"""Parquet columns of the controller diagnostics are ``INFO_PREFIX + key``."""
METADATA_KEYS = ("forceinv_version", "controller", "path_name", "completed", "diverged",
                 "stop_reason")
"""Metadata every trajectory parquet file carries (``completed``, ``diverged`` as
``true`` / ``false``)."""


class TrajectoryFileError(ForceinvError, ValueError):
    """A file that is not a forceinv trajectory (missing columns, unreadable parquet)."""


def flatten_info(info: dict, prefix: str = "") -> dict:
    """One step's diagnostics as a flat dict: nested dicts become ``outer.inner`` keys.

    Parameters
    ----------
    info : dict
        The ``info`` dict of one ``controller.step`` call.
    prefix : str, default ""
        Put before every key (the parquet file uses :data:`INFO_PREFIX`).

    Returns
    -------
    dict
        ``{prefix + dotted key: value}`` for every leaf value.
    """
    flat: dict = {}
    for key, value in info.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_info(value, name + "."))
        else:
            flat[name] = value
    return flat


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, str)


def _info_arrays(info: list[dict]):
    """Flattened info columns as pyarrow arrays (bool / float64 / string, null where missing)."""
    import pyarrow as pa

    flat = [flatten_info(step, INFO_PREFIX) for step in info]
    names = list(dict.fromkeys(name for step in flat for name in step))
    arrays = {}
    for name in names:
        values = [step.get(name) for step in flat]
        present = [v for v in values if v is not None]
        if present and all(_is_bool(v) for v in present):
            arrays[name] = pa.array([None if v is None else bool(v) for v in values], pa.bool_())
        elif all(_is_number(v) for v in present):
            arrays[name] = pa.array([None if v is None else float(v) for v in values],
                                    pa.float64())
        else:
            arrays[name] = pa.array([None if v is None else str(v) for v in values], pa.string())
    return arrays


def _unflatten(flat: dict) -> dict:
    """Inverse of :func:`flatten_info` (keys without the prefix)."""
    nested: dict = {}
    for key, value in flat.items():
        *outer, leaf = key.split(".")
        target = nested
        for part in outer:
            target = target.setdefault(part, {})
        target[leaf] = value
    return nested


def _metadata_text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


@dataclass
class Trajectory:
    """Per-step arrays of a rollout (one row per control step).

    ``cte`` is signed (positive = left of the path) and measured from the
    centre of gravity to the path the rollout was given; ``info`` keeps each
    step's controller diagnostics.
    """

    columns: dict[str, np.ndarray]
    info: list[dict] = field(default_factory=list)
    step_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Wall time of each ``controller.step`` call [s] (compute cost per step)."""
    path_name: str = ""
    controller: str = ""
    completed: bool = False
    diverged: bool = False
    stop_reason: str = ""
    metadata: dict = field(default_factory=dict)
    """Further key-value text about the run (what a parquet file's metadata held beyond
    :data:`METADATA_KEYS`)."""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["time"])

    @property
    def duration(self) -> float:
        t = self.columns["time"]
        return float(t[-1] - t[0]) if len(t) else 0.0

    def info_series(self, key: str, default=np.nan) -> np.ndarray:
        """One diagnostic from every step's info dict (``default`` where missing)."""
        return np.array([float(step.get(key, default)) for step in self.info])

    def downsampled(self, every: int) -> Trajectory:
        """Every ``every``-th row (for compact storage); metadata is kept."""
        columns = {c: v[::every] for c, v in self.columns.items()}
        return Trajectory(
            columns=columns,
            info=self.info[::every],
            step_times=self.step_times[::every],
            path_name=self.path_name,
            controller=self.controller,
            completed=self.completed,
            diverged=self.diverged,
            stop_reason=self.stop_reason,
            metadata=dict(self.metadata),
        )

    def to_csv(self, file) -> FilePath:
        """Write the columns as CSV, atomically (complete or not at all:
        :func:`forceinv.files.atomic_write`)."""
        file = FilePath(file)
        data = np.column_stack([self.columns[c] for c in COLUMNS])
        with atomic_write(file, "w", newline="") as handle:
            np.savetxt(handle, data, delimiter=",", header=",".join(COLUMNS), comments="",
                       fmt="%.9g")
        return file

    def to_parquet(self, file, metadata: dict | None = None) -> FilePath:
        """Write everything the log holds as a parquet file, atomically.

        Parameters
        ----------
        file : str or pathlib.Path
            The destination (complete or absent: :func:`forceinv.files.atomic_write`).
        metadata : dict, optional
            Key-value metadata added to the file's (strings as they are, other values as
            JSON); it may replace the trajectory's own :data:`METADATA_KEYS`, except
            ``completed``, ``diverged`` and ``stop_reason``.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        ValueError
            When ``info`` or ``step_times`` is neither empty nor one entry per row.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        from forceinv import __version__

        file = FilePath(file)
        rows = len(self)
        for name, values in (("info", self.info), ("step_times", self.step_times)):
            if len(values) not in (0, rows):
                raise ValueError(f"trajectory {name} has {len(values)} entries for {rows} rows")
        names = list(COLUMNS) + [c for c in self.columns if c not in COLUMNS]
        data = {c: pa.array(np.asarray(self.columns[c], float), pa.float64()) for c in names}
        if len(self.step_times):
            data[STEP_TIME_COLUMN] = pa.array(np.asarray(self.step_times, float), pa.float64())
        data.update(_info_arrays(self.info))
        text = {k: _metadata_text(v) for k, v in self.metadata.items()}
        text.update({"forceinv_version": __version__, "controller": self.controller,
                     "path_name": self.path_name})
        text.update({k: _metadata_text(v) for k, v in (metadata or {}).items()})
        text.update({"completed": _metadata_text(bool(self.completed)),
                     "diverged": _metadata_text(bool(self.diverged)),
                     "stop_reason": self.stop_reason})
        table = pa.table(data).replace_schema_metadata(text)
        with atomic_write(file, "wb") as handle:
            pq.write_table(table, handle)
        return file

    @classmethod
    def from_parquet(cls, file) -> Trajectory:
        """Load a trajectory written by :meth:`to_parquet` (columns, diagnostics, metadata).

        Parameters
        ----------
        file : str or pathlib.Path
            A parquet file written by :meth:`to_parquet`.

        Returns
        -------
        Trajectory
            Its :data:`COLUMNS` and further columns, ``step_times``, ``info`` (one dict per
            row without the keys that step did not have, nested dicts rebuilt, floats as
            float, bools as bool, strings as str), ``controller``, ``path_name``,
            ``completed``, ``diverged``, ``stop_reason`` and the other metadata in
            ``metadata``.

        Raises
        ------
        TrajectoryFileError
            When the file is not parquet or lacks a column of :data:`COLUMNS`.
        FileNotFoundError
            When there is no such file.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        file = FilePath(file)
        if not file.is_file():
            raise FileNotFoundError(f"no trajectory file {file}")
        try:
            table = pq.read_table(file)
        except pa.ArrowException as exc:
            raise TrajectoryFileError(f"{file}: not a parquet file ({exc})") from None
        missing = [c for c in COLUMNS if c not in table.column_names]
        if missing:
            raise TrajectoryFileError(f"{file}: not a forceinv trajectory (missing columns "
                                      f"{', '.join(missing)})")
        columns, info_columns, step_times = {}, {}, np.zeros(0)
        for name in table.column_names:
            column = table.column(name)
            if name.startswith(INFO_PREFIX):
                info_columns[name[len(INFO_PREFIX):]] = column.to_pylist()
            elif name == STEP_TIME_COLUMN:
                step_times = column.to_numpy(zero_copy_only=False).astype(float)
            else:
                columns[name] = column.to_numpy(zero_copy_only=False).astype(float)
        info = [_unflatten({key: values[row] for key, values in info_columns.items()
                            if values[row] is not None})
                for row in range(table.num_rows)] if info_columns else []
        text = {key.decode(): value.decode()
                for key, value in (table.schema.metadata or {}).items()}

        def flag(name: str) -> bool:
            return text.pop(name, "false") == "true"

        return cls(columns=columns, info=info, step_times=step_times,
                   path_name=text.pop("path_name", ""), controller=text.pop("controller", ""),
                   completed=flag("completed"), diverged=flag("diverged"),
                   stop_reason=text.pop("stop_reason", ""), metadata=text)

    @classmethod
    def from_csv(cls, file) -> Trajectory:
        data = np.loadtxt(file, delimiter=",", skiprows=1, ndmin=2)
        return cls(columns={c: data[:, i] for i, c in enumerate(COLUMNS)})
