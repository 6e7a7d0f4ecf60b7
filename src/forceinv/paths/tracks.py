"""Loaders for real-circuit reference paths.

Formats:

- TUMFTM racetrack-database centre line, ``<Name>.csv``: comma separated,
  header ``# x_m,y_m,w_tr_right_m,w_tr_left_m`` (track half-widths to the
  right and left of the centre line).
- TUMFTM race line, ``<Name>_raceline.csv``: ``# x_m,y_m``.
- F1TENTH / TUM global-trajectory-optimiser race line: semicolon separated,
  ``# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2`` (optionally
  followed by ``w_tr_right_m; w_tr_left_m``), more ``#`` comment lines above.
  Its columns are checked against each other: ``psi_rad`` against the
  direction of the x,y points, ``kappa_radpm`` against d psi / ds
  (:data:`PSI_TOLERANCE`, :data:`KAPPA_TOLERANCE`).

Open or closed: TUMFTM centre and race lines are closed loops whose start point
is not repeated, but the same two- and four-column layouts also hold open
lines (a straight, a stretch of road).  ``closed=None`` (the default) decides
from the data: the line is closed when the gap from its last point back to its
first is at most :data:`CLOSING_GAP` times the median point spacing, open
otherwise; ``closed=True`` or ``False`` overrides the guess.  A line that turns
back on itself at a point (e.g. a straight line forced closed) is refused,
naming that point's line.

Every malformed file raises :class:`TrackFormatError` with one message that
names the file and the 1-based line. Paths feed the projection of sec. 6.1.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from forceinv.errors import PathError
from forceinv.paths.path import (
    DEFAULT_SPACING,
    DEFAULT_SPEED,
    MIN_SAMPLES,
    Path,
    SpeedSpec,
    first_reversal,
    reversal_message,
)

CENTERLINE_SMOOTHING = 3.0
"""Default smoothing length (m) for TUMFTM centre lines (surveyed every ~5 m):
removes the knot-to-knot curvature wiggles of an interpolating spline while the
line stays within ~0.2 m of the surveyed points on Monza."""

RACELINE_SMOOTHING = 1.0
"""Default smoothing length (m) for TUMFTM race lines, which are already optimised and smooth."""

CLOSING_GAP = 3.0
"""An x,y line (``closed=None``) is closed when its last point lies within this many median
point spacings of its first (TUMFTM loops, surveyed every ~5 m, do not repeat the start
point, so their gap is one spacing), open otherwise."""

PSI_TOLERANCE = 0.2
"""Largest difference [rad] allowed between an F1TENTH line's ``psi_rad`` (in its
convention) and the direction of its x,y points there (the mean direction of the chords to
its neighbours).  The optimiser's files agree far more closely (psi is the tangent of the
spline the points lie on); a larger difference means ``psi_rad`` does not describe them."""

KAPPA_WINDOW = 20
"""Rows over which an F1TENTH line's ``kappa_radpm`` is integrated to compare it with the
turn of its ``psi_rad`` (see :data:`KAPPA_TOLERANCE`)."""

KAPPA_TOLERANCE = (0.05, 0.2)
"""(absolute [rad], relative) difference allowed between the turn of ``psi_rad`` over
:data:`KAPPA_WINDOW` rows and the integral of ``kappa_radpm`` over them: at most
``0.05 rad + 0.2 x`` the larger of the two.  Generous: the optimiser's files agree to a
small fraction of that (kappa is d psi / ds of the same spline), while a kappa with the
wrong sign, zero on a curved line, or doubled, exceeds it within one corner."""

CENTERLINE_COLUMNS = ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m")
RACELINE_COLUMNS = ("x_m", "y_m")
F1TENTH_COLUMNS = ("s_m", "x_m", "y_m", "psi_rad", "kappa_radpm", "vx_mps", "ax_mps2")
NON_NEGATIVE_COLUMNS = ("w_tr_right_m", "w_tr_left_m", "vx_mps")


class TrackFormatError(PathError):
    """A track file that cannot be read; ``file`` and ``line`` (1-based, or None) say where."""

    def __init__(self, file, line: int | None, problem: str):
        self.file = os.fspath(file)
        self.line = line
        self.problem = problem
        where = f"{self.file}, line {line}" if line is not None else self.file
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class _Table:
    """Parsed numeric columns of a track file, with the line each row came from."""

    file: str
    header: tuple[str, ...] | None
    header_line: int | None
    columns: dict[str, np.ndarray]
    line_numbers: np.ndarray


def _read_lines(file) -> list[str]:
    try:
        with open(file, encoding="utf-8-sig") as stream:
            return stream.read().splitlines()
    except FileNotFoundError:
        raise TrackFormatError(file, None, "file not found") from None
    except IsADirectoryError:
        raise TrackFormatError(file, None, "is a directory, not a track file") from None
    except UnicodeDecodeError as error:
        raise TrackFormatError(file, None, f"not a text file ({error.reason})") from None
    except OSError as error:
        raise TrackFormatError(file, None, f"cannot be read ({error.strerror})") from None


def _split(text: str, delimiter: str) -> list[str]:
    return [field.strip() for field in text.split(delimiter)]


def _read_table(file, expected: dict[int, tuple[str, ...]] | None = None) -> _Table:
    """Parse ``#`` comments, an optional header naming the columns, and numeric rows.

    The header is the last comment line before the data that names ``x_m``.
    Without one, ``expected`` maps a column count to the column names.
    """
    lines = _read_lines(file)
    header = header_line = delimiter = None
    rows, line_numbers = [], []
    for number, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        if text.startswith("#"):
            comment = text.lstrip("#").strip()
            if not rows and "x_m" in comment:
                header_line = number
                delimiter = ";" if ";" in comment else ","
                header = tuple(_split(comment, delimiter))
            continue
        if delimiter is None:
            delimiter = ";" if ";" in text else ","
        fields = _split(text, delimiter)
        if not rows and header is None and "x_m" in fields:  # a header line without '#'
            header_line, header = number, tuple(fields)
            continue
        if header is None:
            if expected is not None and len(fields) not in expected:
                counts = " or ".join(str(count) for count in sorted(expected))
                raise TrackFormatError(
                    file,
                    number,
                    f"expected {counts} values separated by {delimiter!r}, found {len(fields)}",
                )
            header = (
                expected[len(fields)]
                if expected
                else tuple(f"column {k + 1}" for k in range(len(fields)))
            )
        if len(fields) != len(header):
            names = ", ".join(header)
            raise TrackFormatError(
                file,
                number,
                f"expected {len(header)} values ({names}) separated by {delimiter!r}, "
                f"found {len(fields)}",
            )
        row = []
        for name, field in zip(header, fields, strict=True):
            try:
                value = float(field)
            except ValueError:
                raise TrackFormatError(
                    file, number, f"{name} value {field!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise TrackFormatError(file, number, f"{name} value {field!r} is not finite")
            if name in NON_NEGATIVE_COLUMNS and value < 0.0:
                raise TrackFormatError(file, number, f"{name} value {field!r} must not be negative")
            row.append(value)
        rows.append(row)
        line_numbers.append(number)
    if not rows:
        problem = (
            "file is empty" if not any(line.strip() for line in lines) else "file has no data rows"
        )
        raise TrackFormatError(file, max(1, len(lines)), problem)
    if len(rows) < MIN_SAMPLES:
        raise TrackFormatError(
            file,
            line_numbers[-1],
            f"only {len(rows)} data rows; a path needs at least {MIN_SAMPLES}",
        )
    data = np.array(rows, dtype=np.float64)
    columns = {name: data[:, k] for k, name in enumerate(header)}
    return _Table(os.fspath(file), header, header_line, columns, np.array(line_numbers))


def _require(table: _Table, names: tuple[str, ...], kind: str) -> None:
    missing = [name for name in names if name not in table.columns]
    if missing:
        line = table.header_line if table.header_line is not None else int(table.line_numbers[0])
        raise TrackFormatError(
            table.file,
            line,
            f"{kind} needs columns {', '.join(names)}; missing {', '.join(missing)}",
        )


def _build(file, factory, *args, **kwargs) -> Path:
    """Call a Path constructor; turn a geometric ValueError into a TrackFormatError."""
    try:
        return factory(*args, **kwargs)
    except ValueError as error:
        raise TrackFormatError(file, None, f"data do not form a usable path: {error}") from None


def _default_name(file) -> str:
    return FilePath(os.fspath(file)).stem


def _returns_to_start(x: np.ndarray, y: np.ndarray, multiple: float) -> bool:
    """Whether the last point lies within ``multiple`` median point spacings of the first."""
    steps = np.hypot(np.diff(x), np.diff(y))
    gap = math.hypot(x[-1] - x[0], y[-1] - y[0])
    return gap <= multiple * float(np.median(steps))


def _check_closed(file, closed) -> bool | None:
    if closed is None or isinstance(closed, (bool, np.bool_)):
        return None if closed is None else bool(closed)
    raise TrackFormatError(file, None, f"closed must be True, False or None, got {closed!r}")


def _xy_line(file, table: _Table, closed, smoothing, speed, spacing, name, **widths) -> Path:
    """A smoothed path through the table's ``x_m, y_m`` (both TUMFTM formats), closed or
    open as ``closed`` says (None: as the data say, see :data:`CLOSING_GAP`)."""
    c = table.columns
    x, y = c["x_m"], c["y_m"]
    closed = _check_closed(file, closed)
    if closed is None:
        closed = _returns_to_start(x, y, CLOSING_GAP)
    reversal = first_reversal(x, y, closed)
    if reversal is not None:
        index, turn = reversal
        raise TrackFormatError(table.file, int(table.line_numbers[index]),
                               reversal_message("this point", x[index], y[index], turn, closed))
    path = _build(file, Path.from_waypoints, x, y, closed=closed, smoothing=smoothing,
                  spacing=spacing, name=_default_name(file) if name is None else name, **widths)
    return path.with_speed(speed)


def load_tumftm(
    file,
    smoothing: float = CENTERLINE_SMOOTHING,
    speed: SpeedSpec = DEFAULT_SPEED,
    spacing: float = DEFAULT_SPACING,
    name: str | None = None,
    closed: bool | None = None,
) -> Path:
    """Load a TUMFTM centre line with its track widths, smoothed (see
    :data:`CENTERLINE_SMOOTHING`); closed or open as the data say unless
    ``closed`` is given (see :data:`CLOSING_GAP`)."""
    table = _read_table(file, {4: CENTERLINE_COLUMNS})
    _require(table, CENTERLINE_COLUMNS, "a TUMFTM centre line")
    c = table.columns
    return _xy_line(file, table, closed, smoothing, speed, spacing, name,
                    width_left=c["w_tr_left_m"], width_right=c["w_tr_right_m"])


def load_tumftm_raceline(
    file,
    smoothing: float = RACELINE_SMOOTHING,
    speed: SpeedSpec = DEFAULT_SPEED,
    spacing: float = DEFAULT_SPACING,
    name: str | None = None,
    closed: bool | None = None,
) -> Path:
    """Load a TUMFTM race line (``x_m,y_m``); widths are unknown (None); closed or
    open as the data say unless ``closed`` is given (see :data:`CLOSING_GAP`)."""
    table = _read_table(file, {2: RACELINE_COLUMNS})
    _require(table, RACELINE_COLUMNS, "a TUMFTM race line")
    return _xy_line(file, table, closed, smoothing, speed, spacing, name)


def _f1tenth_heading(table: _Table) -> np.ndarray:
    """Heading (ISO, 0 = +x) from the file's ``psi_rad``, whichever convention it uses.

    TUM's optimiser and the original f1tenth_racetracks files measure psi from
    the +y axis ("zero is north"): heading = psi + pi/2. Later ("newconv")
    files store the heading from +x directly. Both share one header, so the
    convention is chosen by comparing both candidates with the direction of
    the chords between consecutive points; a file matching neither is rejected.
    """
    x, y, psi = table.columns["x_m"], table.columns["y_m"], table.columns["psi_rad"]
    chord_heading = np.arctan2(np.diff(y), np.diff(x))
    moving = np.hypot(np.diff(x), np.diff(y)) > 0.0
    best_offset, best_error = 0.0, math.inf
    psi_midpoint = psi[:-1] + 0.5 * ((np.diff(psi) + math.pi) % (2 * math.pi) - math.pi)
    for offset in (0.0, math.pi / 2):
        difference = chord_heading - psi_midpoint - offset
        error = np.median(np.abs((difference[moving] + math.pi) % (2 * math.pi) - math.pi))
        if error < best_error:
            best_offset, best_error = offset, error
    if not best_error < 0.2:
        raise TrackFormatError(
            table.file,
            int(table.line_numbers[0]),
            "psi_rad matches the point-to-point direction in neither convention "
            f"(0 = +x or 0 = +y; median mismatch {best_error:.2f} rad)",
        )
    _check_psi_rows(table, psi + best_offset, chord_heading, moving,
                    "0 = +x" if best_offset == 0.0 else "0 = +y")
    return psi + best_offset


def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _check_psi_rows(table: _Table, heading, chord_heading, moving, convention) -> None:
    """Every row's heading against the direction of the points there (:data:`PSI_TOLERANCE`).

    Inside the line the direction is the mean of the chords to the two neighbours; at an
    end, the chord to the neighbour turned back by half the file's own change of psi.
    """
    n = heading.size
    direction = np.full(n, np.nan)
    inner = moving[:-1] & moving[1:]
    direction[1:-1] = np.where(
        inner, chord_heading[:-1] + 0.5 * _wrap(chord_heading[1:] - chord_heading[:-1]), np.nan
    )
    if moving[0]:
        direction[0] = chord_heading[0] - 0.5 * _wrap(heading[1] - heading[0])
    if moving[-1]:
        direction[-1] = chord_heading[-1] + 0.5 * _wrap(heading[-1] - heading[-2])
    mismatch = np.abs(_wrap(heading - direction))
    bad = np.flatnonzero(mismatch > PSI_TOLERANCE)  # NaN (no direction) compares False
    if bad.size:
        k = int(bad[0])
        raise TrackFormatError(
            table.file,
            int(table.line_numbers[k]),
            f"psi_rad value {table.columns['psi_rad'][k]:.7g} ({convention}) points "
            f"{mismatch[k]:.2f} rad away from the direction of the x,y points there "
            f"(allowed {PSI_TOLERANCE:g} rad)",
        )


def _check_kappa(table: _Table, heading) -> None:
    """``kappa_radpm`` against d psi / ds, integrated over :data:`KAPPA_WINDOW` rows.

    Raises TrackFormatError for the first window that disagrees by more than
    :data:`KAPPA_TOLERANCE`, naming its first row whose kappa differs from the local
    d psi / ds (the mean over its two steps) by more than a window's share of the
    tolerance over a step.
    """
    s, kappa = table.columns["s_m"], table.columns["kappa_radpm"]
    step = np.diff(s)
    turn = _wrap(np.diff(heading))
    integral = 0.5 * (kappa[1:] + kappa[:-1]) * step
    cum_turn = np.concatenate(([0.0], np.cumsum(turn)))
    cum_integral = np.concatenate(([0.0], np.cumsum(integral)))
    absolute, relative = KAPPA_TOLERANCE
    end = np.arange(1, s.size)
    start = np.maximum(end - KAPPA_WINDOW, 0)
    window_turn = cum_turn[end] - cum_turn[start]
    window_integral = cum_integral[end] - cum_integral[start]
    allowed = absolute + relative * np.maximum(np.abs(window_turn), np.abs(window_integral))
    failing = np.flatnonzero(np.abs(window_turn - window_integral) > allowed)
    if not failing.size:
        return
    i = int(end[failing[0]])
    first = int(start[failing[0]])
    share = allowed[failing[0]] / KAPPA_WINDOW
    rate = turn / step
    local_rate = np.concatenate(([rate[0]], 0.5 * (rate[:-1] + rate[1:]), [rate[-1]]))
    local_step = np.concatenate(([step[0]], 0.5 * (step[:-1] + step[1:]), [step[-1]]))
    errors = np.abs(kappa - local_rate) * local_step
    off = np.flatnonzero(errors[first:i + 1] > share)
    culprit = first + int(off[0]) if off.size else i
    origin = max(culprit - 1, 0)
    raise TrackFormatError(
        table.file,
        int(table.line_numbers[culprit]),
        f"kappa_radpm value {kappa[culprit]:.7g} contradicts psi_rad: from line "
        f"{int(table.line_numbers[origin])} to line {int(table.line_numbers[i])} psi_rad "
        f"turns by {cum_turn[i] - cum_turn[origin]:.4g} rad but kappa_radpm integrates to "
        f"{cum_integral[i] - cum_integral[origin]:.4g} rad (allowed difference "
        f"{absolute:g} rad + {relative:g} x the turn)",
    )


def load_f1tenth_raceline(
    file, closed: bool | None = None, speed: SpeedSpec | None = None, name: str | None = None
) -> Path:
    """Load an F1TENTH / TUM optimiser race line.

    Columns ``s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2``.  v_ref
    comes from ``vx_mps`` unless ``speed`` overrides it, curvature from
    ``kappa_radpm`` (positive left, as in ISO), heading from ``psi_rad``
    converted by :func:`_f1tenth_heading`.
    The samples are used as stored (they are evenly spaced by the optimiser).
    ``closed=None`` treats the line as closed when its last point returns to
    within two sample spacings of the first (the files repeat the first point).
    Widths are kept when the file has ``w_tr_right_m; w_tr_left_m`` columns.

    The columns must agree: each row's ``psi_rad`` with the direction of the
    x,y points there (within :data:`PSI_TOLERANCE`), and ``kappa_radpm`` with
    the rate of change of ``psi_rad`` along ``s_m`` (integrated over
    :data:`KAPPA_WINDOW` rows, within :data:`KAPPA_TOLERANCE`); otherwise a
    TrackFormatError names the first row that does not.
    """
    table = _read_table(
        file, {7: F1TENTH_COLUMNS, 9: F1TENTH_COLUMNS + ("w_tr_right_m", "w_tr_left_m")}
    )
    _require(table, F1TENTH_COLUMNS, "an F1TENTH race line")
    c = table.columns
    steps = np.diff(c["s_m"])
    if np.any(steps <= 0.0):
        bad = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise TrackFormatError(
            table.file, int(table.line_numbers[bad]), "s_m must increase from row to row"
        )
    closed = _check_closed(file, closed)
    if closed is None:
        gap = math.hypot(c["x_m"][-1] - c["x_m"][0], c["y_m"][-1] - c["y_m"][0])
        closed = gap <= 2.0 * float(np.median(steps))
    heading = _f1tenth_heading(table)
    _check_kappa(table, heading)
    path = _build(
        file,
        Path.from_samples,
        c["s_m"],
        c["x_m"],
        c["y_m"],
        heading,
        c["kappa_radpm"],
        closed=closed,
        v_ref=c["vx_mps"],
        name=_default_name(file) if name is None else name,
        width_left=c.get("w_tr_left_m"),
        width_right=c.get("w_tr_right_m"),
    )
    return path if speed is None else path.with_speed(speed)


def load_path(file, **kwargs) -> Path:
    """Load any supported track file, choosing the loader from its header (or column count).

    Keyword arguments go to the chosen loader (``speed``, ``name`` and ``closed``
    suit all three; ``smoothing`` and ``spacing`` only the TUMFTM ones).
    """
    for number, raw in enumerate(_read_lines(file), start=1):
        text = raw.strip()
        if not text or (text.startswith("#") and "x_m" not in text):
            continue
        columns = tuple(_split(text.lstrip("#").strip(), ";" if ";" in text else ","))
        if "psi_rad" in columns or "kappa_radpm" in columns or len(columns) in (7, 9):
            return load_f1tenth_raceline(file, **kwargs)
        if "w_tr_right_m" in columns or len(columns) == 4:
            return load_tumftm(file, **kwargs)
        if len(columns) == 2:
            return load_tumftm_raceline(file, **kwargs)
        raise TrackFormatError(
            file,
            number,
            f"unrecognised track format ({len(columns)} columns); expected a TUMFTM centre line "
            "(x_m,y_m,w_tr_right_m,w_tr_left_m), a TUMFTM race line (x_m,y_m) or an F1TENTH "
            "race line (s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2)",
        )
    raise TrackFormatError(file, 1, "file is empty")
