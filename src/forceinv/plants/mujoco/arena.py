"""Arenas for the MuJoCo car: static walls and AprilTag boards (issue 14, sec. 2).

An :class:`Arena` is a set of wall boxes (static world geoms) plus tag
boards.  Three ways to make one, also accepted by :func:`as_arena` (and so by
``MujocoPlant(arena=...)``):

* a track: a :class:`~forceinv.paths.Path` with ``width_left/right``, a
  TUMFTM track file (``x_m, y_m, w_tr_right_m, w_tr_left_m``) or a bundled
  circuit name.  Each boundary (centre line +- width along the left normal)
  becomes a chain of walls whose inner face lies on the boundary; the chain
  is first thinned with Douglas-Peucker (``tolerance``), so a straight is
  one box, however densely the file samples it;
* a list of wall polygons, each a list of (x, y) vertices: every polygon is
  closed (its last vertex joins its first) and each edge is a wall centred
  on it;
* ``("room", length, width)``: a rectangle centred on the origin, aligned
  with x, whose walls' inner faces are at x = +-length/2, y = +-width/2.

Walls are ``thickness`` thick and ``height`` high (None: three CG heights of
the car, above a LiDAR at its default mount).  Every box is extended by half
its thickness at both ends so the chain has no gaps at its corners.  Walls
and boards collide with the car's bumper box (contype/conaffinity 2), which is
how the plant detects a boundary contact; the tires touch only the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forceinv.errors import OptionError, PathError
from forceinv.plants.mujoco.apriltags import TagBoard, tag36h11, tag_image

WALL_CONTACT_GROUP = 2
"""contype/conaffinity bit shared by the walls (conaffinity) and the car's bumper (contype)."""
BOARD_THICKNESS = 0.01
"""[m] Thickness of a tag board."""
TEXELS_PER_CELL = 16
"""Texture pixels per tag cell (nearest-looking edges without a filter setting)."""


@dataclass(frozen=True)
class Wall:
    """One wall box: centre (x, y) [m], direction ``yaw`` [rad], full ``length`` [m]."""

    x: float
    y: float
    yaw: float
    length: float


def _vertices(polygon, label: str) -> np.ndarray:
    try:
        points = np.array([[float(v) for v in vertex] for vertex in polygon], float)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {label}: expected a list of (x, y) vertices") from None
    if points.ndim != 2 or points.shape[1] != 2:
        raise OptionError(f"invalid {label}: every vertex must be an (x, y) pair")
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise OptionError(f"invalid {label}: vertex {int(np.argmax(bad))} is not finite")
    if len(points) > 1 and np.allclose(points[0], points[-1]):
        points = points[:-1]  # an explicitly repeated first vertex
    if len(points) < 3:
        raise OptionError(f"invalid {label}: a closed wall polygon needs at least 3 vertices, "
                          f"got {len(points)}")
    return points


def _chain(points: np.ndarray, closed: bool, offset: float, thickness: float) -> list[Wall]:
    """Walls along a polyline, each shifted by ``offset`` along its edge's left normal."""
    ends = np.vstack((points, points[:1])) if closed else points
    walls = []
    for (x0, y0), (x1, y1) in zip(ends[:-1], ends[1:], strict=True):
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy)
        if length < 1e-9:
            continue
        nx, ny = -dy / length, dx / length
        walls.append(Wall(float(0.5 * (x0 + x1) + offset * nx),
                          float(0.5 * (y0 + y1) + offset * ny), math.atan2(dy, dx),
                          float(length + thickness)))
    return walls


