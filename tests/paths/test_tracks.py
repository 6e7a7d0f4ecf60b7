"""Track file loaders: TUMFTM centre lines / race lines, F1TENTH race lines, malformed files."""

import numpy as np
import pytest

from forceinv.paths import (
    FrenetProjector,
    TrackFormatError,
    circle,
    load_f1tenth_raceline,
    load_path,
    load_tumftm,
    load_tumftm_raceline,
)

# Official circuit lengths, m (the centre line differs by a few metres from the racing distance).
CIRCUIT_LENGTHS = {"Monza": 5793.0, "Silverstone": 5891.0, "Spielberg": 4318.0}


@pytest.fixture(scope="module")
def monza(tracks_dir):
    return load_tumftm(tracks_dir / "Monza.csv")


def write(tmp_path, text, name="track.csv"):
    file = tmp_path / name
    file.write_text(text)
    return file


class TestTumftmCentreLine:
    def test_monza_is_closed_with_plausible_length_and_widths(self, monza):
        assert monza.closed
        assert monza.name == "Monza"
        assert monza.length == pytest.approx(5790.0, rel=0.03)
        assert np.all(monza.width_left > 3.0) and np.all(monza.width_right > 3.0)
        assert np.all(monza.width_left < 15.0) and np.all(monza.width_right < 15.0)
        # Monza is run clockwise: one lap turns the heading by -2 pi
        lap_heading = monza.polyline.heading
        assert lap_heading[-1] - lap_heading[0] == pytest.approx(-2 * np.pi, abs=1e-6)

    def test_monza_curvature_is_physical_and_smooth(self, tracks_dir, monza):
        assert np.max(np.abs(monza.curvature)) < 0.2  # no corner tighter than 5 m radius
        step_change = np.abs(np.diff(monza.curvature))
        assert step_change.max() < 0.002  # no sample-to-sample jumps at 0.1 m spacing
        unsmoothed = load_tumftm(tracks_dir / "Monza.csv", smoothing=0.0)
        assert (
            np.abs(np.diff(monza.curvature)).sum()
            < 0.95 * np.abs(np.diff(unsmoothed.curvature)).sum()
        )

    def test_smoothed_line_stays_near_the_surveyed_points(self, tracks_dir, monza):
        raw = np.loadtxt(tracks_dir / "Monza.csv", delimiter=",")
        projector = FrenetProjector(monza)
        distances = [abs(projector.reset(x, y).cross_track_error) for x, y in raw[::3, :2]]
        assert max(distances) < 0.5

    @pytest.mark.parametrize("circuit", sorted(CIRCUIT_LENGTHS))
    def test_all_circuits_and_racelines_load(self, tracks_dir, circuit):
        centre = load_path(tracks_dir / f"{circuit}.csv", spacing=0.5)
        raceline = load_path(tracks_dir / f"{circuit}_raceline.csv", spacing=0.5, speed=20.0)
        assert centre.width_left is not None and raceline.width_left is None
        for path in (centre, raceline):
            assert path.closed
            assert path.length == pytest.approx(CIRCUIT_LENGTHS[circuit], rel=0.03)
            assert np.max(np.abs(path.curvature)) < 0.2
        np.testing.assert_allclose(raceline.v_ref, 20.0)
        assert raceline.length < centre.length  # a race line cuts the corners

    def test_raceline_loader(self, tracks_dir):
        path = load_tumftm_raceline(
            tracks_dir / "Spielberg_raceline.csv", speed=lambda s: 10.0 + 0 * s
        )
        assert path.name == "Spielberg_raceline"
        np.testing.assert_allclose(path.v_ref, 10.0)

    def test_header_without_hash_and_headerless_files(self, tmp_path):
        angle = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        rows = "\n".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f}" for a in angle) + "\n"
        with_header = load_path(write(tmp_path, "x_m,y_m\n" + rows, "a.csv"))
        headerless = load_path(write(tmp_path, rows, "b.csv"))
        assert (
            with_header.length
            == pytest.approx(headerless.length)
            == pytest.approx(2 * np.pi * 20, rel=1e-3)
        )

    def test_any_file_of_the_format_loads(self, tmp_path):
        angle = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        rows = "\n".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f},4.0,5.0" for a in angle)
        path = load_path(write(tmp_path, "# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + rows + "\n"))
        assert path.length == pytest.approx(2 * np.pi * 20, rel=1e-3)
        np.testing.assert_allclose(path.width_right, 4.0)
        np.testing.assert_allclose(path.width_left, 5.0)
        assert np.median(path.curvature) == pytest.approx(1 / 20, rel=0.01)


class TestOpenOrClosed:
    """x,y polylines are closed or open as their data say (the closing gap against the
    point spacing), unless ``closed=`` says otherwise."""

    def test_open_straight_line_file_loads_open(self, tmp_path):
        rows = "".join(f"{5.0 * k:.3f},1.0\n" for k in range(21))  # 100 m along +x
        for header in ("# x_m,y_m\n", ""):
            path = load_path(write(tmp_path, header + rows, "Straight.csv"))
            assert not path.closed
            assert path.length == pytest.approx(100.0, rel=1e-9)
            np.testing.assert_allclose(path.curvature, 0.0, atol=1e-9)
            np.testing.assert_allclose(path.heading, 0.0, atol=1e-9)

    def test_open_centre_line_file_loads_open(self, tmp_path):
        angle = np.linspace(0.0, np.pi, 40)  # a half circle, ends 40 m apart
        rows = "".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f},4.0,5.0\n" for a in angle)
        path = load_tumftm(write(tmp_path, CENTRE_HEADER + rows))
        assert not path.closed
        assert path.length == pytest.approx(np.pi * 20, rel=0.01)  # smoothed ends: shorter
        np.testing.assert_allclose(path.width_left, 5.0)

    @pytest.mark.parametrize("repeat_first", [False, True])
    def test_loop_without_or_with_repeated_start_loads_closed(self, tmp_path, repeat_first):
        angle = np.linspace(0, 2 * np.pi, 40, endpoint=repeat_first)
        rows = "".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f}\n" for a in angle)
        path = load_tumftm_raceline(write(tmp_path, "# x_m,y_m\n" + rows))
        assert path.closed
        assert path.length == pytest.approx(2 * np.pi * 20, rel=1e-3)

    @pytest.mark.parametrize("file_name", ["Monza.csv", "Monza_raceline.csv", "Silverstone.csv",
                                           "Silverstone_raceline.csv", "Spielberg.csv",
                                           "Spielberg_raceline.csv"])
    def test_bundled_tumftm_files_are_guessed_closed(self, tracks_dir, file_name):
        assert load_path(tracks_dir / file_name, spacing=1.0).closed

    def test_keyword_overrides_the_guess(self, tmp_path):
        angle = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        loop = write(tmp_path, "".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f}\n"
                                       for a in angle), "Loop.csv")
        opened = load_path(loop, closed=False)
        assert not opened.closed
        assert opened.length == pytest.approx(2 * np.pi * 20 * 39 / 40, rel=1e-3)
        arc = np.linspace(0.0, 1.5 * np.pi, 40)  # three quarters: ends 28 m apart
        rows = "".join(f"{20 * np.cos(a):.6f},{20 * np.sin(a):.6f},4.0,5.0\n" for a in arc)
        file = write(tmp_path, CENTRE_HEADER + rows, "Arc.csv")
        assert not load_tumftm(file).closed
        assert load_tumftm(file, closed=True).closed

    def test_forced_closed_straight_line_names_the_reversal(self, tmp_path):
        rows = "".join(f"{5.0 * k:.1f},1.0\n" for k in range(21))
        file = write(tmp_path, "# x_m,y_m\n" + rows, "Straight.csv")
        with pytest.raises(TrackFormatError, match=r"line 22: .*reverses.*\(100, 1\)") as caught:
            load_path(file, closed=True)
        assert caught.value.line == 22


