"""`forceinv hardware record | inspect | replay`: record, inspect and replay session logs.

* ``record --out FILE.mcap`` records the streams it is given (no control): the receiver's
  serial raw stream (``--serial PORT``: the thesis' 24-column lines -> ``/telemetry`` and the
  received pulse widths -> ``/commands``; ``[TAG]`` lines -> ``/tags``), telemetry packets
  (``--telemetry-port N``), NatNet motion capture (``--natnet-port N``) and an LD08 LiDAR
  (``--lidar PORT``), until ``--duration`` seconds have passed or Ctrl-C / SIGTERM; the
  file is always finished and the counters (messages per channel, CRC failures, malformed
  input, sequence gaps) are printed and stored in the file as the ``counters`` metadata.
* ``inspect LOG`` summarises an MCAP session or a thesis CSV log: channels, message counts,
  rates, time span, gaps, recorded counters and a short summary per channel; ``--csv DIR``
  exports one CSV per channel.
* ``replay LOG --preset f1tenth --out DIR`` (thesis C.3.2) applies the log's pulse widths to
  the MuJoCo car and compares its IMUs with the logged ones (:mod:`.replay`): RMSE per
  channel (table and ``replay.json``), both series (``replay.csv``) and a figure
  (``replay.png``).  Its progress line goes to stderr (``forceinv -q`` silences it).

``docs/logs.md`` describes the files.  User errors (a missing or damaged log, a CSV of
another layout, a log without the channels a command needs) end with one ``error:`` line
and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError, PathError

__all__ = ["add_log_commands", "inspect_log", "record", "summary_text"]


# ----------------------------------------------------------------------------- inspect
def _session_from_csv(path: Path, kind: str) -> dict:
    """A thesis CSV log as channel -> [(time_ns, message)] (the MCAP message shapes)."""
    from forceinv.hardware import lines

    layouts = {"raw_stream_log": lines.RAW_STREAM_LOG, "lidar_stream_log": lines.LIDAR_STREAM_LOG,
               "Telemetry": lines.TELEMETRY_LOG, "apriltag_log": lines.APRILTAG_LOG}
    data = lines.read_log(path, layouts[kind])
    stamps = data["time_ns"].astype(np.int64)
    session: dict[str, list] = {}
    if kind == "raw_stream_log":
        telemetry, commands = [], []
        for i, stamp in enumerate(stamps):
            def axes(name, i=i):
                return [float(data[f"{name}_{a}"][i]) for a in "xyz"]

            telemetry.append((int(stamp), {
                "front_accel": axes("accel1"), "front_gyro": axes("gyro1"),
                "rear_accel": axes("accel2"), "rear_gyro": axes("gyro2"),
                "steering": (float(data["steering"][i]) - 1500.0) / 500.0,
                "throttle": (float(data["throttle"][i]) - 1500.0) / 500.0,
                "dt": float(data["dt"][i]), "magnetometer": axes("mag1"),
                "yaw": float(data["avg_yaw"][i]), "seq": None, "time": None}))
            commands.append((int(stamp), {"throttle_us": float(data["throttle"][i]),
                                          "steering_us": float(data["steering"][i])}))
        session = {"/commands": commands, "/telemetry": telemetry}
    elif kind == "lidar_stream_log":
        scans = []
        for frame in lines.split_lidar_frames(data["time_ns"]):
            angles = -np.radians(data["angle_deg"][frame])
            angles = np.angle(np.exp(1j * angles))
            ranges = data["distance_mm"][frame] / 1000.0
            order = np.argsort(angles)
            scans.append((int(stamps[frame.start]), {
                "time": float(data["unix_time"][frame.start]),
                "angles": angles[order].tolist(), "ranges": ranges[order].tolist()}))
        session = {"/scan": scans}
    elif kind == "Telemetry":
        session = {"/mocap": [(int(stamp), {
            "id": int(data["rigid_body_id"][i]), "frame_number": int(data["frame_number"][i]),
            "position": [float(data[c][i]) for c in ("x", "y", "z")],
            "orientation": [float(data[c][i]) for c in ("qx", "qy", "qz", "qw")],
            "mean_error": float(data["mean_error"][i]),
            "tracking_valid": bool(data["tracking_valid"][i])}) for i, stamp in
            enumerate(stamps)]}
    else:
        session = {"/tags": [(int(stamp), {"tag_id": int(data["tag_id"][i]),
                                           "translation": [float(data[c][i]) for c in "xyz"]})
                             for i, stamp in enumerate(stamps)]}
    return session


def _metadata(path: Path) -> dict:
    from mcap.reader import make_reader

    try:
        with path.open("rb") as handle:
            return {record.name: dict(record.metadata)
                    for record in make_reader(handle).iter_metadata()}
    except Exception:  # a file without a summary section (cut short) has no index to read
        return {}


def _stats(values) -> str:
    array = np.asarray([math.nan if v is None else v for v in values], dtype=float)
    array = array[np.isfinite(array)]
    if array.size == 0:
        return "no finite values"
    return f"{array.min():.4g} .. {array.max():.4g} (mean {array.mean():.4g})"


def _channel_summary(topic: str, messages: list) -> list[str]:
    """A few lines describing one channel's content."""
    out = []
    try:
        if topic == "/commands":
            out.append(f"throttle_us {_stats(m['throttle_us'] for _, m in messages)}")
            out.append(f"steering_us {_stats(m['steering_us'] for _, m in messages)}")
            neutral = sum(1 for _, m in messages if m["throttle_us"] == 1500
                          and m["steering_us"] == 1500)
            out.append(f"neutral (1500, 1500): {neutral} of {len(messages)}")
        elif topic == "/telemetry":
            for group in ("front_accel", "front_gyro", "rear_accel", "rear_gyro"):
                norms = [math.sqrt(sum(v * v for v in m[group]))
                         if all(v is not None for v in m[group]) else None
                         for _, m in messages]
                out.append(f"|{group}| {_stats(norms)}")
            seqs = [m.get("seq") for _, m in messages]
            seqs = [int(s) for s in seqs if s is not None]
            if len(seqs) > 1:
                steps = np.diff(seqs)
                missing = int(np.sum(np.where(steps > 1, steps - 1, 0)))
                repeats = int(np.sum(steps <= 0))
                out.append(f"seq {seqs[0]} .. {seqs[-1]}: {missing} missing, {repeats} "
                           "repeated or backwards")
            mags = sum(1 for _, m in messages if m.get("magnetometer")
                       and any(v is None for v in m["magnetometer"]))
            if mags:
                out.append(f"magnetometer absent (NaN) in {mags} packets")
        elif topic == "/mocap":
            ids = sorted({int(m["id"]) for _, m in messages})
            out.append(f"rigid bodies {ids}")
            for body in ids:
                rows = [m for _, m in messages if int(m["id"]) == body]
                valid = [m for m in rows if m.get("tracking_valid", True)]
                xy = np.array([m["position"][:2] for m in valid], dtype=float).reshape(-1, 2)
                length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0
                out.append(f"body {body}: {len(rows)} poses, {len(valid)} tracked, path "
                           f"{length:.3f} m")
        elif topic == "/scan":
            beams = [len(m["angles"]) for _, m in messages]
            ranges = [r for _, m in messages for r in m["ranges"] if r is not None]
            out.append(f"beams per scan {_stats(beams)}; ranges [m] {_stats(ranges)}")
        elif topic == "/tags":
            ids = sorted({int(m["tag_id"]) for _, m in messages})
            out.append(f"tag ids {ids}")
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        out.append(f"messages lack fields of the {topic} schema ({type(exc).__name__}: {exc})")
    return out


