"""Text exports written on a locale with a decimal comma (German DaVis, spreadsheets): the
decimal separator is told from the data, both styles load to the same arrays, and a file that
mixes the styles, or whose style cannot be told, is an error naming the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from oslkit_plugins.piv import PivFileError, PivFormat, PivFormatError, detect_format, read_series

from _piv_testdata import to_decimal_comma, write_davis_txt, write_openpiv


def _field(ny=4, nx=5, seed=1):
    rng = np.random.default_rng(seed)
    u, v = rng.normal(0.5, 0.3, (ny, nx)), rng.normal(0.0, 0.3, (ny, nx))
    v[1, 2] = 3.17294e-05            # written as 3,17294e-005 with a decimal comma
    return u, v


def _load(path: Path):
    return read_series(path).frames


# ----------------------------------------------------------------------------- the rule
@pytest.mark.parametrize("block, decimal", [
    ("1.0, 2.0, 3.0, 4.0\n", "."),                  # TSI Insight: commas separate fields
    ("1.0,2.0,3.0,4.0\n", "."),
    ("16,16,0,0\n", "."),                           # two commas in a token: separators
    ("16 16 0 0\n1.5 2 3 4\n", "."),
    ("1,5\t2,5\t0\t0\n", ","),
    ("1,5;2,5;0,1;0,2\n", ","),                     # a German spreadsheet's CSV
    ("1,5 2,5 0,1 0,2\n", ","),
    ("0\t0\t0\t0\n-14,9635\t32,4113\t0\t-0\n9,25759\t29,9271\t-0,00993483\t3,17294e-005\n", ","),
])
def test_decimal_separator_is_told_from_the_data(block, decimal):
    from oslkit_plugins.piv.text import detect_decimal

    assert detect_decimal(Path("f.txt"), block, 1) == decimal


def test_comma_decimal_with_an_exponent():
    from oslkit_plugins.piv.text import parse_table

    rows = "9,25759\t29,9271\t-0,00993483\t3,17294e-005\n-14,9635\t32,4113\t0\t-0\n"
    data = parse_table(Path("f.txt"), rows, 2)
    assert data.shape == (2, 4)
    assert data[0, 3] == pytest.approx(3.17294e-05, rel=1e-12)
    assert data[0].tolist() == pytest.approx([9.25759, 29.9271, -0.00993483, 3.17294e-05])
    # the line-by-line path (a blank line in the block) reads the same numbers
    np.testing.assert_array_equal(parse_table(Path("f.txt"), rows.replace("\n", "\n\n", 1), 2),
                                  data)


# ----------------------------------------------------------------------------- OpenPIV / columns
@pytest.mark.parametrize("delimiter", ["\t", ";", " "], ids=["tab", "semicolon", "space"])
def test_openpiv_columns_with_decimal_commas_load_like_decimal_points(tmp_path, delimiter):
    """Integer pixel coordinates and comma-decimal velocities: read before as 6 columns
    (x y u v flags mask) — silently wrong; now the same frame as the dot file."""
    u, v = _field()
    mask = np.zeros_like(u)
    mask[0, 1] = 1
    dot = write_openpiv(tmp_path / "dot.txt", u, v, mask)
    comma = write_openpiv(tmp_path / "comma.txt", u, v, mask, decimal=",", delimiter=delimiter)
    assert "3,17294e-005" in comma.read_text()
    assert detect_format(comma) == PivFormat.openpiv
    a, b = _load(dot), _load(comma)
    np.testing.assert_array_equal(b.valid, a.valid)
    np.testing.assert_array_equal(b.u, a.u)
    np.testing.assert_array_equal(b.v, a.v)
    np.testing.assert_array_equal(b.x, a.x)
    np.testing.assert_allclose(b.u[0][b.valid[0]], u[mask == 0], rtol=1e-5)


def test_headerless_comma_decimal_rows_are_detected_by_their_own_count(tmp_path):
    """Three comma-decimal numbers a row are not a 6-column OpenPIV file."""
    three = tmp_path / "three.txt"
    three.write_text("".join(f"{i},5\t{j},25\t0,125\n" for j in range(3) for i in range(4)))
    with pytest.raises(PivFormatError, match="unsupported format"):
        read_series(three)
    four = tmp_path / "four.csv"                     # Excel on a German locale: ';' and ','
    four.write_text("".join(f"{16 * (i + 1)};{16 * (j + 1)};0,5;-0,25\n"
                            for j in range(3) for i in range(4)))
    assert detect_format(four) == PivFormat.openpiv
    f = _load(four)
    assert f.u.shape == (1, 3, 4) and np.all(f.u == 0.5) and np.all(f.v == -0.25)


# ----------------------------------------------------------------------------- DaVis
def _davis_field():
    ny = nx = 64
    x = -14.9635 + 2.4842 * np.arange(nx)            # mm; DaVis writes y downward
    y = 32.4113 - 2.4842 * np.arange(ny)
    rng = np.random.default_rng(3)
    u, v = rng.normal(0.0, 0.05, (ny, nx)), rng.normal(3.0, 0.5, (ny, nx))
    u[0, 0], v[0, 0] = 0.0, -0.0                      # a disabled vector: "0 -0"
    u[5, 9], v[5, 9] = -0.00993483, 3.17294e-05
    valid = np.ones((ny, nx), bool)
    valid[0, 0] = valid[10, 20] = False
    return x, y, u, v, valid


@pytest.mark.parametrize("extra", [(), ("isValid",), ("isValid", "PeakRatio")],
                         ids=["4 columns", "isValid column", "isValid and a scalar"])
def test_davis_export_with_decimal_commas(tmp_path, extra):
    x, y, u, v, valid = _davis_field()
    peak = 1.0 + np.abs(u)
    columns = {name: {"isValid": valid, "PeakRatio": peak}[name] for name in extra}
    dot = write_davis_txt(tmp_path / "dot.txt", x, y, u, v, columns)
    comma = write_davis_txt(tmp_path / "comma.txt", x, y, u, v, columns, decimal=",")
    text = comma.read_text()
    assert text.startswith('#DaVis 8.1.6 2D-vector 32 64 64 "position" "mm"')
    assert "\n-14,9635\t32,4113\t0\t-0" in text and "3,17294e-005" in text
    assert detect_format(comma) == PivFormat.davis_txt
    series = read_series(comma)
    f = series.frames
    assert f.u.shape == (1, 64, 64)
    assert series.length_unit == "m" and f.velocity_unit == "m/s"
    assert f.metadata["file_length_unit"] == "mm" and f.metadata["file_velocity_unit"] == "m/s"
    assert f.spacing[0] == pytest.approx(2.4842e-3, rel=1e-4)
    # with isValid, that column; without, DaVis's disabled vectors: Vx = Vy = 0
    expect_valid = (valid if extra else ~((u == 0) & (v == 0)))[::-1]
    np.testing.assert_array_equal(f.valid[0], expect_valid)
    np.testing.assert_allclose(f.v[0][f.valid[0]], v[::-1][expect_valid], rtol=1e-5)
    assert f.v[0][::-1][5, 9] == pytest.approx(3.17294e-05, rel=1e-5)
    ref = read_series(dot)
    for name in ("u", "v", "valid", "x", "y"):
        np.testing.assert_array_equal(getattr(f, name), getattr(ref.frames, name))
    assert set(series.scalars) == set(ref.scalars) == {n.lower() for n in extra}
    if "PeakRatio" in extra:
        ok = f.valid[0]
        np.testing.assert_allclose(series.scalars["peakratio"][0][ok], peak[::-1][ok], rtol=1e-5)


def test_davis_header_grid_is_checked_against_the_points(tmp_path):
    """The header's ``<grid> <ny> <nx>`` is the grid: 4096 points on 32 × 128 are not 64 × 64."""
    x = np.arange(128) * 1.0
    y = np.arange(32) * 1.0
    u = np.ones((32, 128))
    path = write_davis_txt(tmp_path / "wide.txt", x, y, u, u, decimal=",")
    path.write_text(path.read_text().replace("2D-vector 32 32 128", "2D-vector 32 64 64"))
    with pytest.raises(PivFileError, match=r"64 × 64.*32 × 128"):
        read_series(path)


