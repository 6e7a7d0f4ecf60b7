"""MJCF fragments for the sensors and the arena, inserted by :func:`.mjcf.build_mjcf`.

On the chassis: sites ``imu_front``, ``imu_rear``, ``lidar`` (x axis = the
LiDAR's forward mark), ``magnetometer``, the camera ``front_camera`` and, with
an arena, the invisible ``bumper`` box (the car's footprint, wheels included)
that collides with walls.  Sensors: ``imu_<name>_accel`` / ``imu_<name>_gyro``
(MuJoCo ``accelerometer`` / ``gyro``), ``magnetometer`` and, with an arena,
``bumper_touch`` (a ``touch`` sensor: > 0 while the bumper touches a wall).  In the world: the
arena's walls ``wall_<i>`` and boards ``tag_board_<id>``.  The car's own geoms
are then in geom group 2 (:data:`.lidar.CAR_GEOM_GROUP`) so the LiDAR does not see them;
the plain car's MJCF is left exactly as it was (calibrations are keyed by its hash).
"""

from __future__ import annotations

import math

from forceinv.plants.mujoco.arena import WALL_CONTACT_GROUP
from forceinv.plants.mujoco.camera import CameraConfig
from forceinv.plants.mujoco.lidar import CAR_GEOM_GROUP


def _v(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def tag_height(sensors, params) -> float:
    """Default height [m] of a tag centre: the camera's height above the ground."""
    camera = getattr(sensors, "camera", None) or CameraConfig()
    return params.cg_height + camera.mount(params)[2]


def scene_parts(params, geometry, sensors=None, arena=None) -> dict:
    """The fragments: ``option`` and ``car_group`` (attribute text), ``asset``, ``world``,
    ``chassis`` and ``sensor`` (lists of lines); all empty without sensors and arena."""
    parts = {"option": "", "asset": [], "world": [], "chassis": [], "sensor": [], "car_group": ""}
    if sensors is None and arena is None:
        return parts
    parts["car_group"] = f' group="{CAR_GEOM_GROUP}"'
    chassis, sensor = parts["chassis"], parts["sensor"]
    if sensors is not None:
        if sensors.imu is not None:
            for name, mount in sensors.imu.mounts(params).items():
                chassis.append(f'      <site name="imu_{name}" pos="{_v(mount)}" size="0.01"/>')
                sensor.append(f'    <accelerometer name="imu_{name}_accel" site="imu_{name}"/>')
                sensor.append(f'    <gyro name="imu_{name}_gyro" site="imu_{name}"/>')
        if sensors.magnetometer is not None:
            mag = sensors.magnetometer
            chassis.append(f'      <site name="magnetometer" pos="{_v(mag.position or (0, 0, 0))}"'
                           ' size="0.01"/>')
            sensor.append('    <magnetometer name="magnetometer" site="magnetometer"/>')
            parts["option"] = f' magnetic="{_v(mag.field)}"'
        if sensors.lidar is not None:
            lidar = sensors.lidar
            chassis.append(f'      <site name="lidar" pos="{_v(lidar.mount(params))}"'
                           f' euler="0 0 {lidar.yaw!r}" size="0.02"/>')
    camera = getattr(sensors, "camera", None) or CameraConfig()
    fovy_degrees = math.degrees(camera.fovy)  # MJCF gives fovy in degrees whatever the compiler
    chassis.append(f'      <camera name="front_camera" pos="{_v(camera.mount(params))}"'
                   f' xyaxes="{_v(camera.mjcf_xyaxes())}" fovy="{fovy_degrees!r}"/>')
    if arena is not None:
        R, w = geometry.wheel_radius, geometry.wheel_width
        front, rear = params.cg_to_front + R, params.cg_to_rear + R
        half_width = 0.5 * (params.track_width + w)
        chassis.append(
            f'      <geom name="bumper" type="box" pos="{_v((0.5 * (front - rear), 0, 0))}"'
            f' size="{_v((0.5 * (front + rear), half_width, 0.5 * params.cg_height))}"'
            f' rgba="0 0 0 0" group="{CAR_GEOM_GROUP}" contype="{WALL_CONTACT_GROUP}"'
            ' conaffinity="0" mass="0"/>')
        # A touch sensor sums the normal force of the chassis contacts inside its site
        # (the tires are other bodies): > 0 exactly when the bumper touches a wall.
        chassis.append(
            f'      <site name="bumper_zone" type="box" pos="{_v((0.5 * (front - rear), 0, 0))}"'
            f' size="{_v((0.5 * (front + rear) + 0.01, half_width + 0.01, params.cg_height))}"'
            ' rgba="0 0 0 0" group="5"/>')
        sensor.append('    <touch name="bumper_touch" site="bumper_zone"/>')
        parts["asset"] = arena.mjcf_assets()
        parts["world"] = arena.mjcf_world(params, tag_height(sensors, params))
    return parts