def inspect_log(path) -> dict:
    """Summary of a session log: per channel count, span, rate, gaps and content.

    Parameters
    ----------
    path : str or pathlib.Path
        An MCAP session or a thesis CSV log (raw_stream_log, lidar_stream_log, Telemetry,
        apriltag_log).

    Returns
    -------
    dict
        ``path``, ``kind``, ``start_ns``, ``counters`` (metadata recorded in the file, by
        name) and ``channels``: topic -> ``count``, ``first`` and ``last`` [s from the
        log's first message], ``span`` [s], ``rate`` [Hz], ``median_interval`` and
        ``max_interval`` [s], ``gaps`` (intervals over 3x the median) and ``summary``
        (lines of text).

    Raises
    ------
    PathError
        For a missing, damaged or truncated file or an unknown CSV layout.
    """
    from forceinv.hardware.recorder import read_session
    from forceinv.hardware.replay import log_kind

    path = Path(path)
    kind = log_kind(path)
    if kind == "mcap":
        session, counters = read_session(path), _metadata(path)
    else:
        session, counters = _session_from_csv(path, kind), {}
    stamps = [s for messages in session.values() for s, _ in messages]
    start = min(stamps) if stamps else 0
    channels = {}
    for topic, messages in session.items():
        times = np.array([(s - start) * 1e-9 for s, _ in messages], dtype=float)
        entry = {"count": len(messages)}
        if times.size:
            span = float(times[-1] - times[0])
            intervals = np.diff(times)
            median = float(np.median(intervals)) if intervals.size else math.nan
            entry.update(first=float(times[0]), last=float(times[-1]), span=span,
                         rate=(times.size - 1) / span if span > 0 else math.nan,
                         median_interval=median,
                         max_interval=float(intervals.max()) if intervals.size else math.nan,
                         gaps=int(np.sum(intervals > 3 * median)) if intervals.size else 0)
        entry["summary"] = _channel_summary(topic, messages) if messages else []
        channels[topic] = entry
    return {"path": str(path), "kind": kind, "start_ns": int(start), "channels": channels,
            "counters": counters}