# ----------------------------------------------------------------------------- Insight
@pytest.mark.parametrize("delimiter", ["\t", "; ", " "], ids=["tab", "semicolon", "space"])
def test_insight_with_decimal_commas_and_its_aux_data(tmp_path, delimiter):
    nx, ny = 4, 3
    header = ('TITLE="t" VARIABLES="X pixel", "Y pixel", "U pixel", "V pixel", "CHC", '
              'DATASETAUXDATA MicrometersPerPixelX="{um}" DATASETAUXDATA '
              'MicrosecondsPerDeltaT="{us}" ZONE I={nx}, J={ny}, F=POINT')
    rows = [(16.0 * (i + 1), 16.0 * (j + 1), 2.5, -1.25, 1 if (i, j) != (0, 0) else -1)
            for j in range(ny) for i in range(nx)]
    dot, comma = tmp_path / "dot.vec", tmp_path / "comma.vec"
    dot.write_text(header.format(um="20.0", us="500.0", nx=nx, ny=ny) + "\n"
                   + "".join(", ".join(f"{c:f}" for c in r[:4]) + f", {r[4]}\n" for r in rows))
    comma.write_text(header.format(um="20,0", us="500,0", nx=nx, ny=ny) + "\n"
                     + "".join(delimiter.join(to_decimal_comma(f"{c:f}") for c in r[:4])
                               + f"{delimiter}{r[4]}\n" for r in rows))
    assert detect_format(comma) == PivFormat.insight
    a, b = read_series(dot), read_series(comma)
    assert b.length_unit == "m" and b.frames.velocity_unit == "m/s"
    assert b.frames.spacing[0] == pytest.approx(16 * 20e-6)
    # 2.5 px per pair × 20 µm/px ÷ 500 µs = 0.1 m/s
    assert b.frames.u[0][b.frames.valid[0]] == pytest.approx(0.1)
    for name in ("u", "v", "valid", "x", "y"):
        np.testing.assert_array_equal(getattr(b.frames, name), getattr(a.frames, name))