def f1tenth_text(path, psi_from_y_axis=True, repeat_first=True, extra_header=""):
    """An F1TENTH / TUM-optimiser race line file made from a Path."""
    psi = path.heading - (np.pi / 2 if psi_from_y_axis else 0.0)
    psi = (psi + np.pi) % (2 * np.pi) - np.pi
    rows = [
        f"{s:.7f}; {x:.7f}; {y:.7f}; {p:.7f}; {k:.7f}; {v:.7f}; 0.0000000"
        for s, x, y, p, k, v in zip(
            path.s, path.x, path.y, psi, path.curvature, path.v_ref, strict=True
        )
    ]
    if repeat_first:
        rows.append(
            f"{path.length:.7f}; {path.x[0]:.7f}; {path.y[0]:.7f}; {psi[0]:.7f}; "
            f"{path.curvature[0]:.7f}; {path.v_ref[0]:.7f}; 0.0000000"
        )
    header = "# 26815e17-1d5c-4ef3-9420-b0fa03b8fae9\n# 603fd3987364b09f9aacb70d1ed12c268e24dd56\n"
    return (
        header
        + extra_header
        + "# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n"
        + "\n".join(rows)
        + "\n"
    )


class TestF1tenthRaceline:
    @pytest.mark.parametrize("psi_from_y_axis", [True, False])
    def test_heading_curvature_and_speed(self, tmp_path, psi_from_y_axis):
        reference = circle(radius=12.0, spacing=0.2).with_speed(lambda s: 3.0 + s / 100)
        file = write(tmp_path, f1tenth_text(reference, psi_from_y_axis), "Loop_raceline.csv")
        path = load_f1tenth_raceline(file)
        assert path.closed and len(path) == len(reference)
        assert path.length == pytest.approx(reference.length, rel=1e-6)
        np.testing.assert_allclose(
            path.heading - path.heading[0], reference.heading - reference.heading[0], atol=1e-6
        )
        assert path.heading[0] == pytest.approx(np.pi / 2, abs=1e-6)  # starts at (12, 0) heading +y
        np.testing.assert_allclose(path.curvature, 1 / 12.0, atol=1e-6)
        np.testing.assert_allclose(path.v_ref, reference.v_ref, atol=1e-6)
        assert load_path(file).length == pytest.approx(path.length)
        np.testing.assert_allclose(load_path(file, speed=2.0).v_ref, 2.0)

    def test_open_line_without_repeat(self, tmp_path):
        reference = circle(radius=12.0, spacing=0.2)
        quarter = reference.s < reference.length / 4
        text = f1tenth_text(reference, repeat_first=False)
        lines = text.splitlines()
        kept = lines[:3] + lines[3:][: int(quarter.sum())]
        path = load_f1tenth_raceline(write(tmp_path, "\n".join(kept) + "\n"))
        assert not path.closed
        assert path.length == pytest.approx(reference.s[quarter][-1], rel=1e-6)

    def test_real_file_excerpts_in_both_psi_conventions(self, tmp_path):
        """First rows of f1tenth_racetracks Monza_raceline.csv (psi from +y) and its
        _newconv twin (psi from +x).
        """
        header = (
            "# 26815e17-1d5c-4ef3-9420-b0fa03b8fae9\n# 603fd3987364b09f9aacb70d1ed12c268e24dd56\n"
            "# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n"
        )
        old_convention = header + (
            "0.0000000; -0.6562914; 0.1421486; -0.0681187; -0.0035463; 8.0000000; 0.0000000\n"
            "0.1999859; -0.6426086; 0.3416661; -0.0688241; -0.0035075; 8.0000000; 0.0000000\n"
            "0.3999718; -0.6287859; 0.5411737; -0.0695216; -0.0034686; 8.0000000; 0.0000000\n"
            "0.5999577; -0.6148248; 0.7406717; -0.0702114; -0.0034298; 8.0000000; 0.0000000\n"
            "0.7999437; -0.6007269; 0.9401601; -0.0708935; -0.0033911; 8.0000000; 0.0000000\n"
        )
        new_convention = header + (
            "0.0000000;-0.6562914;0.1421486;1.5026776;-0.0035463;8.0000000;0.0000000\n"
            "0.1999859;-0.6426086;0.3416661;1.5019722;-0.0035075;8.0000000;0.0000000\n"
            "0.3999718;-0.6287859;0.5411737;1.5012747;-0.0034686;8.0000000;0.0000000\n"
            "0.5999577;-0.6148248;0.7406717;1.5005849;-0.0034298;8.0000000;0.0000000\n"
            "0.7999437;-0.6007269;0.9401601;1.4999028;-0.0033911;8.0000000;0.0000000\n"
        )
        old_path = load_path(write(tmp_path, old_convention, "old.csv"))
        new_path = load_path(write(tmp_path, new_convention, "new.csv"))
        chord = np.arctan2(0.3416661 - 0.1421486, -0.6426086 + 0.6562914)
        for path in (old_path, new_path):
            assert not path.closed and len(path) == 5
            assert path.heading[0] == pytest.approx(
                chord, abs=2e-3
            )  # heading ~ +y, slightly left of it
            assert path.curvature[0] == pytest.approx(
                -0.0035463
            )  # turning right: heading decreases
            np.testing.assert_allclose(path.v_ref, 8.0)
        np.testing.assert_allclose(old_path.heading, new_path.heading, atol=1e-6)

    def test_width_columns_are_kept(self, tmp_path):
        reference = circle(radius=12.0, spacing=0.5)
        lines = f1tenth_text(reference).splitlines()
        lines[2] += "; w_tr_right_m; w_tr_left_m"
        lines[3:] = [line + "; 1.5; 2.5" for line in lines[3:]]
        path = load_path(write(tmp_path, "\n".join(lines) + "\n"))
        np.testing.assert_allclose(path.width_right, 1.5)
        np.testing.assert_allclose(path.width_left, 2.5)

    def test_psi_in_no_known_convention_is_rejected(self, tmp_path):
        reference = circle(radius=12.0, spacing=0.2)
        text = f1tenth_text(reference.with_speed(1.0))
        lines = text.splitlines()
        scrambled = [
            line if line.startswith("#") else _replace_field(line, 3, "2.5") for line in lines
        ]
        with pytest.raises(TrackFormatError, match="psi_rad"):
            load_f1tenth_raceline(write(tmp_path, "\n".join(scrambled) + "\n"))

    def test_kappa_contradicting_psi_names_the_first_bad_line(self, tmp_path):
        """kappa_radpm with the wrong sign from data row 50 on (the psi_rad and x,y columns
        still describe the 12 m circle): loaded silently, it gave the controllers a
        curvature feedforward the wrong way round."""
        reference = circle(radius=12.0, spacing=0.2)
        lines = f1tenth_text(reference).splitlines()
        first_data = 3  # two comment lines and the header
        bad_from = first_data + 50
        lines[bad_from:] = [_replace_field(line, 4, f"{-float(line.split(';')[4]):.7f}")
                            for line in lines[bad_from:]]
        with pytest.raises(TrackFormatError, match="kappa_radpm") as caught:
            load_f1tenth_raceline(write(tmp_path, "\n".join(lines) + "\n"))
        assert caught.value.line == bad_from + 1  # 1-based
        assert "\n" not in str(caught.value)

    @pytest.mark.parametrize("scale", [0.0, 2.0])
    def test_kappa_off_by_a_factor_is_rejected(self, tmp_path, scale):
        reference = circle(radius=12.0, spacing=0.2)
        lines = f1tenth_text(reference).splitlines()
        lines[3:] = [_replace_field(line, 4, f"{scale * float(line.split(';')[4]):.7f}")
                     for line in lines[3:]]
        with pytest.raises(TrackFormatError, match="kappa_radpm"):
            load_f1tenth_raceline(write(tmp_path, "\n".join(lines) + "\n"))

    @pytest.mark.parametrize("psi_from_y_axis", [True, False])
    def test_psi_contradicting_the_points_names_its_line(self, tmp_path, psi_from_y_axis):
        reference = circle(radius=12.0, spacing=0.2)
        lines = f1tenth_text(reference, psi_from_y_axis).splitlines()
        bad = 3 + 30
        lines[bad] = _replace_field(lines[bad], 3, f"{float(lines[bad].split(';')[3]) + 0.6:.7f}")
        with pytest.raises(TrackFormatError, match="psi_rad") as caught:
            load_f1tenth_raceline(write(tmp_path, "\n".join(lines) + "\n"))
        assert caught.value.line == bad + 1

    def test_real_corners_and_noisy_kappa_pass_the_checks(self, tmp_path):
        """A corner of f1tenth_racetracks Spielberg_raceline.csv (psi from +y, kappa down to
        -0.15 rad/m) and the end of Austin_raceline.csv (psi from +x in [0, 2 pi), kappa
        jumping by 3e-4 rad/m from one row to the next) load."""
        header = "# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n"
        spielberg = header + (
            "33.9930580; -33.0016435; -8.5801511; 1.3581118; -0.1361847; 8.0000000; 0.0000000\n"
            "34.1930172; -33.1965145; -8.5352512; 1.3304139; -0.1408404; 8.0000000; 0.0000000\n"
            "34.3929764; -33.3900054; -8.4848914; 1.3017780; -0.1456162; 8.0000000; 0.0000000\n"
            "34.5929355; -33.5819657; -8.4289187; 1.2722684; -0.1490357; 8.0000000; 0.0000000\n"
            "34.7928947; -33.7721723; -8.3672515; 1.2421954; -0.1517739; 8.0000000; 0.0000000\n"
            "34.9928539; -33.9604004; -8.2998481; 1.2115821; -0.1535787; 8.0000000; 0.0000000\n"
            "35.1928130; -34.1464911; -8.2267195; 1.1812759; -0.1495696; 8.0000000; 0.0000000\n"
            "35.3927722; -34.3303225; -8.1480539; 1.1517609; -0.1456535; 8.0000000; 0.0000000\n"
            "35.5927314; -34.5117681; -8.0640782; 1.1230636; -0.1411925; 8.0000000; 0.0000000\n"
            "35.7926905; -34.6907816; -7.9750089; 1.0953052; -0.1364693; 8.0000000; 0.0000000\n"
        )
        austin = header + (
            "41.3928013;32.4747243;-25.8281273;5.6269623;-0.0001304;8.0000000;0.0000000\n"
            "41.5927665;32.6331554;-25.9501340;5.6269328;-0.0001649;8.0000000;-3.3679880\n"
            "41.7927317;32.7915826;-26.0721460;5.6268963;-0.0002006;7.9153673;-5.5434895\n"
            "41.9926970;32.9500050;-26.1941644;5.6268526;-0.0002377;7.7740613;-5.5587703\n"
            "42.1926622;33.1084211;-26.3161901;5.6268006;-0.0002825;7.6297383;-5.5751304\n"
            "42.3926274;33.2668308;-26.4382250;5.6267396;-0.0003273;7.4821951;-5.5930687\n"
            "42.5925926;33.4252264;-26.5602643;5.6266933;-0.0000156;7.3311939;-5.6316102\n"
        )
        corner = load_f1tenth_raceline(write(tmp_path, spielberg, "corner.csv"))
        assert corner.curvature.min() == pytest.approx(-0.1535787)
        assert corner.heading[-1] - corner.heading[0] == pytest.approx(1.0953052 - 1.3581118)
        end = load_f1tenth_raceline(write(tmp_path, austin, "end.csv"))
        chord = np.arctan2(-25.9501340 + 25.8281273, 32.6331554 - 32.4747243)
        assert np.cos(end.heading[0] - chord) == pytest.approx(1.0, abs=1e-6)  # psi from +x


