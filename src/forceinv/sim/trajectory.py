"""The log of one closed-loop run, with CSV and parquet export."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from forceinv.files import atomic_write

COLUMNS = ("time", "x", "y", "yaw", "v_x", "v_y", "yaw_rate", "steer", "roll",
           "steer_command", "drive_force", "ref_index", "progress", "cte", "heading_error",
           "speed_ref")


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

    def to_parquet(self, file) -> FilePath:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:  # pragma: no cover - pyarrow is a dependency
            raise ValueError("parquet export needs pyarrow (pip install pyarrow)") from exc
        file = FilePath(file)
        table = pa.table({c: self.columns[c] for c in COLUMNS})
        with atomic_write(file, "wb") as handle:
            pq.write_table(table, handle)
        return file

    @classmethod
    def from_csv(cls, file) -> Trajectory:
        data = np.loadtxt(file, delimiter=",", skiprows=1, ndmin=2)
        return cls(columns={c: data[:, i] for i, c in enumerate(COLUMNS)})