# ----------------------------------------------------------------------------- errors
def _expect_error(path: Path, *parts: str) -> str:
    with pytest.raises(PivFileError) as info:
        read_series(path)
    text = str(info.value)
    for part in (str(path), *parts):
        assert part in text, (part, text)
    return text


@pytest.mark.parametrize("comma_first", [False, True], ids=["point, then comma",
                                                             "comma, then point"])
def test_mixed_decimal_styles_name_the_line(tmp_path, comma_first):
    dot_rows = [f"{16 * (i + 1)}\t16\t1.5\t2.5\n" for i in range(5)]
    comma_rows = [f"{16 * (i + 1)}\t32\t1,5\t2,5\n" for i in range(5)]
    path = tmp_path / "mixed.txt"
    path.write_text("".join(comma_rows + dot_rows if comma_first else dot_rows + comma_rows))
    found = "a decimal point ('1.5')" if comma_first else "a decimal comma ('1,5')"
    text = _expect_error(path, "line 6", found, "line 1", "one decimal separator")
    assert "semicolons" in text  # it says what is allowed


def test_mixed_styles_in_a_davis_export_name_the_line(tmp_path):
    x, y, u, v, valid = _davis_field()
    path = write_davis_txt(tmp_path / "mixed.txt", x, y, u, v, {"isValid": valid}, decimal=",")
    lines = path.read_text().splitlines(keepends=True)
    lines[100] = lines[100].replace(",", ".")            # line 101 of the file
    path.write_text("".join(lines))
    _expect_error(path, "line 101", "decimal point", "line 3", "decimal comma")


def test_comma_rows_in_a_comma_separated_insight_file_name_the_line(tmp_path):
    header = ('VARIABLES="X mm", "Y mm", "U m/s", "V m/s", "CHC" ZONE I=4, J=3, F=POINT\n')
    rows = [f"{i + 1}.000000, {j + 1}.000000, 0.500000, 0.250000, 1\n"
            for j in range(3) for i in range(4)]
    rows[7] = "4,000000\t2,000000\t0,500000\t0,250000\t1\n"   # line 9 of the file
    path = tmp_path / "mixed.vec"
    path.write_text(header + "".join(rows))
    _expect_error(path, "line 9", "decimal comma", "field separators")


@pytest.mark.parametrize("row, found", [
    ("1.234,5\t2\t0,5\t0,5\n", "'1.234,5'"),               # a point and a comma in one number
    ("1,5, 2,5, 0,5, 0,5\n", "'1,5,'"),                     # commas as decimals and separators
], ids=["thousands separator", "comma-separated decimal commas"])
def test_undecidable_decimal_style_names_the_line(tmp_path, row, found):
    path = tmp_path / "odd.txt"
    path.write_text("# x y u v\n" + "16 16 0 0\n" + row)
    _expect_error(path, "line 3", found, "cannot tell", "decimal")