def _replace_field(line, index, value):
    fields = line.split(";")
    fields[index] = " " + value
    return ";".join(fields)


CENTRE_HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m\n"
GOOD_ROWS = [
    "0.0,0.0,5.0,5.0",
    "10.0,0.0,5.0,5.0",
    "10.0,10.0,5.0,5.0",
    "0.0,10.0,5.0,5.0",
    "-2.0,5.0,5.0,5.0",
]


class TestMalformedFiles:
    @pytest.mark.parametrize(
        "rows, bad_line, message",
        [
            (GOOD_ROWS[:2] + ["10.0,10.0,5.0"] + GOOD_ROWS[3:], 4, "expected 4 values"),
            (
                GOOD_ROWS[:3] + ["0.0,ten,5.0,5.0"] + GOOD_ROWS[4:],
                5,
                "y_m value 'ten' is not a number",
            ),
            (
                GOOD_ROWS[:1] + ["nan,0.0,5.0,5.0"] + GOOD_ROWS[2:],
                3,
                "x_m value 'nan' is not finite",
            ),
            (
                GOOD_ROWS[:4] + ["-2.0,5.0,-1.0,5.0"],
                6,
                "w_tr_right_m value '-1.0' must not be negative",
            ),
            (GOOD_ROWS[:3], 4, "only 3 data rows"),
        ],
    )
    def test_bad_rows_name_file_and_line(self, tmp_path, rows, bad_line, message):
        file = write(tmp_path, CENTRE_HEADER + "\n".join(rows) + "\n", "Broken.csv")
        for loader in (load_tumftm, load_path):
            with pytest.raises(TrackFormatError, match=message) as caught:
                loader(file)
            assert caught.value.line == bad_line
            assert str(caught.value).startswith(f"{file}, line {bad_line}: ")

    def test_empty_file(self, tmp_path):
        file = write(tmp_path, "", "Empty.csv")
        for loader in (load_tumftm, load_tumftm_raceline, load_f1tenth_raceline, load_path):
            with pytest.raises(TrackFormatError, match="Empty.csv, line 1: file is empty"):
                loader(file)

    def test_header_only(self, tmp_path):
        with pytest.raises(TrackFormatError, match="line 1: file has no data rows"):
            load_tumftm(write(tmp_path, CENTRE_HEADER))

    def test_missing_file(self, tmp_path):
        missing = tmp_path / "Nowhere.csv"
        with pytest.raises(TrackFormatError, match="Nowhere.csv: file not found") as caught:
            load_path(missing)
        assert caught.value.line is None
        assert isinstance(caught.value, ValueError)

    def test_wrong_format_for_loader(self, tmp_path):
        raceline = write(
            tmp_path, "# x_m,y_m\n" + "\n".join(r.rsplit(",", 2)[0] for r in GOOD_ROWS) + "\n"
        )
        with pytest.raises(TrackFormatError, match="line 1: a TUMFTM centre line needs columns"):
            load_tumftm(raceline)
        assert load_path(raceline).width_left is None

    def test_f1tenth_row_with_missing_column(self, tmp_path):
        text = f1tenth_text(circle(radius=12.0, spacing=0.5))
        lines = text.splitlines()
        lines[10] = lines[10].rsplit(";", 1)[0]
        with pytest.raises(TrackFormatError, match=r"line 11: expected 7 values .* found 6"):
            load_path(write(tmp_path, "\n".join(lines) + "\n"))

    def test_degenerate_geometry(self, tmp_path):
        rows = ["1.0,1.0,5.0,5.0"] * 6
        with pytest.raises(
            TrackFormatError,
            match="data do not form a usable path: a path needs at least 4 distinct points",
        ):
            load_tumftm(write(tmp_path, CENTRE_HEADER + "\n".join(rows) + "\n"))

    def test_unrecognised_format(self, tmp_path):
        with pytest.raises(TrackFormatError, match="line 1: unrecognised track format"):
            load_path(write(tmp_path, "1,2,3\n4,5,6\n"))
