"""The command line keeps users' habits (issue 13, items 3 and 4).

``--version``; ``--set KEY=VALUE`` typed by the controller, reaching the
controller and the run's identity; one-line argument errors; help text and
defaults on every option; progress on stderr (not stdout) for runs, sweeps and
calibration, silenced by ``--quiet``.
"""

from __future__ import annotations

import argparse
import json
import math
import re

import pytest

from forceinv import cli, control, progress
from forceinv.bench import commands, run_command
from forceinv.bench.experiment import RunSpec, build_controller, resolve, resolve_vehicle
from forceinv.bench.sweep import read_metrics, run_sweep
from forceinv.cli_options import (
    describe_options,
    option_specs,
    options_for,
    parse_set_options,
    plain_text,
)
from forceinv.errors import OptionError

FAST_RUN = ["--path", "slalom", "--speed", "6"]
"""A short run (one slalom pass, about 24 s simulated) with a cheap controller."""


@pytest.fixture(autouse=True)
def _not_quiet():
    progress.set_quiet(False)
    yield
    progress.set_quiet(False)


# ----------------------------------------------------------------------------- --version
def test_version_prints_the_package_version(capsys):
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(r"forceinv \d+\.\d+\.\d+\S*", out), out
    assert out == f"forceinv {cli.version()}"


# ----------------------------------------------------------------------------- --set parsing
def test_set_values_are_typed_by_the_controllers_settings():
    options = parse_set_options("curvature_feedback_inverse", [
        "max_iter=3", "tol=2e-3", "schedule_speed=inf", "slip_compensation=no",
        "error_point=front", "preview_time=none", "kp_heading=-0.5"])
    assert options == {"max_iter": 3, "tol": 0.002, "schedule_speed": math.inf,
                       "slip_compensation": False, "error_point": "front",
                       "preview_time": None, "kp_heading": -0.5}
    assert type(options["max_iter"]) is int and type(options["tol"]) is float
    # a flat option named unlike its field (Weights.cte is q_cte), an int from "12.0"
    specs = option_specs("mpc")
    assert specs["q_cte"].kind == "float" and specs["q_cte"].default == 20.0
    assert specs["horizon"].parse("12.0") == 12
    assert specs["solver"].choices == ("sqp", "sqp_qrqp", "fatrop", "ipopt")
    assert specs["substeps"].optional and specs["substeps"].parse("None") is None


@pytest.mark.parametrize("text,value", [("true", True), ("False", False), ("1", True),
                                        ("0", False), ("yes", True), ("NO", False)])
def test_bool_words(text, value):
    assert parse_set_options("body_accel_inverse", [f"peak_guard={text}"]) == {
        "peak_guard": value}


def test_a_key_given_twice_takes_its_last_value():
    assert parse_set_options("stanley", ["k=1", "k=3"]) == {"k": 3.0}


def test_an_unknown_key_is_one_error_listing_the_valid_keys():
    with pytest.raises(OptionError) as caught:
        parse_set_options("stanley", ["gain=2"])
    message = str(caught.value)
    assert "gain" in message and "'stanley'" in message
    assert "valid keys: k, k_soft, speed_ki, speed_kp" in message
    with pytest.raises(OptionError, match="--internal-model"):
        parse_set_options("map", ["internal_model=dynamic"])


@pytest.mark.parametrize("controller,item,expected", [
    ("stanley", "k=fast", "option 'k' of controller 'stanley' takes a float"),
    ("mpc", "horizon=2.5", "option 'horizon' of controller 'mpc' takes an int"),
    ("body_accel_inverse", "peak_guard=maybe", "takes a bool"),
    ("mpc", "solver=cplex", "takes one of sqp, sqp_qrqp, fatrop, ipopt"),
    ("mpc", "substeps=many", "takes an int or none"),
])
def test_a_badly_typed_value_names_the_key_and_the_type(controller, item, expected):
    with pytest.raises(OptionError, match=re.escape(expected)):
        parse_set_options(controller, [item])


def test_out_of_range_values_and_malformed_items_are_option_errors():
    with pytest.raises(OptionError, match="invalid k=-1.0"):
        parse_set_options("stanley", ["k=-1"])
    with pytest.raises(OptionError, match="expected KEY=VALUE"):
        parse_set_options("stanley", ["k"])


