"""Sweeps never lose a finished result (issue 12, findings 1-6).

Each test reproduces one way results used to be lost or hidden: a narrower
resume, error rows that were never retried, a disk that fills while a
trajectory is written, a partial file left behind, two sweeps on one folder,
a kill, SIGTERM with pool workers, and the list options that silently meant
"everything".
"""

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import forceinv.bench.sweep as sweep
from forceinv import cli
from forceinv.bench.experiment import RunSpec
from forceinv.bench.sweep import LOCK_NAME, read_metrics, run_sweep
from forceinv.errors import SweepError
from forceinv.sim.trajectory import Trajectory

FAST = [RunSpec("stanley", "circle", v) for v in (4.0, 5.5, 7.0)]
"""Stanley on the circle: well under a second per run."""
SRC = str(Path(__file__).resolve().parents[2] / "src")


def _ids(folder):
    return [row["run_id"] for row in read_metrics(folder / "metrics.csv")]


def test_a_narrower_resume_keeps_the_rows_outside_its_grid(tmp_path, capsys):
    run_sweep(FAST, tmp_path, workers=1, progress=False)
    rows = run_sweep(FAST[:1], tmp_path, workers=1, resume=True)
    assert len(rows) == 1
    kept = _ids(tmp_path)
    assert kept[0] == FAST[0].run_id() and sorted(kept) == sorted(s.run_id() for s in FAST)
    assert "2 rows of runs outside this grid; they are kept" in capsys.readouterr().err


def test_error_rows_are_retried_on_resume_and_counted_as_failed(tmp_path, monkeypatch):
    original = sweep.execute
    calls = []

    def flaky(spec):
        calls.append(spec)
        if len(calls) == 1:
            raise RuntimeError("solver blew up")
        return original(spec)

    monkeypatch.setattr(sweep, "execute", flaky)
    rows = run_sweep(FAST[:2], tmp_path, workers=1, progress=False)
    assert rows[0]["stop_reason"].startswith("error: RuntimeError: solver blew up")
    summary = sweep.summarize(rows)[0]
    assert summary["n_failed"] == 1 and summary["n_diverged"] == 0
    rows = run_sweep(FAST[:2], tmp_path, workers=1, resume=True, progress=False)
    assert [s.run_id() for s in calls] == [FAST[0].run_id(), FAST[1].run_id(), FAST[0].run_id()]
    assert all(r["completed"] for r in rows)
    assert _ids(tmp_path) == [s.run_id() for s in FAST[:2]]  # the error row was replaced


def test_a_full_disk_stops_the_sweep_instead_of_becoming_a_run_result(tmp_path, monkeypatch):
    """Writing a kept trajectory fails (ENOSPC): the sweep stops with one clear error; the
    run finished before stays, the failing one is not recorded as an error row."""
    specs = [RunSpec("stanley", "ellipse", 4.0), RunSpec("stanley", "ellipse", 7.0)]
    writes = []

    def full_disk(self, file):
        writes.append(file)
        raise OSError(errno.ENOSPC, "No space left on device", str(file))

    monkeypatch.setattr(Trajectory, "to_csv", full_disk)
    with pytest.raises(SweepError, match="environment failure.*No space left.*--resume"):
        run_sweep(specs, tmp_path, workers=1, progress=False)
    assert writes and _ids(tmp_path) == [specs[0].run_id()]
    assert not any(r["stop_reason"].startswith("error") for r in
                   read_metrics(tmp_path / "metrics.csv"))


def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    """A trajectory write that dies half way leaves neither a truncated file nor a
    temporary one; the report then names (and skips) a trajectory it cannot read."""
    import numpy as np

    from forceinv.bench.report import write_report

    run_sweep([RunSpec("stanley", "ellipse", 7.0)], tmp_path, workers=1, progress=False)
    kept = next((tmp_path / "trajectories").glob("*.csv"))
    before = kept.read_bytes()
    trajectory = Trajectory.from_csv(kept)

    def dies(handle, data, **options):
        handle.write("time,x,y\n0,1,")
        raise OSError(errno.EIO, "I/O error")

    monkeypatch.setattr(np, "savetxt", dies)
    with pytest.raises(OSError):
        trajectory.to_csv(kept)
    assert kept.read_bytes() == before
    assert sorted(p.name for p in kept.parent.iterdir()) == [kept.name]
    monkeypatch.undo()
    (kept.parent / "stanley__broken__default.csv").write_text("")  # e.g. from an older version
    report = write_report(tmp_path).read_text()
    assert "Skipped unreadable trajectory files" in report and "stanley__broken" in report