def simplify(points: np.ndarray, tolerance: float, closed: bool) -> np.ndarray:
    """Douglas-Peucker: the fewest vertices within ``tolerance`` [m] of the polyline."""
    if tolerance <= 0 or len(points) < 3:
        return points
    if closed:  # split the ring at the vertex farthest from the first one
        far = int(np.argmax(np.hypot(*(points - points[0]).T)))
        ring = np.vstack((points, points[:1]))
        first = simplify(ring[: far + 1], tolerance, False)
        second = simplify(ring[far:], tolerance, False)
        return np.vstack((first[:-1], second[:-1]))
    keep = np.zeros(len(points), bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        norm = math.hypot(*ab)
        rel = points[i + 1 : j] - a
        if norm < 1e-12:
            dist = np.hypot(*rel.T)
        else:
            dist = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / norm
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def _positive(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid arena {name}={value!r}: must be a number") from None
    if not (math.isfinite(value) and value > 0):
        raise OptionError(f"invalid arena {name}={value!r}: must be a finite number > 0")
    return value


@dataclass(frozen=True, eq=False)
class Arena:
    """Walls and tag boards of a scene (module docstring); build with the class methods."""

    walls: tuple = ()
    tags: tuple = ()
    thickness: float = 0.1
    height: float | None = None
    name: str = "arena"
    boundaries: tuple = field(default=(), repr=False)
    """The polylines the walls were built from, (points, closed) pairs (for plots)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "thickness", _positive("thickness", self.thickness))
        if self.height is not None:
            object.__setattr__(self, "height", _positive("height", self.height))
        object.__setattr__(self, "tags", tuple(TagBoard.coerce(t) for t in self.tags))
        ids = [t.tag_id for t in self.tags]
        if len(set(ids)) != len(ids):
            raise OptionError(f"tag board ids must be unique, got {ids}")

    # ------------------------------------------------------------ constructors
    @classmethod
    def room(cls, length: float, width: float, *, thickness: float = 0.1,
             height: float | None = None, tags=()) -> Arena:
        """A ``length`` x ``width`` rectangle centred on the origin, aligned with x.

        Parameters
        ----------
        length, width : float
            [m] Inside dimensions along x and y (the walls' inner faces).
        thickness : float, default 0.1
            [m] Wall thickness (the walls stand outside the rectangle).
        height : float or None, default None
            [m] Wall height; None: three CG heights of the car.
        tags : sequence, default ()
            :class:`TagBoard` objects or ``(tag_id, x, y, yaw[, size[, z]])`` tuples.

        Raises
        ------
        OptionError
            When a size is not a finite number > 0 or a board is invalid.
        """
        length, width = _positive("room length", length), _positive("room width", width)
        thickness = _positive("thickness", thickness)
        hx, hy = 0.5 * length, 0.5 * width
        ring = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])  # counter-clockwise
        return cls(tuple(_chain(ring, True, -0.5 * thickness, thickness)), tags, thickness,
                   height, f"room {length:g} x {width:g} m", ((ring, True),))

    @classmethod
    def from_polygons(cls, polygons, *, thickness: float = 0.1, height: float | None = None,
                      tags=()) -> Arena:
        """Closed wall polygons, each a list of (x, y) vertices; every edge is a wall.

        Parameters
        ----------
        polygons : sequence
            Polygons of at least 3 (x, y) vertices each; the last vertex joins
            the first (repeating the first vertex at the end is allowed).
        thickness : float, default 0.1
            [m] Wall thickness, centred on each edge.
        height : float or None, default None
            [m] Wall height; None: three CG heights of the car.
        tags : sequence, default ()
            Tag boards, as for :meth:`room`.

        Raises
        ------
        OptionError
            When the list is empty, a polygon has fewer than 3 vertices or a
            non-finite coordinate (the message names the polygon and vertex).
        """
        if isinstance(polygons, np.ndarray):
            polygons = [polygons] if polygons.ndim == 2 else list(polygons)
        try:
            polygons = list(polygons)
        except TypeError:
            raise OptionError(f"invalid arena {polygons!r}: expected a list of polygons") from None
        if not polygons:
            raise OptionError("invalid arena: the list of wall polygons is empty")
        thickness = _positive("thickness", thickness)
        walls, rings = [], []
        for i, polygon in enumerate(polygons):
            ring = _vertices(polygon, f"arena polygon {i}")
            rings.append((ring, True))
            walls += _chain(ring, True, 0.0, thickness)
        return cls(tuple(walls), tags, thickness, height, f"{len(polygons)} polygons",
                   tuple(rings))

    @classmethod
    def from_track(cls, track, *, thickness: float = 0.2, height: float | None = None,
                   tolerance: float = 0.02, tags=()) -> Arena:
        """Walls on both boundaries of a track (a Path, a TUMFTM file or a circuit name).

        Parameters
        ----------
        track : Path, str or os.PathLike
            A path with ``width_left/right``, a track file or a bundled circuit name.
        thickness : float, default 0.2
            [m] Wall thickness, outside the boundary.
        height : float or None, default None
            [m] Wall height; None: three CG heights of the car.
        tolerance : float, default 0.02
            [m] Douglas-Peucker tolerance of the boundary polylines (0: keep every point).
        tags : sequence, default ()
            Tag boards, as for :meth:`room`.

        Raises
        ------
        PathError
            When the track has no boundary widths, or the file cannot be read.
        """
        path = _load_track(track)
        if path.width_left is None or path.width_right is None:
            raise PathError(f"track {path.name or track!r} has no boundary widths "
                            "(w_tr_right_m, w_tr_left_m): walls need them")
        thickness = _positive("thickness", thickness)
        tolerance = float(tolerance)
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise OptionError(f"invalid arena tolerance={tolerance!r}: must be >= 0 m")
        normal = np.column_stack((-np.sin(path.heading), np.cos(path.heading)))
        centre = np.column_stack((path.x, path.y))
        walls, lines = [], []
        for side, widths in ((1.0, path.width_left), (-1.0, path.width_right)):
            line = simplify(centre + side * np.asarray(widths)[:, None] * normal, tolerance,
                            path.closed)
            lines.append((line, path.closed))
            walls += _chain(line, path.closed, side * 0.5 * thickness, thickness)
        return cls(tuple(walls), tags, thickness, height, path.name or "track", tuple(lines))

    # ------------------------------------------------------------ MJCF
    def wall_height(self, params) -> float:
        return self.height if self.height is not None else 3.0 * params.cg_height

    def mjcf_assets(self) -> list[str]:
        """Texture/material lines of the tag boards (pixels are filled in after compiling)."""
        n = tag36h11().total_width * TEXELS_PER_CELL
        lines = []
        for tag in self.tags:
            lines.append(f'    <texture name="tag_{tag.tag_id}" type="2d" builtin="flat"'
                         f' width="{n}" height="{n}" rgb1="1 1 1"/>')
            lines.append(f'    <material name="tag_{tag.tag_id}" texture="tag_{tag.tag_id}"'
                         ' specular="0" shininess="0" reflectance="0"/>')
        return lines

    def mjcf_world(self, params, tag_height: float) -> list[str]:
        """Wall and board geom lines (static, colliding only with the car's bumper)."""
        h, t = float(self.wall_height(params)), self.thickness
        group = WALL_CONTACT_GROUP
        lines = []
        for i, w in enumerate(self.walls):
            lines.append(
                f'    <geom name="wall_{i}" type="box" pos="{w.x!r} {w.y!r} {0.5 * h!r}"'
                f' size="{0.5 * w.length!r} {0.5 * t!r} {0.5 * h!r}" euler="0 0 {w.yaw!r}"'
                f' rgba="0.55 0.55 0.6 1" contype="0" conaffinity="{group}"/>')
        family = tag36h11()
        for tag in self.tags:
            half = 0.5 * tag.size * family.total_width / family.width_at_border
            z = float(tag.z if tag.z is not None else tag_height)
            # the printed face (the box's +x face) lies at the tag's (x, y)
            x = tag.x - 0.5 * BOARD_THICKNESS * math.cos(tag.yaw)
            y = tag.y - 0.5 * BOARD_THICKNESS * math.sin(tag.yaw)
            lines.append(
                f'    <geom name="tag_board_{tag.tag_id}" type="box"'
                f' pos="{x!r} {y!r} {z!r}" size="{0.5 * BOARD_THICKNESS!r} {half!r} {half!r}"'
                f' euler="0 0 {tag.yaw!r}" material="tag_{tag.tag_id}" contype="0"'
                f' conaffinity="{group}"/>')
        return lines

    def resolved_tags(self, tag_height: float) -> tuple:
        """The boards with their centre height filled in."""
        from dataclasses import replace

        return tuple(t if t.z is not None else replace(t, z=tag_height) for t in self.tags)

    def upload_textures(self, model) -> None:
        """Write each board's tag pixels into the compiled model's texture data."""
        import mujoco

        for tag in self.tags:
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, f"tag_{tag.tag_id}")
            cells = tag_image(tag.tag_id)
            pixels = np.kron(cells, np.ones((TEXELS_PER_CELL, TEXELS_PER_CELL), np.uint8))
            channels = int(model.tex_nchannel[index])
            adr = int(model.tex_adr[index])
            rgb = np.repeat(pixels[:, :, None], channels, axis=2).ravel()
            model.tex_data[adr : adr + rgb.size] = rgb

    def wall_geom_names(self) -> list[str]:
        return [f"wall_{i}" for i in range(len(self.walls))] + [
            f"tag_board_{t.tag_id}" for t in self.tags]


def _load_track(track):
    from forceinv.paths import Path, is_circuit, load_circuit, load_path

    if isinstance(track, Path):
        return track
    if isinstance(track, str) and is_circuit(track):
        return load_circuit(track)
    return load_path(track)


def as_arena(spec, *, tags=()) -> Arena | None:
    """An :class:`Arena` from any accepted spec (module docstring); None stays None.

    Parameters
    ----------
    spec : Arena, Path, str, os.PathLike, sequence or None
        An arena, a track, a list of wall polygons or ``("room", length, width)``.
    tags : sequence, default ()
        Tag boards added to an arena built here.

    Raises
    ------
    OptionError
        For a malformed room or polygon (naming the polygon and vertex).
    PathError
        For a track without widths or an unreadable track file.
    """
    if spec is None or isinstance(spec, Arena):
        return spec
    import os

    from forceinv.paths import Path

    if isinstance(spec, Path | str | os.PathLike):
        return Arena.from_track(spec, tags=tags)
    if isinstance(spec, tuple | list) and spec and isinstance(spec[0], str):
        if spec[0] != "room" or len(spec) != 3:
            raise OptionError(f"invalid arena {spec!r}: expected ('room', length, width)")
        return Arena.room(spec[1], spec[2], tags=tags)
    return Arena.from_polygons(spec, tags=tags)