def summary_text(report: dict) -> str:
    """The printed form of :func:`inspect_log`'s summary."""
    lines = [f"{report['path']}: {report['kind']} log"]
    active = {t: c for t, c in report["channels"].items() if c["count"]}
    if active:
        first = min(c["first"] for c in active.values())
        last = max(c["last"] for c in active.values())
        lines.append(f"time span {last - first:.3f} s")
    lines.append(f"{'channel':<12}{'messages':>9}{'span [s]':>10}{'rate [Hz]':>11}"
                 f"{'max gap [s]':>13}{'gaps':>6}")
    for topic, c in report["channels"].items():
        if not c["count"]:
            lines.append(f"{topic:<12}{0:>9}")
            continue
        lines.append(f"{topic:<12}{c['count']:>9}{c['span']:>10.3f}{c['rate']:>11.2f}"
                     f"{c['max_interval']:>13.4f}{c['gaps']:>6}")
    for topic, c in active.items():
        for line in c["summary"]:
            lines.append(f"  {topic}: {line}")
    for name, values in report["counters"].items():
        lines.append(f"recorded {name}: " + ", ".join(f"{k}={v}" for k, v in values.items()))
    return "\n".join(lines)


def _flat(message: dict) -> dict:
    row = {}
    for key, value in message.items():
        if isinstance(value, list):
            row.update({f"{key}_{i}": v for i, v in enumerate(value)})
        else:
            row[key] = value
    return row


def _export(path: Path, kind: str, out_dir: Path) -> list[Path]:
    """``--csv DIR``: the recorder's export for MCAP, the same per-channel files for CSV."""
    from forceinv.hardware.recorder import export_csv

    if kind == "mcap":
        return export_csv(path, out_dir)
    session = _session_from_csv(path, kind)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PathError(f"cannot create {out_dir}: {exc}") from None
    written = []
    for topic, messages in session.items():
        file = out_dir / f"{topic.strip('/')}.csv"
        flats = [(s, _flat(m)) for s, m in messages]
        header = ["time_ns"]
        for _, flat in flats:
            header.extend(k for k in flat if k not in header)
        with file.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            for stamp, flat in flats:
                writer.writerow([stamp] + ["" if flat.get(k) is None else flat.get(k)
                                           for k in header[1:]])
        written.append(file)
    return written


def _cmd_inspect(args) -> int:
    from forceinv.hardware.replay import log_kind

    report = inspect_log(args.log)
    print(summary_text(report))
    if args.json is not None:
        from forceinv.files import atomic_write_text

        atomic_write_text(Path(args.json), json.dumps(report, indent=2, default=float) + "\n")
        print(f"wrote {args.json}")
    if args.csv is not None:
        files = _export(Path(args.log), log_kind(args.log), Path(args.csv))
        print(f"wrote {len(files)} CSV files to {args.csv}: "
              + ", ".join(f.name for f in files))
    return 0


