"""Progress lines: plain in logs, silent when quiet, ETA from the fresh work only."""

from __future__ import annotations

import io

import pytest

from forceinv import progress
from forceinv.progress import Progress, format_duration


@pytest.fixture(autouse=True)
def _not_quiet():
    progress.set_quiet(False)
    yield
    progress.set_quiet(False)


def test_plain_lines_when_not_a_terminal():
    stream = io.StringIO()
    with Progress(4, "sweep", unit="run", stream=stream, interval=0.0) as bar:
        for i in range(4):
            bar.update(1, note=f"run {i}")
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("sweep: 1/4 run (25 %)")
    assert "run 0" in lines[0]
    assert lines[-1].startswith("sweep: 4/4 run (100 %)")
    assert all("ETA" in line for line in lines)
    assert "\r" not in stream.getvalue()


def test_interval_limits_the_plain_lines():
    stream = io.StringIO()
    with Progress(100, "demands", stream=stream, interval=3600.0) as bar:
        for _ in range(100):
            bar.update()
    # the first update and the closing line only
    assert len(stream.getvalue().splitlines()) == 2


def test_quiet_silences_everything():
    progress.set_quiet(True)
    stream = io.StringIO()
    with Progress(3, "run", stream=stream, interval=0.0) as bar:
        bar.update(3)
    assert stream.getvalue() == ""
    assert progress.is_quiet()


def test_eta_ignores_resumed_work():
    bar = Progress(10, "sweep", stream=io.StringIO(), initial=8)
    assert bar.eta() != bar.eta()  # NaN before any fresh work
    bar._start -= 10.0  # ten seconds have passed
    bar.update(1)
    assert bar.rate() == pytest.approx(0.1, rel=1e-3)
    assert bar.eta() == pytest.approx(10.0, rel=1e-3)


def test_float_totals_for_simulated_time():
    stream = io.StringIO()
    bar = Progress(12.5, "run", unit="s", stream=stream, interval=0.0)
    bar.set(2.5)
    assert "2.5/12.5 s (20 %)" in stream.getvalue()


@pytest.mark.parametrize(("seconds", "text"), [(5, "5s"), (187, "3m07s"), (3720, "1h02m"),
                                               (float("nan"), "?")])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_the_final_line_is_not_repeated():
    stream = io.StringIO()
    with Progress(2, "sweep", stream=stream, interval=0.0) as bar:
        bar.update()
        bar.update()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and lines[-1].startswith("sweep: 2/2")