def test_every_controller_lists_its_options_with_types_and_defaults():
    for name in control.names():
        specs = option_specs(name)
        assert specs, name
        for spec in specs.values():
            assert spec.kind in ("float", "int", "bool", "str")
            if spec.default is not None:
                assert spec.parse(str(spec.default).lower()) == spec.default, (name, spec)
        # every listed key is accepted by the controller's constructor
        accepted, _ = control.base.accepted_options(control.controller_class(name))
        assert set(specs) <= set(accepted), name
    lines = describe_options("full_state_lm_inverse")
    yaw = next(line for line in lines if line.split()[0] == "yaw_weight")
    assert yaw.split()[1:4] == ["float", "default", "0.2"]  # this controller's own default


def test_controllers_name_prints_the_options(capsys):
    assert cli.main(["controllers", "mpc"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^  horizon\s+int\s+default 10\s+Knots H of the plan", out, re.M)
    assert "Choices: sqp, sqp_qrqp, fatrop, ipopt" in out
    assert cli.main(["controllers", "warp"]) == 2


# ----------------------------------------------------------------------------- options reach runs
def test_set_options_reach_the_controller_and_the_run_identity():
    vehicle = resolve_vehicle("thesis_sedan")
    options = parse_set_options("curvature_feedback_inverse", ["max_iter=3", "kp_lateral=0.4"])
    spec = RunSpec("curvature_feedback_inverse", "ellipse", 7.0, internal_model="enhanced",
                   options=options)
    controller, _ = build_controller(spec, vehicle)
    assert controller.inverse.max_iter == 3 and controller.feedback.kp_lateral == 0.4
    default = RunSpec("curvature_feedback_inverse", "ellipse", 7.0, internal_model="enhanced")
    assert build_controller(default, vehicle)[0].inverse.max_iter == 10
    assert spec.run_id() != default.run_id()
    reordered = RunSpec("curvature_feedback_inverse", "ellipse", 7.0, internal_model="enhanced",
                        options=[("kp_lateral", 0.4), ("max_iter", 3)])
    assert reordered == spec and reordered.run_id() == spec.run_id()


def test_suite_options_go_to_every_controller_that_takes_them(capsys):
    chosen = options_for(["stanley", "pure_pursuit", "mpc"], ["k=1.5", "speed_kp=2"])
    assert chosen == {"stanley": {"k": 1.5, "speed_kp": 2.0}, "pure_pursuit": {"speed_kp": 2.0},
                      "mpc": {}}
    specs = [RunSpec("stanley", "circle", 5.0), RunSpec("pure_pursuit", "circle", 5.0)]
    with_k = commands.with_options(specs, ["k=1.5"])
    assert with_k[0].options == (("k", 1.5),) and with_k[1].options == ()
    assert "--set k applies to stanley; not to pure_pursuit" in capsys.readouterr().err
    with pytest.raises(OptionError, match="any of the selected controllers.*valid keys: "
                                          "k, k_soft, lookahead_min"):
        options_for(["stanley", "pure_pursuit"], ["horizon=5"])
    with pytest.raises(OptionError, match="option 'k' of controller 'stanley' takes a float"):
        options_for(["stanley", "pure_pursuit"], ["k=soft"])


def test_a_resume_with_other_options_does_not_reuse_the_runs(tmp_path):
    plain = [RunSpec("stanley", "circle", 5.5)]
    run_sweep(plain, tmp_path, workers=1, progress=False)
    tuned = commands.with_options(plain, ["k=0.5"])
    rows = run_sweep(tuned, tmp_path, workers=1, resume=True, progress=False)
    stored = read_metrics(tmp_path / "metrics.csv")
    assert len(stored) == 2  # the tuned run ran; the plain one is kept beside it, not reused
    assert {json.loads(r["run_id"])["options"] == [["k", 0.5]] for r in stored} == {True, False}
    assert rows[0]["rms_cte"] != stored[1]["rms_cte"]  # a softer gain tracks differently


# ----------------------------------------------------------------------------- argument errors
@pytest.mark.parametrize("argv,needle", [
    ([], "the following arguments are required: COMMAND (see forceinv --help)"),
    (["warp"], "invalid choice: 'warp'"),
    (["run", "--controller", "stanley"], "required: --path, --speed, --out"),
    (["run", "--controller", "stanley", "--path", "circle", "--speed", "fast", "--out", "x"],
     "argument --speed: invalid float value: 'fast' (see forceinv run --help)"),
    (["run", "--controller", "stanley", "--path", "circle", "--speed", "5", "--out", "x",
      "--bogus"], "unrecognized arguments: --bogus (see forceinv run --help)"),
    (["bench", "fidelity", "--workers", "two"], "(see forceinv bench fidelity --help)"),
    (["params", "show"], "required: name"),
])
def test_argument_errors_are_one_line_with_exit_2(argv, needle, capsys):
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forceinv: error: "), err
    assert needle in err[0]
    assert "usage:" not in captured.err and captured.out == ""


def test_help_is_still_the_normal_help(capsys):
    assert cli.main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: forceinv run") and "--set KEY=VALUE" in out


def _parsers(parser, name="forceinv"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                assert choice.help and "`" not in choice.help, (name, choice.dest, choice.help)
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_option_of_every_subcommand_has_help_and_shows_its_default():
    parser = cli.build_parser()
    seen = 0
    for name, sub in _parsers(parser):
        assert "`" not in (sub.description or ""), name
        formatter = sub.formatter_class(prog=name)
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            seen += 1
            what = f"{name} {'/'.join(action.option_strings) or action.dest}"
            assert action.help and action.help.strip(), f"{what} has no help"
            text = formatter._get_help_string(action) % {"default": action.default}
            if action.default not in (None, False, argparse.SUPPRESS):
                assert "default" in text.lower(), f"{what} does not show its default"
    assert seen > 80
    help_text = cli.build_parser().format_help()
    assert "bench" in help_text and "`" not in help_text


def test_long_jobs_take_quiet():
    parser = cli.build_parser()
    for name, sub in _parsers(parser):
        if sub._actions and not any(isinstance(a, argparse._SubParsersAction)
                                    for a in sub._actions):
            long_job = name.split()[1] in cli.LONG_JOBS if " " in name else False
            assert ("--quiet" in sub._option_string_actions) == long_job, name


def test_plain_text_strips_rest_markup():
    assert plain_text("``forceinv bench solvers``: see :func:`~forceinv.inverse.solve` and "
                      ":class:`Progress`, `x`, **y**") == (
        "forceinv bench solvers: see solve and Progress, x, y")


# ----------------------------------------------------------------------------- progress
def test_a_run_reports_progress_on_stderr_and_set_changes_its_controller(
        tmp_path, capsys, monkeypatch):
    built = []

    def execute(spec, progress=False):
        resolved = resolve(spec)
        built.append(resolved.controller)
        return resolved.execute(progress=progress)

    monkeypatch.setattr(run_command, "execute", execute)
    argv = ["run", "--controller", "stanley", *FAST_RUN, "--set", "k=0.7", "--set",
            "speed_kp=1.5", "--out", str(tmp_path / "run")]
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    assert built[0].k == 0.7 and built[0].speed_kp == 1.5
    lines = [line for line in captured.err.splitlines() if line.startswith("stanley on slalom")]
    assert lines, captured.err
    assert re.search(r"/\d+\.\d s \(100 %\), .* s/s, elapsed \S+, ETA 0s$", lines[-1]), lines
    assert "ETA" not in captured.out and "s/s" not in captured.out  # stdout carries results
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["completed"]
    # --quiet, after the subcommand or before it: no progress at all
    for quiet in (argv[:1] + ["--quiet"] + argv[1:], ["-q"] + argv):
        assert cli.main(quiet) == 0
        captured = capsys.readouterr()
        assert captured.err == "" and "rms_cte" in captured.out
    assert not progress.is_quiet()  # main restores the process's setting


def test_a_sweep_reports_done_total_rate_and_eta_counting_resumed_runs(tmp_path, capsys):
    specs = [RunSpec("stanley", "circle", v) for v in (4.0, 5.5)]
    run_sweep(specs[:1], tmp_path, workers=1, label="test sweep")
    err = capsys.readouterr().err
    assert re.search(r"^test sweep: 1/1 run \(100 %\), .* run/s, elapsed \S+, ETA 0s$", err, re.M)
    result = [line for line in err.splitlines() if line.startswith("stanley")]
    assert len(result) == 1 and "rms_cte=" in result[0] and "[1/" not in result[0]
    run_sweep(specs, tmp_path, workers=1, resume=True, label="test sweep")
    err = capsys.readouterr().err
    assert re.search(r"^test sweep: 2/2 run \(100 %\), .* ETA 0s$", err, re.M), err
    assert len([line for line in err.splitlines() if line.startswith("stanley")]) == 1
    progress.set_quiet(True)
    run_sweep([RunSpec("stanley", "circle", 7.0)], tmp_path / "quiet", workers=1)
    assert capsys.readouterr().err == ""


def test_calibration_counts_its_manoeuvres(tmp_path, capsys):
    out = tmp_path / "f1tenth_model.toml"
    argv = ["calibrate", "--plant", "model", "--preset", "f1tenth", "--reduced", "--out", str(out)]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert re.search(r"^calibrate: manoeuvres: [\d.]+/[\d.]+ s \(100 %\), .*ETA 0s", err, re.M)
    assert cli.main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
