"""`forceinv hardware ...`: the hardware command group (twin and drive here; record, inspect
and replay in :mod:`forceinv.hardware.log_tools`).

``forceinv hardware twin`` runs the firmware twin and the real-time MuJoCo car on loopback;
with ``--controller`` it also starts ``forceinv hardware drive`` against it in a subprocess,
so one command drives a lap end to end through the real protocols, and prints the lap,
the true cross-track error, the host's latency and the failsafe events.
``forceinv hardware drive`` runs any forceinv controller against a serial port, a telemetry
port and a NatNet stream (a real car, or the twin).  See ``docs/twin.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from forceinv.errors import OptionError

__all__ = ["add_group", "drive_arguments", "drive_command_line", "host_environment",
           "run_drive", "run_twin", "twin_arguments"]

HOST_START_TIMEOUT_S = 300.0
"""[s] Time the host loop of ``hardware twin --controller`` gets to send its first command
(imports, the controller's first compilation); the lap's time limit counts from then."""


def _subcommand(subparsers, make_command, name: str, help_text: str, add_arguments,
                run) -> argparse.ArgumentParser:
    parser = make_command(subparsers, name, help_text)
    add_arguments(parser)
    parser.set_defaults(func=run)
    return parser


def add_group(sub, make_command):
    """Create ``forceinv hardware`` with its subcommands.

    ``twin`` and ``drive`` are defined here; ``record``, ``inspect`` and ``replay`` come from
    :func:`forceinv.hardware.log_tools.add_log_commands`.

    Parameters
    ----------
    sub : argparse subparsers
        The top-level ``forceinv`` subparsers.
    make_command : callable
        The CLI's ``_command(sub, name, help_text)`` parser factory.

    Returns
    -------
    argparse subparsers
        The group's subcommand action (more subcommands may be added to it).
    """
    from forceinv.hardware.log_tools import add_log_commands

    parser = make_command(sub, "hardware", "the car's hardware pipeline: software-in-the-loop "
                          "twin, host control loop, session logs")
    group = parser.add_subparsers(dest="hardware_command", required=True, metavar="ACTION")
    _subcommand(group, make_command, "twin", "software in the loop: the firmware twin and the "
                "real-time MuJoCo car on loopback (with --controller: a lap end to end)",
                twin_arguments, run_twin)
    _subcommand(group, make_command, "drive", "drive the car (or the twin) with a forceinv "
                "controller over serial, telemetry and NatNet", drive_arguments, run_drive)
    add_log_commands(group)
    return group


# ---------------------------------------------------------------------------- options
def _controller_arguments(parser, required: bool) -> None:
    parser.add_argument("--controller", required=required, default=None,
                        help="controller name (list: forceinv controllers)")
    parser.add_argument("--path", required=required, default=None if required else
                        "circle(radius=2)",
                        help="a path generator, generator call, circuit or track CSV (as "
                             "forceinv run)" + ("" if required else " (default %(default)s)"))
    parser.add_argument("--speed", type=float, required=required,
                        default=None if required else 2.0,
                        help="reference speed (cap) [m/s]" + ("" if required else
                                                              " (default %(default)s)"))
    parser.add_argument("--preset", default="f1tenth",
                        help="vehicle preset or TOML file with [hardware.pwm] maps (default "
                             "%(default)s)")
    parser.add_argument("--internal-model", default=None,
                        help="the controller's internal model (default: as forceinv run "
                             "--plant mujoco)")
    parser.add_argument("--faithful", action="store_true",
                        help="no feasibility front end (thesis protocol)")
    parser.add_argument("--set", dest="set_options", action="append", default=None,
                        metavar="KEY=VALUE", help="a controller option (repeatable)")
    parser.add_argument("--laps", type=float, default=1.0,
                        help="stop after this many laps (0: never; default %(default)s)")


def drive_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``forceinv hardware drive``."""
    _controller_arguments(parser, required=True)
    parser.add_argument("--serial", required=True,
                        help="the transmitter's serial port (e.g. /dev/ttyUSB0, the twin's pty)")
    parser.add_argument("--telemetry-port", type=int, default=5005,
                        help="UDP port of the telemetry packets (default %(default)s)")
    parser.add_argument("--natnet-port", type=int, default=1511,
                        help="NatNet data port (default %(default)s)")
    parser.add_argument("--natnet-multicast", default="239.255.42.99",
                        help="NatNet multicast group, or 'none' for unicast (default "
                             "%(default)s)")
    parser.add_argument("--natnet-version", default="4.1",
                        help="the Motive server's NatNet version (default %(default)s)")
    parser.add_argument("--body-id", type=int, default=1,
                        help="the car's rigid-body id in Motive (default %(default)s)")
    parser.add_argument("--mocap-hz", type=float, default=120.0,
                        help="motion-capture frame rate [Hz] (default %(default)s)")
    parser.add_argument("--stale-ms", type=float, default=100.0,
                        help="watchdog: neutral when telemetry or mocap is older [ms] "
                             "(default %(default)s)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this long [s] (default: the laps)")
    parser.add_argument("--start-timeout", type=float, default=60.0,
                        help="give up when no telemetry or mocap arrives within it [s] "
                             "(default %(default)s)")
    parser.add_argument("--lidar", default=None,
                        help="serial port of the LD08 LiDAR: its scans are recorded (default: "
                             "no LiDAR)")
    parser.add_argument("--record", type=Path, default=None,
                        help="MCAP session file (default OUT/session.mcap)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (summary.json, the recording)")


def twin_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``forceinv hardware twin``."""
    _controller_arguments(parser, required=False)
    parser.add_argument("--out", type=Path, required=True,
                        help="session folder (key, twin log, host output, summary.json)")
    parser.add_argument("--no-auth", action="store_true",
                        help="plain transmitter datagrams (default: HMAC-authenticated with a "
                             "fresh random key)")
    parser.add_argument("--no-sensors", action="store_true",
                        help="synthesise the IMU readings from the plant state instead of the "
                             "simulated IMUs")
    parser.add_argument("--lidar", action="store_true",
                        help="carry the simulated LD08 (the car drives in a walled room) and "
                             "stream its packets through a second pty")
    parser.add_argument("--room", type=float, nargs=2, default=(8.0, 8.0),
                        metavar=("LENGTH", "WIDTH"),
                        help="the room of --lidar [m], centred on the origin (default 8 8)")
    parser.add_argument("--telemetry-port", type=int, default=5005,
                        help="host UDP port the telemetry goes to (0: a free one; default "
                             "%(default)s)")
    parser.add_argument("--natnet-port", type=int, default=1511,
                        help="host UDP port the NatNet frames go to (0: a free one; default "
                             "%(default)s)")
    parser.add_argument("--host-timeout-ms", type=int, default=200,
                        help="transmitter failsafe timeout (default %(default)s)")
    parser.add_argument("--rx-timeout-ms", type=int, default=100,
                        help="receiver failsafe timeout (default %(default)s)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this long [s] (default: without --controller until "
                             "Ctrl-C; with it 3 lap times + 10 s from the host's first command)")


def _version(text: str) -> tuple[int, int]:
    try:
        major, minor = (int(part) for part in str(text).split("."))
    except ValueError:
        raise OptionError(f"invalid NatNet version {text!r}: expected MAJOR.MINOR") from None
    return major, minor


def _pwm_map(preset: str):
    from forceinv.hardware.pwm import PwmMap

    return PwmMap.from_file(preset) if Path(preset).is_file() else PwmMap.from_preset(preset)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class _StopOnSignal:
    """SIGTERM/SIGINT set an event while the block runs (main thread only)."""

    def __init__(self, event: threading.Event):
        self.event = event
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, lambda *_: self.event.set())
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


# ---------------------------------------------------------------------------- drive
def run_drive(args) -> int:
    """``forceinv hardware drive``."""
    from forceinv.cli_options import parse_set_options
    from forceinv.files import check_writable_folder
    from forceinv.hardware.drive import DriveSettings, build_host_controller, drive
    from forceinv.progress import Progress

    out = check_writable_folder(args.out)
    options = parse_set_options(args.controller, args.set_options)
    controller, vehicle, tracked, _original = build_host_controller(
        args.controller, args.path, args.speed, preset=args.preset, options=options,
        internal_model=args.internal_model, faithful=args.faithful)
    multicast = None if str(args.natnet_multicast).lower() == "none" else args.natnet_multicast
    settings = DriveSettings(serial=args.serial, telemetry_port=args.telemetry_port,
                             natnet_port=args.natnet_port, natnet_multicast=multicast,
                             natnet_version=_version(args.natnet_version),
                             body_id=args.body_id, mocap_hz=args.mocap_hz,
                             stale_s=args.stale_ms / 1000.0, laps=args.laps,
                             duration=args.duration, start_timeout=args.start_timeout,
                             lidar=args.lidar)
    stop = threading.Event()
    bar = Progress(args.laps, f"{args.controller} on {args.path}", unit="lap") \
        if args.laps > 0 else None
    try:
        with _StopOnSignal(stop):
            summary = drive(controller, vehicle, tracked, settings, out, record=args.record,
                            pwm_map=_pwm_map(args.preset), stop=stop,
                            progress=bar.set if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    _print_summary(summary, ("stop_reason", "laps", "latency_ms_median", "latency_ms_p99",
                             "command_rate_hz", "packets_lost", "watchdog_events",
                             "telemetry_received", "mocap_frames", "recording"))
    print(f"wrote {out / 'summary.json'}")
    return 0


def _print_summary(summary: dict, keys) -> None:
    width = max(len(k) for k in keys)
    for key in keys:
        value = summary.get(key)
        if isinstance(value, float):
            text = "nan" if math.isnan(value) else f"{value:.4g}"
        else:
            text = str(value)
        print(f"{key:<{width}}  {text}")


def drive_command_line(args, serial: str, telemetry_port: int, natnet_port: int,
                       out: Path, lidar: str | None = None) -> list[str]:
    """The ``forceinv hardware drive`` argv (with ``sys.executable``) matching a twin run."""
    words = [sys.executable, "-m", "forceinv.cli", "-q", "hardware", "drive",
             "--controller", args.controller, "--path", args.path, "--speed", str(args.speed),
             "--preset", args.preset, "--serial", serial,
             "--telemetry-port", str(telemetry_port), "--natnet-port", str(natnet_port),
             "--natnet-multicast", "none", "--laps", str(args.laps), "--out", str(out)]
    if lidar is not None:
        words += ["--lidar", lidar]
    if args.internal_model:
        words += ["--internal-model", args.internal_model]
    if args.faithful:
        words.append("--faithful")
    for item in args.set_options or ():
        words += ["--set", item]
    return words


def host_environment() -> dict:
    """The environment of a host-loop subprocess: this one, with this forceinv first on the
    import path (the host runs the same code as the simulator side)."""
    import forceinv

    env = dict(os.environ)
    source = str(Path(forceinv.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [source, env.get("PYTHONPATH", "")]))
    return env


# ---------------------------------------------------------------------------- twin
def run_twin(args) -> int:
    """``forceinv hardware twin``."""
    from forceinv.bench.experiment import build_path, resolve_vehicle
    from forceinv.files import check_writable_folder
    from forceinv.hardware.twin import FirmwareTwin, Simulator, failsafe_delays, read_twin_log
    from forceinv.progress import Progress
    from forceinv.sim.rollout import reference_time, start_observation

    out = check_writable_folder(args.out)
    out.mkdir(parents=True, exist_ok=True)
    telemetry_port = args.telemetry_port or _free_port()
    natnet_port = args.natnet_port or _free_port()
    path = None
    duration = args.duration
    if args.controller is not None:
        from forceinv.cli_options import parse_set_options

        parse_set_options(args.controller, args.set_options)  # bad options fail here, first
        resolve_vehicle(args.preset)
        path = build_path(args.path, args.speed)
        if duration is None:
            duration = 3.0 * reference_time(path) + 10.0
    start = start_observation(path, speed=0.0) if path is not None else None
    simulator = Simulator(telemetry_port, natnet_port, preset=args.preset,
                          sensors=not args.no_sensors, start=start, path=path,
                          laps=args.laps if args.laps > 0 else math.inf, lidar=args.lidar,
                          room=tuple(args.room))
    twin = host = None
    stop = threading.Event()
    summary: dict = {}
    try:
        twin = FirmwareTwin(out, simulator.pwm_port, auth=not args.no_auth,
                            host_timeout_ms=args.host_timeout_ms,
                            rx_timeout_ms=args.rx_timeout_ms)
        print(f"serial {twin.serial_path}", flush=True)
        if simulator.lidar_path is not None:
            print(f"lidar {simulator.lidar_path}", flush=True)
        print(f"telemetry -> 127.0.0.1:{telemetry_port}, NatNet -> 127.0.0.1:{natnet_port} "
              f"(unicast), twin log {twin.log_path}", flush=True)
        if args.controller is None:
            print("drive it with: " + shlex.join(
                ["forceinv", "hardware", "drive", "--controller", "NAME", "--path", "PATH",
                 "--speed", "V", "--serial", twin.serial_path,
                 "--telemetry-port", str(telemetry_port), "--natnet-port", str(natnet_port),
                 "--natnet-multicast", "none", "--out", "DIR"]), flush=True)
        else:
            host_out = out / "host"
            command = drive_command_line(args, twin.serial_path, telemetry_port, natnet_port,
                                         host_out, lidar=simulator.lidar_path)
            with (out / "host_output.txt").open("wb") as log:
                host = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                        env=host_environment())
            threading.Thread(target=_stop_when_done, args=(host, simulator), daemon=True,
                             name="host-watch").start()
        bar = (Progress(args.laps, f"twin: {args.controller} on {args.path}", unit="lap")
               if path is not None and args.laps > 0 else None)
        try:
            with _StopOnSignal(stop):
                threading.Thread(target=_relay_stop, args=(stop, simulator), daemon=True,
                                 name="stop-relay").start()
                stats = simulator.run(duration=duration,
                                      progress=bar.set if bar is not None else None,
                                      from_first_command=host is not None,
                                      command_timeout=HOST_START_TIMEOUT_S)
        finally:
            if bar is not None:
                bar.close()
        host_status = None
        if host is not None:
            host_status = _end_host(host)
        twin.stop()
        _write_trace(out / "true_trajectory.csv", stats.trace)
        rows = read_twin_log(twin.log_path)
        events = failsafe_delays(rows)
        summary = {"lap_completed": stats.completed, "stop_reason": stats.stop_reason,
                   "rms_cte_m": simulator.rms_cte(), "sim_steps": stats.steps,
                   "telemetry_sent": stats.telemetry_sent, "mocap_sent": stats.mocap_sent,
                   "pwm_frames": stats.pwm_frames, "realtime_resyncs": stats.resyncs,
                   "lidar_packets_sent": stats.lidar_packets,
                   "tx_failsafe_events": events["tx_failsafe_events"],
                   "rx_failsafe_events": events["rx_failsafe_events"],
                   "rx_rejects": sum(r.event == "rx_reject" for r in rows),
                   "auth": not args.no_auth, "sensors": not args.no_sensors,
                   "twin_log": str(twin.log_path),
                   "true_trajectory": str(out / "true_trajectory.csv")}
        if host is not None:
            summary["host_exit_status"] = host_status
            summary["tx_neutral_after_host_s"] = events["tx_neutral_s"]
            summary["pwm_neutral_after_host_s"] = events["pwm_neutral_s"]
            host_file = out / "host" / "summary.json"
            if host_file.is_file():
                summary["host"] = json.loads(host_file.read_text())
    finally:
        if host is not None and host.poll() is None:
            host.kill()
            host.wait(timeout=10)
        if twin is not None:
            twin.close()
        simulator.close()
    from forceinv.hardware.drive import _clean

    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
    flat = dict(summary)
    for key in ("latency_ms_median", "latency_ms_p99", "command_rate_hz", "packets_lost",
                "watchdog_events"):
        flat[key] = summary.get("host", {}).get(key)
    keys = ["lap_completed", "stop_reason", "rms_cte_m"]
    if host is not None:
        keys += ["latency_ms_median", "latency_ms_p99", "command_rate_hz", "packets_lost",
                 "watchdog_events", "host_exit_status"]
    keys += ["tx_failsafe_events", "rx_failsafe_events", "rx_rejects", "realtime_resyncs"]
    _print_summary(flat, keys)
    print(f"wrote {out / 'summary.json'}")
    if host is not None and summary.get("host_exit_status") not in (0, None):
        raise OptionError(f"the host loop failed (exit {summary['host_exit_status']}): see "
                          f"{out / 'host_output.txt'}")
    return 0


def _write_trace(path: Path, trace) -> None:
    """The simulator's true trajectory as CSV (time, pose, speed, cross-track error)."""
    from forceinv.files import atomic_write_text

    lines = ["time_s,x_m,y_m,yaw_rad,speed_mps,cte_m"]
    lines += [",".join(f"{value:.6g}" for value in row) for row in trace]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _relay_stop(stop: threading.Event, simulator) -> None:
    stop.wait()
    simulator.stop()


def _stop_when_done(host: subprocess.Popen, simulator) -> None:
    host.wait()
    time.sleep(0.5)  # let the failsafe play out in the log
    simulator.stop()


def _end_host(host: subprocess.Popen) -> int:
    if host.poll() is None:
        host.send_signal(signal.SIGTERM)
        try:
            host.wait(timeout=20)
        except subprocess.TimeoutExpired:
            host.kill()
            host.wait(timeout=10)
    return host.returncode