def _sweep_script(folder, specs: str, workers: int, hold: float = 0.0) -> str:
    return textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {SRC!r})
        from forceinv.bench.experiment import RunSpec
        import forceinv.bench.sweep as sweep
        original = sweep._run_one
        def slow(spec, out):
            time.sleep({hold})
            return original(spec, out)
        sweep._run_one = slow
        sweep.run_sweep({specs}, {str(folder)!r}, workers={workers}, progress=False)
    """)


def _start(script: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return False


def _rows_written(folder):
    file = folder / "metrics.csv"
    return file.exists() and len(file.read_text().splitlines()) - 1


def test_a_killed_sweep_resumes_without_rerunning_what_finished(tmp_path):
    specs = "[RunSpec('stanley', 'circle', v) for v in (4.0, 5.5, 7.0, 8.5)]"
    process = _start(_sweep_script(tmp_path, specs, workers=1, hold=1.0))
    assert _wait_for(lambda: _rows_written(tmp_path) >= 1)
    process.kill()
    process.wait(timeout=30)
    finished = _ids(tmp_path)
    assert 1 <= len(finished) < 4
    ran = []
    original = sweep._run_one
    specs4 = [RunSpec("stanley", "circle", v) for v in (4.0, 5.5, 7.0, 8.5)]
    try:
        sweep._run_one = lambda spec, out=None: ran.append(spec) or original(spec, out)
        rows = run_sweep(specs4, tmp_path, workers=1, resume=True, progress=False)
    finally:
        sweep._run_one = original
    assert len(rows) == 4 and len(ran) == 4 - len(finished)
    assert _ids(tmp_path) == [s.run_id() for s in specs4]


def test_two_sweeps_on_one_folder_the_second_fails_at_once_naming_the_first(tmp_path):
    specs = "[RunSpec('stanley', 'circle', 4.0)]"
    process = _start(_sweep_script(tmp_path, specs, workers=1, hold=30.0))
    try:
        assert _wait_for(lambda: (tmp_path / LOCK_NAME).exists()
                         and (tmp_path / LOCK_NAME).read_text().strip())
        started = time.monotonic()
        with pytest.raises(SweepError, match=f"in use by another forceinv sweep "
                                             f"\\(PID {process.pid}\\)"):
            run_sweep(FAST[:1], tmp_path, workers=1, resume=True, progress=False)
        assert time.monotonic() - started < 5.0
        assert not (tmp_path / "command.txt").exists() or "python" in \
            (tmp_path / "command.txt").read_text().lower()
    finally:
        process.kill()
        process.wait(timeout=30)
    # the lock dies with its holder: the folder can be used again
    run_sweep(FAST[:1], tmp_path, workers=1, resume=True, progress=False)


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        children = task / "children"
        if children.exists():
            found += [int(c) for c in children.read_text().split()]
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL])
def test_stopping_the_sweep_leaves_no_worker_behind(tmp_path, how):
    specs = "[RunSpec('stanley', 'circle', v) for v in (4.0, 5.5, 7.0, 8.5)]"
    process = _start(_sweep_script(tmp_path, specs, workers=2, hold=60.0))
    try:
        assert _wait_for(lambda: len(_children(process.pid)) >= 2)
        workers = _children(process.pid)
        process.send_signal(how)
        process.wait(timeout=30)
        if how == signal.SIGTERM:
            assert "SweepError" in process.stderr.read() or process.returncode != 0
        assert _wait_for(lambda: not any(_alive(pid) for pid in workers), timeout=15.0)
    finally:
        if process.poll() is None:
            process.kill()


def test_workers_above_the_core_count_are_capped_with_a_note(tmp_path, capsys):
    run_sweep(FAST[:2], tmp_path, workers=10_000, progress=True)
    assert f"capped to os.cpu_count() = {os.cpu_count()}" in capsys.readouterr().err


def test_a_repeated_spec_runs_once(tmp_path):
    rows = run_sweep([FAST[0], FAST[0], FAST[1]], tmp_path, workers=1, progress=False)
    assert len(rows) == 2 and _ids(tmp_path) == [FAST[0].run_id(), FAST[1].run_id()]


@pytest.mark.parametrize("argv, needle", [
    (["--controllers", ","], "--controllers ',' names nothing"),
    (["--speeds", ","], "--speeds ',' names no value"),
    (["--paths", " , "], "--paths ' , ' names nothing"),
])
def test_an_empty_list_option_is_an_error_not_everything(argv, needle, tmp_path, capsys):
    assert cli.main(["bench", "fidelity", "--quick", "--out", str(tmp_path)] + argv) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "metrics.csv").exists()


def test_duplicated_names_in_a_list_give_one_row_each(tmp_path, capsys):
    argv = ["bench", "single", "--controllers", "stanley,stanley,pure_pursuit,stanley",
            "--workers", "1", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    assert [r["controller"] for r in read_metrics(tmp_path / "metrics.csv")] == [
        "stanley", "pure_pursuit"]


def test_a_refused_sweep_keeps_the_command_of_the_one_that_made_the_folder(tmp_path, capsys):
    run_sweep(FAST[:1], tmp_path, workers=1, progress=False)
    (tmp_path / "command.txt").write_text("forceinv bench single --out x\n")
    assert cli.main(["bench", "single", "--controllers", "stanley", "--out", str(tmp_path)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (tmp_path / "command.txt").read_text() == "forceinv bench single --out x\n"


def test_run_checks_its_output_folder_before_simulating(tmp_path, capsys, monkeypatch):
    import forceinv.bench.run_command as run_command

    monkeypatch.setattr(run_command, "execute",
                        lambda spec: pytest.fail("simulated before checking --out"))
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    argv = ["run", "--controller", "stanley", "--path", "circle", "--speed", "4",
            "--out", str(blocker)]
    assert cli.main(argv) == 2
    assert "is an existing file" in capsys.readouterr().err