# ------------------------------------------------------------------------------ replay
def _cmd_replay(args) -> int:
    from forceinv import params as parameters
    from forceinv.hardware.log_calibration import _pwm_map
    from forceinv.hardware.replay import load_log, replay
    from forceinv.progress import Progress

    preset = parameters.resolve(args.preset)
    pwm_map = _pwm_map(args.pwm if args.pwm is not None else args.preset)
    log = load_log(args.log, args.body_id)
    if args.tire not in ("contact", "calibrated"):
        raise OptionError(f"unknown --tire {args.tire!r}; choose contact or calibrated")
    if not (math.isfinite(args.plant_mu) and 0 < args.plant_mu <= 3):
        raise OptionError(f"invalid --plant-mu {args.plant_mu!r}: must be in (0, 3]")
    with Progress(max(log.duration, 1e-3), "replay", unit="s") as bar:
        result = replay(log, preset, pwm_map, dt=args.dt, plant_mu=args.plant_mu,
                        tire=args.tire, preset_name=str(args.preset), progress=bar)
    files = result.write(args.out)
    print(f"replay of {log.path.name} ({log.kind}, {log.duration:.2f} s, "
          f"{log.command_time.size} commands, {result.time.size} IMU samples) on "
          f"{args.preset} (MuJoCo, tire {args.tire}, mu {args.plant_mu:g}, dt {args.dt:g} s)")
    print(result.table())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


