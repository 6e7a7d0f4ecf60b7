"""Real circuits on MuJoCo: the two failure modes of issue 11 and the circuits suite.

Both failure modes are reproduced on the synthetic chicane circuit (a 2.2 km
lap with a long run-up, a chicane at ~30 m/s and two hairpins; ~4 s of wall
time per MuJoCo lap): each test runs the lap with the fix and with the
setting from before it.
"""

import numpy as np
import pytest

from forceinv import cli, control
from forceinv import params as parameters
from forceinv.bench.experiment import default_internal_model
from forceinv.bench.sweep import read_metrics
from forceinv.internal_model import resolve_internal_model
from forceinv.paths import chicane_circuit, load_path
from forceinv.planning import FrontEnd
from forceinv.sim.rollout import rollout, start_observation

pytest.importorskip("mujoco")
from forceinv.plants.mujoco import MujocoPlant  # noqa: E402

SEDAN = parameters.resolve("thesis_sedan")


@pytest.fixture(scope="module")
def circuit():
    return chicane_circuit()


def _lap(circuit, controller, **front_end):
    tracked = FrontEnd(SEDAN, **front_end).prepare(circuit, start_speed=0.0).tracked
    trajectory = rollout(MujocoPlant(SEDAN), controller, tracked, SEDAN,
                         initial=start_observation(tracked, speed=0.0))
    return trajectory


@pytest.mark.parametrize("longitudinal_margin", [0.85, 1.0])
def test_braking_is_planned_with_room_for_what_the_car_cannot_deliver(circuit,
                                                                     longitudinal_margin):
    """Failure mode 1: at its full accel_min the MuJoCo car decelerates ~2.86 of 3 m/s^2
    (the braking torque also spins the wheels down); a profile planned at the full 3 m/s^2
    leaves Stanley behind it over the braking zone of the 900 m return straight, it reaches
    the last hairpin ~4 m/s too fast and leaves the track.  Planned at 85 % of the range it
    keeps up."""
    trajectory = _lap(circuit, control.make("stanley"), longitudinal_margin=longitudinal_margin)
    lap = (trajectory["progress"] > 100.0) & (trajectory["progress"] < circuit.length - 100.0)
    excess = np.max((trajectory["v_x"] - trajectory["speed_ref"])[lap])
    if longitudinal_margin < 1.0:
        assert trajectory.completed and not trajectory.diverged
        assert excess < 1.5
        assert np.sqrt(np.mean(trajectory["cte"] ** 2)) < 0.05
    else:
        assert trajectory.diverged and excess > 3.0


@pytest.fixture(scope="module")
def surveyed(circuit, tmp_path_factory):
    """The chicane circuit as a survey would give it: a TUMFTM file, a point every 50 m."""
    file = _write_tumftm(circuit, tmp_path_factory.mktemp("survey") / "tracks")
    return load_path(file).with_speed(60.0)


def _feedback_inverse(feedforward_state, peak_guard):
    internal = resolve_internal_model("enhanced_calibrated", SEDAN, plant="mujoco")
    return control.make("curvature_feedback_inverse", internal_model=internal,
                        feedforward_state=feedforward_state, peak_guard=peak_guard)


@pytest.mark.parametrize("track, feedforward_state, peak_guard, holds", [
    ("circuit", "scheduled", True, True),
    ("circuit", "measured", False, False),  # before the fix: past-the-peak compromise
    ("surveyed", "scheduled", True, True),
    ("surveyed", "measured", True, False),  # the roll-yaw oscillation, with the guard alone
])
def test_the_feedback_inverse_holds_the_chicane_at_the_grip_limit(
        request, track, feedforward_state, peak_guard, holds):
    """Failure mode 2: at ~30 m/s through the chicane the car is at its grip limit.  The
    calibrated model fed the measured state (a) cannot meet the demand and, without the peak
    guard, its compromise steers far past the front tire's peak; (b) even with the guard its
    steer follows the measured front-axle sideslip one for one, and through the steering lag
    the stiff tires turn that into a growing roll-yaw oscillation (yaw rate reversing within
    half a second, |v_y| ~3 m/s, roll ~0.4 rad) until the car leaves the track.  The scheduled
    steady-state feedforward holds both versions of the chicane."""
    trajectory = _lap(request.getfixturevalue(track),
                      _feedback_inverse(feedforward_state, peak_guard))
    if holds:
        assert trajectory.completed and not trajectory.diverged
        assert np.sqrt(np.mean(trajectory["cte"] ** 2)) < 0.02
        assert np.max(np.abs(trajectory["cte"])) < 0.2
        assert np.max(np.abs(trajectory["v_y"])) < 1.0  # no sliding
    else:
        assert trajectory.diverged


def test_model_based_controllers_on_mujoco_default_to_the_calibrated_model():
    assert default_internal_model("curvature_feedback_inverse", "mujoco") == "enhanced_calibrated"
    assert default_internal_model("curvature_feedback_inverse", "model") == "enhanced"
    assert default_internal_model("mpc", "mujoco") == "dynamic"
    assert default_internal_model("stanley", "mujoco") is None


def _write_tumftm(path, folder):
    folder.mkdir()
    rows = np.column_stack([path.x[::50], path.y[::50], np.full(path.x[::50].size, 5.0),
                            np.full(path.x[::50].size, 5.0)])
    file = folder / "Synthetic.csv"
    np.savetxt(file, rows, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m",
               fmt="%.4f")
    return file


def test_bench_circuits_runs_resumes_and_reports(tmp_path, capsys, circuit):
    out = tmp_path / "circuits"
    tracks = _write_tumftm(circuit, tmp_path / "tracks")
    argv = ["bench", "circuits", "--plant", "mujoco", "--circuits", "chicane_circuit",
            "--tracks", str(tracks.parent), "--controllers",
            "stanley,curvature_feedback_inverse", "--workers", "2", "--out", str(out),
            "--report"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "| chicane_circuit | curvature_feedback_inverse | enhanced_calibrated |" in text
    assert "| Synthetic | stanley | - | default | lap |" in text
    rows = read_metrics(out / "metrics.csv")
    assert len(rows) == 4 and not any(r["diverged"] for r in rows)
    assert all(r["completed"] and r["rms_cte"] < 0.05 for r in rows)
    assert all(1.0 < r["time_ratio_to_limit"] < 1.3 for r in rows)
    laps = sorted((out / "trajectories" / "circuits").glob("*/*.csv"))
    assert [p.parent.name for p in laps] == ["Synthetic"] * 2 + ["chicane_circuit"] * 2
    report = (out / "report.html").read_text()
    assert "<h2>Circuits</h2>" in report and "<h3>chicane_circuit</h3>" in report
    assert (out / "circuits.md").read_text().count("| lap |") == 4
    # a resumed sweep with the same grid runs nothing again
    assert cli.main(argv + ["--resume"]) == 0
    assert "[1/" not in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["--circuits", "Imola"], "unknown circuit 'Imola'"),
    (["--speed", "-3"], "--speed must be a positive"),
    (["--tracks", "no/such/folder"], "not a folder"),
])
def test_bench_circuits_rejects_bad_input_with_one_line(argv, needle, tmp_path, capsys):
    status = cli.main(["bench", "circuits", "--out", str(tmp_path / "x")] + argv)
    assert status == 2
    assert needle in capsys.readouterr().err
