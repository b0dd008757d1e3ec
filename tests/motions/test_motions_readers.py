"""Readers: the two shared PEER records, hand-edited headers, text and CSV, every bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shaketable.errors import MotionError
from shaketable.motions.readers import GroundMotion, read, read_at2, read_csv, read_two_column
from shaketable.units import G

SHARED = Path(__file__).parents[2] / ".." / "shared" / "motions"
KOBE_JMA = SHARED / "RSN1106_KOBE_KJM000.AT2"
CHALFANT = SHARED / "RSN558_CHALFANT.A_A-ZAK270.AT2"


def shared(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"shared record {path.name} not available (expected in {SHARED.resolve()})")
    return path


@pytest.mark.shared_records
@pytest.mark.parametrize(
    ("path", "npts", "dt", "pga_g"),
    [(KOBE_JMA, 7500, 0.020, 0.834), (CHALFANT, 7999, 0.005, 0.447)],
    ids=["kobe-jma", "chalfant"],
)
def test_shared_at2_records(path: Path, npts: int, dt: float, pga_g: float) -> None:
    gm = read(shared(path))
    assert gm.npts == npts
    assert gm.dt_s == pytest.approx(dt, rel=1e-12)
    assert round(gm.pga_g, 3) == pga_g
    # SI at the reader: the array is m/s^2, not g.
    assert gm.pga_m_s2 == pytest.approx(pga_g * G, rel=2e-3)
    assert gm.metadata["units_in_file"] == "g"
    assert gm.metadata["format"] == "PEER AT2 (new header)"


@pytest.mark.shared_records
def test_shared_values_match_file_text() -> None:
    gm = read(shared(KOBE_JMA))
    # First and last values as printed in the file (line 5 and the last line).
    assert gm.accel_m_s2[0] == pytest.approx(-0.1416764e-03 * G, rel=1e-12)
    assert gm.accel_m_s2[-1] == pytest.approx(0.1754978e-04 * G, rel=1e-12)


def _at2(
    tmp_path: Path,
    header4: str,
    values: list[str],
    per_line: int = 5,
    name: str = "rec.AT2",
    units: str = "G",
) -> Path:
    lines = [
        "PEER NGA STRONG MOTION DATABASE RECORD",
        "Test quake, 1/1/2000, Station, 090",
        f"ACCELERATION TIME SERIES IN UNITS OF {units}",
        header4,
    ]
    for i in range(0, len(values), per_line):
        lines.append("  " + "  ".join(values[i : i + per_line]))
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


VALUES = [f"{v: .7E}" for v in np.sin(np.arange(12) * 0.5) * 0.1]


@pytest.mark.parametrize(
    ("header", "style"),
    [
        ("NPTS=     12, DT=   .0100 SEC,", "new"),
        ("NPTS =     12 , DT =   .010 SEC ,     ", "new"),
        ("NPTS=12,DT=.01 SEC", "new"),
        ("   12    0.0100    NPTS, DT", "old"),
        ("12 .01 SEC NPTS, DT", "old"),
    ],
)
def test_at2_header_variants_and_short_last_line(tmp_path: Path, header: str, style: str) -> None:
    gm = read(_at2(tmp_path, header, VALUES))  # 12 values at 5 a line: last line holds 2
    assert gm.npts == 12
    assert gm.dt_s == pytest.approx(0.01)
    assert gm.metadata["format"] == f"PEER AT2 ({style} header)"
    np.testing.assert_allclose(gm.accel_m_s2, np.array(VALUES, dtype=float) * G, rtol=1e-12)


def test_at2_glued_fortran_values_and_units(tmp_path: Path) -> None:
    p = _at2(tmp_path, "NPTS= 4, DT= .01 SEC", [], units="CM/S/S")
    p.write_text(p.read_text() + "  .1000000E+01-.2000000E+01  .3000000D+01  -4.0\n")
    gm = read_at2(p)
    np.testing.assert_allclose(gm.accel_m_s2, [0.01, -0.02, 0.03, -0.04])


def _one_line_error(exc: pytest.ExceptionInfo[MotionError], path: Path | str, *words: str) -> None:
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(Path(path).name) in msg
    for w in words:
        assert w.lower() in msg.lower(), msg


def test_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "absent.AT2"
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "not found", "check the path")


@pytest.mark.parametrize("content", ["", "   \n\n  \n"])
@pytest.mark.parametrize("name", ["e.AT2", "e.txt", "e.csv"])
def test_empty_file(tmp_path: Path, content: str, name: str) -> None:
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "empty")


def test_comments_only_text_is_empty(tmp_path: Path) -> None:
    p = tmp_path / "c.txt"
    p.write_text("# nothing here\n# still nothing\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "empty")


@pytest.mark.parametrize(
    ("header", "values", "words"),
    [
        ("NPTS=     15, DT=   .0100 SEC,", VALUES, ("truncated", "NPTS = 15", "12")),
        ("NPTS=     10, DT=   .0100 SEC,", VALUES, ("more than", "NPTS = 10", "12")),
        (
            "NPTS=     12, DT=   .0100 SEC,",
            [*VALUES[:4], "1.2.3", *VALUES[5:]],
            ("line 5", "'1.2.3'"),
        ),
        ("NPTS=     12, DT=   .0100 SEC,", [*VALUES[:7], "abc", *VALUES[8:]], ("not a number",)),
        ("NPTS=     12, DT=   .0100 SEC,", [*VALUES[:6], "NaN", *VALUES[7:]], ("not finite",)),
        ("NPTS=     12, DT=   .0100 SEC,", [*VALUES[:11], "-Infinity"], ("not finite",)),
        ("NPTS=   12.5, DT=   .0100 SEC,", VALUES, ("NPTS = 12.5", "whole number")),
        ("NPTS=      0, DT=   .0100 SEC,", VALUES, ("NPTS = 0",)),
        ("NPTS=     12, DT=   .0000 SEC,", VALUES, ("DT = .0000", "> 0")),
        ("NPTS=     12, DT=  -.0100 SEC,", VALUES, ("DT = -.0100", "> 0")),
        ("12 points at 0.01 s", VALUES, ("NPTS", "not a PEER AT2")),
    ],
    ids=[
        "truncated",
        "too-many",
        "malformed",
        "word",
        "nan",
        "inf",
        "npts-fraction",
        "npts-zero",
        "dt-zero",
        "dt-negative",
        "no-header",
    ],
)
def test_at2_errors(tmp_path: Path, header: str, values: list[str], words: tuple[str, ...]) -> None:
    p = _at2(tmp_path, header, values)
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, *words)


def test_at2_short_line_in_the_middle_disagrees_with_npts(tmp_path: Path) -> None:
    # 12 values, but laid out 5 / 3 / 4: a piece is missing in line 6 even though NPTS = 12
    # might be satisfied by extra values elsewhere.
    p = tmp_path / "mid.AT2"
    body = [
        "  " + "  ".join(VALUES[0:5]),
        "  " + "  ".join(VALUES[5:8]),
        "  " + "  ".join(VALUES[8:12]),
    ]
    p.write_text(
        "A\nB\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS= 12, DT= .01 SEC\n"
        + "\n".join(body)
        + "\n"
    )
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "line 6", "only the last data line may be short")


def test_at2_units_contradiction(tmp_path: Path) -> None:
    p = _at2(tmp_path, "NPTS= 12, DT= .01 SEC", VALUES)
    with pytest.raises(MotionError) as exc:
        read(p, units="m/s^2")
    _one_line_error(exc, p, "header says", "omit the units option")


def test_unknown_extension(tmp_path: Path) -> None:
    p = tmp_path / "rec.xyz"
    p.write_text("0 0\n0.01 0.1\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "unknown record format", ".xyz", "two-column")
    # ... and the explicit format reads it.
    assert read(p, format="two-column").npts == 2


def test_unknown_format_name(tmp_path: Path) -> None:
    p = tmp_path / "rec.txt"
    p.write_text("0 0\n0.01 0.1\n")
    with pytest.raises(MotionError, match="format 'smc' not known"):
        read(p, format="smc")


# --- two-column ------------------------------------------------------------------------------


def test_two_column_whitespace_comments_header_default_g(tmp_path: Path) -> None:
    p = tmp_path / "tc.txt"
    p.write_text(
        "# exported by hand\ntime acc\n0.00  0.0\n0.01  0.5   # the peak\n\n0.02 -0.25\n0.03  0.0\n"
    )
    gm = read(p)
    assert gm.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(gm.accel_m_s2, np.array([0.0, 0.5, -0.25, 0.0]) * G)
    assert gm.metadata["format"] == "two-column text"
    assert gm.name == "tc"


def test_two_column_comma_and_si_units(tmp_path: Path) -> None:
    p = tmp_path / "tc.dat"
    p.write_text("0.000,1.0\n0.005,-2.0\n0.010,3.0\n")
    gm = read_two_column(p, units="m/s^2")
    assert gm.dt_s == pytest.approx(0.005)
    np.testing.assert_allclose(gm.accel_m_s2, [1.0, -2.0, 3.0])


def test_two_column_header_units(tmp_path: Path) -> None:
    p = tmp_path / "tc.txt"
    p.write_text("t_s accel_m_s2\n0 1\n0.01 2\n0.02 3\n")
    np.testing.assert_allclose(read(p).accel_m_s2, [1.0, 2.0, 3.0])  # header says SI
    with pytest.raises(MotionError, match="header says"):
        read(p, units="g")


def test_two_column_printed_times_jitter_is_uniform(tmp_path: Path) -> None:
    # dt = 1/300 s printed to 6 decimals: steps jitter by 1e-6 s, which is not non-uniform.
    t = np.arange(50) / 300.0
    p = tmp_path / "j.txt"
    p.write_text("".join(f"{ti:.6f} {0.01 * i}\n" for i, ti in enumerate(t)))
    assert read(p).dt_s == pytest.approx(1 / 300.0, rel=1e-5)


@pytest.mark.parametrize(
    ("rows", "words"),
    [
        ("0 0\n0.01 1\n0.03 2\n0.04 3\n0.05 4\n", ("not uniform", "resample")),
        ("0 0\n0.01 1\n0.01 2\n0.02 3\n", ("does not increase", "non-positive time step")),
        ("0 0\n0.01 1\n0.005 2\n", ("does not increase",)),
        ("0 0\n0.01 1 7\n", ("line 2", "3 values", "expected 2")),
        ("0 0\n0.01 x1\n", ("line 2", "'x1'", "not a number")),
        ("0 0\n0.01 nan\n0.02 0\n", ("line 2", "not finite")),
        ("0 0\n", ("only 1 sample",)),
    ],
    ids=["gap", "repeat", "backwards", "three-columns", "malformed", "nan", "one-row"],
)
def test_two_column_errors(tmp_path: Path, rows: str, words: tuple[str, ...]) -> None:
    p = tmp_path / "bad.txt"
    p.write_text(rows)
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, *words)


# --- CSV -------------------------------------------------------------------------------------


def test_csv_named_columns_extra_columns_and_units(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text(
        "# from a logger\nindex,time_s,accel_g,velocity\n0,0.0,0.1,9\n1,0.02,-0.2,9\n2,0.04,0.3,9\n"
    )
    gm = read(p)
    assert gm.dt_s == pytest.approx(0.02)
    np.testing.assert_allclose(gm.accel_m_s2, np.array([0.1, -0.2, 0.3]) * G)
    assert gm.metadata["columns"] == ["time_s", "accel_g"]


def test_csv_units_in_brackets(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text("Time (s), Acceleration (m/s^2)\n0, 1\n0.01, 2\n")
    np.testing.assert_allclose(read_csv(p).accel_m_s2, [1.0, 2.0])


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("when,acc\n0,1\n0.01,2\n", ("lacks a time column",)),
        ("time,foo\n0,1\n0.01,2\n", ("lacks a acceleration column",)),
        ("time,acc\n", ("no data rows",)),
        ("time,acc\n0,1\n0.01\n", ("line 3", "1 fields")),
        ("time,acc\n0,1\n0.01,inf\n", ("line 3", "not finite")),
        ("time,acc\n0,1\n0.01,1e\n", ("line 3", "'1e'")),
        ("time,acc\n0,1\n0.01,2\n0.04,3\n0.05,4\n", ("not uniform",)),
    ],
    ids=["no-time", "no-acc", "no-rows", "short-row", "inf", "malformed", "non-uniform"],
)
def test_csv_errors(tmp_path: Path, text: str, words: tuple[str, ...]) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, *words)


# --- the GroundMotion object -----------------------------------------------------------------


def test_ground_motion_is_frozen_and_validated() -> None:
    src = np.array([0.0, 1.0, -1.0])
    gm = GroundMotion("x", 0.01, src)
    src[1] = 99.0  # a copy was taken
    assert gm.accel_m_s2[1] == 1.0
    with pytest.raises(ValueError):
        gm.accel_m_s2[0] = 5.0
    with pytest.raises(AttributeError):
        gm.dt_s = 0.02  # type: ignore[misc]
    for bad in (0.0, -0.01, float("nan")):
        with pytest.raises(MotionError, match="dt_s"):
            GroundMotion("x", bad, src)
    with pytest.raises(MotionError, match="expected finite values"):
        GroundMotion("x", 0.01, np.array([0.0, np.inf]))
    with pytest.raises(MotionError, match="1-D"):
        GroundMotion("x", 0.01, np.zeros((2, 2)))


# --- files as record collections and spreadsheets write them -----------------------------------


def test_two_column_with_descriptive_lines_before_the_column_header(tmp_path: Path) -> None:
    # Written here, in the layout several record collections ship: a title, the station and
    # the sampling in words, then a column header stating the units, then the data.
    p = tmp_path / "kobe station record.txt"
    p.write_text(
        "Kobe earthquake, 17 January 1995, 05:46 JST\n"
        "Station: a test station, component EW (090)\n"
        "Sampling: 100 samples per second, 4 samples\n"
        "Time[s]     Accel[g]\n"
        "0.00   0.000\n0.01   0.125\n0.02  -0.250\n0.03   0.000\n"
    )
    gm = read(p)
    assert gm.npts == 4 and gm.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(gm.accel_m_s2, np.array([0.0, 0.125, -0.25, 0.0]) * G)
    assert gm.metadata["header"] == "Time[s]     Accel[g]"
    assert len(gm.metadata["preamble"]) == 4


def test_two_column_header_units_in_brackets_are_used(tmp_path: Path) -> None:
    p = tmp_path / "r.txt"
    p.write_text("Test record\nTime [s]   Acceleration [cm/s^2]\n0 100\n0.01 -50\n0.02 0\n")
    np.testing.assert_allclose(read(p).accel_m_s2, [1.0, -0.5, 0.0])


def test_two_column_bad_first_data_row_is_still_an_error(tmp_path: Path) -> None:
    p = tmp_path / "r.txt"
    p.write_text("Time[s] Accel[g]\n0.00 abc\n0.01 0.1\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "line 2", "'abc'")


@pytest.mark.parametrize(
    "rows",
    ["0,00;0,10\n0,01;-0,20\n0,02;0,30\n", "0,00\t0,10\n0,01\t-0,20\n0,02\t0,30\n",
     "0,00 0,10\n0,01 -0,20\n0,02 0,30\n", "0.00, 0.10\n0.01, -0.20\n0.02, 0.30\n"],
    ids=["semicolon", "tab", "space", "comma-space"],
)
def test_two_column_separators_and_decimal_commas(tmp_path: Path, rows: str) -> None:
    p = tmp_path / "r.txt"
    p.write_text("time acc\n" + rows)
    gm = read(p)
    assert gm.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(gm.accel_m_s2, np.array([0.1, -0.2, 0.3]) * G)


def test_csv_with_a_utf8_byte_order_mark(tmp_path: Path) -> None:
    p = tmp_path / "excel.csv"
    p.write_bytes(b"\xef\xbb\xbftime_s,accel_g\r\n0,0.1\r\n0.01,0.2\r\n0.02,-0.1\r\n")
    gm = read(p)
    assert gm.metadata["columns"] == ["time_s", "accel_g"]
    np.testing.assert_allclose(gm.accel_m_s2, np.array([0.1, 0.2, -0.1]) * G)


def test_csv_semicolons_and_decimal_commas(tmp_path: Path) -> None:
    p = tmp_path / "europe.csv"
    p.write_bytes("\ufefftime_s;accel_m_s2;note\n0,00;1,5;a\n0,01;-2,25;b\n0,02;0,0;\n"
                  .encode())
    gm = read(p)
    assert gm.dt_s == pytest.approx(0.01)
    np.testing.assert_allclose(gm.accel_m_s2, [1.5, -2.25, 0.0])
    assert gm.metadata["separator"] == ";"


def test_csv_decimal_commas_in_a_comma_separated_file_are_refused(tmp_path: Path) -> None:
    p = tmp_path / "ambiguous.csv"
    p.write_text("time,acc\n0,00,0,10\n0,01,0,20\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "line 2", "4 fields", "decimal commas", "';'")


def test_csv_missing_column_message_shows_the_separator(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text("zeit\tbeschl\n0\t1\n0.01\t2\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "'zeit'", "'\\t'", "lacks a time column")


@pytest.mark.parametrize(
    ("spelling", "factor"),
    [("G", G), ("CM/SEC**2", 0.01), ("CM/S^2", 0.01), ("CM/S/S", 0.01), ("CM/SEC/SEC", 0.01),
     ("GAL", 0.01), ("M/S2", 1.0), ("M/SEC**2", 1.0), ("M/S/S", 1.0), ("MM/S^2", 1e-3),
     ("cm/s²", 0.01)],
)
def test_at2_unit_spellings(tmp_path: Path, spelling: str, factor: float) -> None:
    p = _at2(tmp_path, "NPTS= 12, DT= .01 SEC", VALUES, units=spelling)
    gm = read(p)
    np.testing.assert_allclose(gm.accel_m_s2, np.array([float(v) for v in VALUES]) * factor)


def test_at2_velocity_units_are_refused(tmp_path: Path) -> None:
    p = _at2(tmp_path, "NPTS= 12, DT= .01 SEC", VALUES, units="CM/SEC")
    with pytest.raises(MotionError) as exc:
        read(p)
    _one_line_error(exc, p, "'cm/s'", "acceleration records only")


def test_messages_show_plain_numbers(tmp_path: Path) -> None:
    p = tmp_path / "r.txt"
    p.write_text("0 0\n0.01 1\n0.005 2\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    assert "np.float64" not in str(exc.value) and "time 0.005 does not increase" in str(exc.value)
    p.write_text("0 0\n0.01 1\n0.03 2\n0.04 3\n0.05 4\n")
    with pytest.raises(MotionError) as exc:
        read(p)
    assert "np.float64" not in str(exc.value) and "time 0.03 is" in str(exc.value)


def test_a_sample_beyond_any_ground_motion_is_refused(tmp_path):
    from shaketable.errors import MotionError
    from shaketable.motions.library import load

    p = tmp_path / "huge.txt"
    p.write_text("time acc\n0 0\n0.01 1e300\n0.02 -1e300\n0.03 0.5\n0.04 0\n")
    with pytest.raises(MotionError, match=r"sample 1 is 1e\+300 g: expected a ground "
                                          r"acceleration below 100 g"):
        load(str(p))


def test_a_record_sampled_too_coarsely_names_its_time_step(tmp_path, cli_in_process):
    p = tmp_path / "coarse.txt"
    p.write_text("time acc\n0 0\n100 0.1\n200 -0.1\n300 0.05\n400 0\n")
    r = cli_in_process("run", "--motion", str(p), "--out", str(tmp_path / "o"))
    assert r.returncode == 2, r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "time step dt = 100 s" in line and "highpass_hz" not in line  # not an option of run