# ------------------------------------------------------------------------------ record
class _Streams:
    """The live readers of ``record``, each writing into one recorder."""

    def __init__(self, recorder, args):
        self.recorder = recorder
        self.stop = threading.Event()
        self.threads: list[threading.Thread] = []
        self.closers = []
        self.counts = {"serial_lines": 0, "serial_malformed": 0, "tag_lines": 0}
        self.listener = self.natnet = self.lidar = None
        if args.telemetry_port is not None:
            from forceinv.hardware.listener import TelemetryListener

            self.listener = TelemetryListener(port=args.telemetry_port,
                                              callback=self._telemetry)
            self.closers.append(self.listener.close)
            print(f"record: telemetry on UDP port {self.listener.port}", file=sys.stderr)
        if args.natnet_port is not None:
            from forceinv.hardware.natnet_client import NatNetClient

            group = None if args.natnet_multicast.lower() == "none" else args.natnet_multicast
            self.natnet = NatNetClient(port=args.natnet_port, multicast=group,
                                       version=_version(args.natnet_version))
            self.closers.append(self.natnet.close)
            self._start(self._poll_natnet, "record-natnet")
            print(f"record: NatNet on UDP port {self.natnet.port}", file=sys.stderr)
        if args.serial is not None:
            port = _open_serial(args.serial, args.baudrate)
            self.closers.append(port.close)
            self._start(lambda: self._read_serial(port), "record-serial")
        if args.lidar is not None:
            from forceinv.hardware.ld08 import LD08Reader

            self.lidar = LD08Reader()
            port = _open_serial(args.lidar, args.lidar_baudrate)
            self.closers.append(port.close)
            self._start(lambda: self._read_lidar(port), "record-lidar")

    def _start(self, target, name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
        self.threads.append(thread)

    def _telemetry(self, received) -> None:
        self.recorder.telemetry(received.telemetry)

    def _poll_natnet(self) -> None:
        last: dict[int, int] = {}
        while not self.stop.wait(1.0 / 500.0):
            for body_id, pose in self.natnet.poses().items():
                if last.get(body_id) == pose.frame_number:
                    continue
                last[body_id] = pose.frame_number
                self.recorder.mocap(pose.body, frame_number=pose.frame_number)

    def _read_serial(self, port) -> None:
        from forceinv.hardware.errors import ProtocolError
        from forceinv.hardware.lines import parse_esp32_line, parse_tag_line

        buffer = bytearray()
        while not self.stop.is_set():
            try:
                chunk = port.read(4096)
            except Exception:  # the port went away: stop reading it, keep the recording
                self.counts["serial_errors"] = self.counts.get("serial_errors", 0) + 1
                return
            if not chunk:
                time.sleep(0.002)
                continue
            buffer.extend(chunk)
            while b"\n" in buffer:
                line, _, rest = bytes(buffer).partition(b"\n")
                buffer[:] = rest
                text = line.decode("ascii", errors="replace").strip()
                if not text:
                    continue
                stamp = time.time_ns()
                try:
                    if text.startswith("[TAG]"):
                        self.recorder.tag(parse_tag_line(text), time_ns=stamp)
                        self.counts["tag_lines"] += 1
                        continue
                    row = parse_esp32_line(text)
                except ProtocolError:
                    self.counts["serial_malformed"] += 1
                    continue
                self.counts["serial_lines"] += 1
                self.recorder.command(row.throttle, row.steering, time_ns=stamp)
                self.recorder.write("/telemetry", {
                    "front_accel": row.accel1, "front_gyro": row.gyro1,
                    "rear_accel": row.accel2, "rear_gyro": row.gyro2,
                    "steering": (row.steering - 1500.0) / 500.0,
                    "throttle": (row.throttle - 1500.0) / 500.0, "dt": row.dt,
                    "magnetometer": row.mag1, "yaw": row.avg_yaw,
                    "seq": self.counts["serial_lines"], "time": None}, stamp)

    def _read_lidar(self, port) -> None:
        while not self.stop.is_set():
            try:
                chunk = port.read(4096)
            except Exception:
                self.counts["lidar_errors"] = self.counts.get("lidar_errors", 0) + 1
                return
            if not chunk:
                time.sleep(0.002)
                continue
            for scan in self.lidar.feed(chunk, time.time()):
                self.recorder.scan(scan)

    def counters(self) -> dict:
        out = dict(self.counts)
        if self.listener is not None:
            out.update({f"telemetry_{k}": v for k, v in self.listener.counters().items()})
        if self.natnet is not None:
            out.update(natnet_frames=self.natnet.frames, natnet_malformed=self.natnet.malformed,
                       natnet_other_messages=self.natnet.other_messages)
        if self.lidar is not None:
            out.update(lidar_packets=self.lidar.packets,
                       lidar_crc_failures=self.lidar.crc_failures,
                       lidar_bytes_skipped=self.lidar.bytes_skipped, lidar_scans=self.lidar.scans)
        return out

    def close(self) -> None:
        self.stop.set()
        for thread in self.threads:
            thread.join(timeout=2.0)
        for close in reversed(self.closers):
            try:
                close()
            except Exception:  # a port already gone: nothing left to release
                pass


def _version(text: str) -> tuple[int, int]:
    try:
        major, minor = (int(part) for part in str(text).split(".")[:2])
    except ValueError:
        raise OptionError(f"invalid --natnet-version {text!r}: give MAJOR.MINOR, e.g. 4.1") \
            from None
    return major, minor


def _open_serial(port: str, baudrate: int):
    try:
        import serial
    except ImportError:
        from forceinv.bench.mcap_export import MissingDependencyError

        raise MissingDependencyError("recording a serial port needs pyserial: "
                                     "pip install 'forceinv[hardware]'") from None
    try:
        return serial.serial_for_url(port, baudrate=baudrate, timeout=0.05)
    except (serial.SerialException, ValueError) as exc:
        raise OptionError(f"cannot open serial port {port!r}: {exc}") from None


def record(args) -> dict:
    """Record the streams named in ``args`` until the duration ends or Ctrl-C / SIGTERM.

    Returns the counters (also stored in the file as the ``counters`` metadata).
    """
    from forceinv.hardware.recorder import Recorder

    if all(getattr(args, name) is None for name in ("serial", "telemetry_port", "natnet_port",
                                                    "lidar")):
        raise OptionError("record needs at least one stream: --serial, --telemetry-port, "
                          "--natnet-port or --lidar")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise OptionError(f"invalid --duration {args.duration!r}: must be > 0 s")
    out = Path(args.out)
    if out.suffix.lower() != ".mcap":
        raise OptionError(f"--out {out}: a session file ends in .mcap")
    recorder = Recorder(out)
    streams = None
    previous = None
    stopped = threading.Event()
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stopped.set())
    started = time.monotonic()
    reason = "duration"
    try:
        streams = _Streams(recorder, args)
        print("record: recording (Ctrl-C stops)", file=sys.stderr, flush=True)
        while not stopped.is_set():
            if args.duration is not None and time.monotonic() - started >= args.duration:
                break
            stopped.wait(0.05)
        else:
            reason = "SIGTERM"
    except KeyboardInterrupt:
        reason = "Ctrl-C"
    finally:
        counters = {}
        if streams is not None:
            streams.close()
            counters = streams.counters()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        counters = {"seconds": round(time.monotonic() - started, 3), "stopped_by": reason,
                    **counters}
        recorder.metadata("counters", counters)
        recorder.close()
    return counters


def _cmd_record(args) -> int:
    from forceinv.hardware.recorder import read_session

    counters = record(args)
    session = read_session(args.out)
    print(f"recorded {args.out} ({counters['seconds']:.2f} s, stopped by "
          f"{counters['stopped_by']})")
    for topic, messages in session.items():
        print(f"  {topic:<12}{len(messages):>9} messages")
    print("counters: " + ", ".join(f"{k}={v}" for k, v in counters.items()
                                   if k not in ("seconds", "stopped_by")))
    return 0


# --------------------------------------------------------------------------- the parsers
def add_log_commands(subparsers) -> None:
    """Add ``record``, ``inspect`` and ``replay`` to the ``forceinv hardware`` group.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The group's subcommand action (from ``add_subparsers``).
    """
    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        parser = subparsers.add_parser(name, help=help_text, description=help_text)
        parser.set_defaults(command_parser=parser)
        return parser

    rec = command("record", "record a session's streams to MCAP (no control; Ctrl-C stops)")
    rec.add_argument("--out", required=True, help="session file to write (.mcap)")
    rec.add_argument("--serial", default=None, metavar="PORT",
                     help="receiver serial port with the thesis' raw stream lines")
    rec.add_argument("--baudrate", type=int, default=115200,
                     help="serial baud rate (default %(default)s)")
    rec.add_argument("--telemetry-port", type=int, default=None, metavar="N",
                     help="UDP port of the telemetry packets (0: any free port)")
    rec.add_argument("--natnet-port", type=int, default=None, metavar="N",
                     help="NatNet data port (Motive: 1511)")
    rec.add_argument("--natnet-multicast", default="239.255.42.99",
                     help="NatNet multicast group, or 'none' for unicast (default %(default)s)")
    rec.add_argument("--natnet-version", default="4.1",
                     help="the Motive server's NatNet version (default %(default)s)")
    rec.add_argument("--lidar", default=None, metavar="PORT", help="LD08 LiDAR serial port")
    rec.add_argument("--lidar-baudrate", type=int, default=115200,
                     help="LD08 baud rate (default %(default)s)")
    rec.add_argument("--duration", type=float, default=None, metavar="S",
                     help="stop after S seconds (default: at Ctrl-C or SIGTERM)")
    rec.set_defaults(func=_cmd_record)

    ins = command("inspect", "summarise a session log (MCAP or a thesis CSV log)")
    ins.add_argument("log", help="MCAP session or raw_stream_log / lidar_stream_log / "
                                 "Telemetry / apriltag_log CSV")
    ins.add_argument("--csv", default=None, metavar="DIR", help="also export one CSV per channel")
    ins.add_argument("--json", default=None, metavar="FILE", help="also write the summary as JSON")
    ins.set_defaults(func=_cmd_inspect)

    rep = command("replay", "replay a log's PWM commands on the MuJoCo car and compare its "
                            "IMUs (thesis C.3.2)")
    rep.add_argument("log", help="MCAP session or raw_stream_log CSV")
    rep.add_argument("--preset", default="f1tenth",
                     help="vehicle preset or TOML file (default %(default)s)")
    rep.add_argument("--pwm", default=None,
                     help="preset or TOML file with the [hardware.pwm] maps (default: --preset)")
    rep.add_argument("--out", required=True, metavar="DIR",
                     help="folder for replay.json, replay.csv and replay.png")
    rep.add_argument("--dt", type=float, default=0.004, help="simulation step [s] (default "
                                                             "%(default)s)")
    rep.add_argument("--plant-mu", type=float, default=1.0,
                     help="MuJoCo ground friction (default %(default)s)")
    rep.add_argument("--tire", default="contact", choices=["contact", "calibrated"],
                     help="MuJoCo tire mode (default %(default)s)")
    rep.add_argument("--body-id", type=int, default=None,
                     help="motion-capture body of the car (default: the first)")
    rep.set_defaults(func=_cmd_replay)
