"""Friction records: the real lab files, calib's CSV, lab text layouts, column mappings,
derived fields and every error with its line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from calib.errors import DataError, InputError
from calib.io import FrictionRecord, load_file, parse_column_mapping

DATA = Path(__file__).resolve().parents[2] / "data"
SEPIOLITE = DATA / "velstep3_TR2_exp013_sepiolite.txt"
BASALT = DATA / "velstep4_BRAVA_expb819_basalt.txt"


def write(tmp_path, text: str, name: str = "r.txt") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def problems_of(path, **kwargs) -> list[str]:
    with pytest.raises(DataError) as exc:
        load_file(path, **kwargs)
    return exc.value.problems


def _first_rows(path: Path, n: int) -> np.ndarray:
    """The first n data rows, read with plain Python (an independent reader)."""
    lines = path.read_text().splitlines()[1 : n + 1]
    return np.array([[float(x) for x in line.split("\t")] for line in lines])


@pytest.mark.parametrize(
    ("path", "n_rows", "normal_column"),
    [
        (SEPIOLITE, 16466, "Effective_Normal_stress(MPa)"),
        (BASALT, 5849, "Normal_stress(MPa)"),
    ],
)
def test_the_real_records_load_in_si(path, n_rows, normal_column):
    d = load_file(path)
    assert isinstance(d, FrictionRecord) and d.kind == "friction_record"
    assert d.info.format == "delimited" and d.n_rows == n_rows and d.warnings == ()
    raw = _first_rows(path, 50)
    np.testing.assert_allclose(d.t[:50], raw[:, 0], rtol=1e-15)
    np.testing.assert_allclose(d.load_point_displacement[:50], raw[:, 1] * 1e-6, rtol=1e-15)
    np.testing.assert_allclose(d.mu[:50], raw[:, 2], rtol=1e-15)
    np.testing.assert_allclose(d.normal_stress[:50], raw[:, 3] * 1e6, rtol=1e-15)
    src = d.sources
    assert (src["t"].column, src["t"].unit) == ("Time(s)", "s")
    assert (src["load_point_displacement"].column, src["load_point_displacement"].unit) == (
        "Displ(microns)",
        "microns",
    )
    assert src["normal_stress"].column == normal_column and src["normal_stress"].unit == "MPa"
    assert src["mu"].column == "Friction" and src["mu"].unit == ""
    assert src["load_point_velocity"].how == "derived"
    assert d.layer_thickness is None and d.shear_stress is None
    for arr in d.arrays().values():
        assert not arr.flags.writeable


def test_the_real_records_velocities_are_the_steps(tmp_path):
    # the derived load-point velocity is piecewise constant at the known step values
    d = load_file(SEPIOLITE)
    before, after = d.t < 21319, d.t > 21323
    np.testing.assert_allclose(d.load_point_velocity[before], 0.2e-6, rtol=1e-3)
    np.testing.assert_allclose(d.load_point_velocity[after], 2.0e-6, rtol=1e-3)
    d = load_file(BASALT)
    np.testing.assert_allclose(d.load_point_velocity[d.t < 11676], 3.0e-6, rtol=2e-3)
    np.testing.assert_allclose(d.load_point_velocity[d.t > 11677], 10.0e-6, rtol=1e-3)


RECORD = """\
# kind = friction_record
# k = 1e-3 1/um
# normal_stress = 30 +- 0.1 MPa
# v0 = 1 um/s
t [s], load_point_displacement [um], mu
0, 0, 0.60
1, 1, 0.61
2, 2, 0.62
3, 3, 0.615
"""


def test_calib_csv_record_with_header_keys(tmp_path):
    d = load_file(write(tmp_path, RECORD, "r.csv"))
    assert d.info.format == "calib-csv"
    assert d.k == pytest.approx(1e3)  # 1e-3 1/um = 1e3 1/m
    assert d.header["normal_stress"].value == pytest.approx(3e7)
    assert d.header["normal_stress"].error == pytest.approx(1e5)
    assert d.header_value("v0") == pytest.approx(1e-6)
    np.testing.assert_allclose(d.normal_stress, 3e7)  # the header value per sample
    assert d.sources["normal_stress"].how == "header"
    np.testing.assert_allclose(d.load_point_displacement, [0, 1e-6, 2e-6, 3e-6], rtol=1e-15)
    np.testing.assert_allclose(d.load_point_velocity, 1e-6, rtol=1e-9)


def test_k_as_stress_per_length_is_divided_by_the_normal_stress(tmp_path):
    text = RECORD.replace("# k = 1e-3 1/um", "# k = 0.03 MPa/um")
    d = load_file(write(tmp_path, text, "r.csv"))
    assert d.k == pytest.approx(0.03e12 / 3e7)  # (Pa/m) / Pa
    assert any("divided by the normal stress" in w for w in d.warnings)
    problems = problems_of(write(tmp_path, RECORD.replace("# k = 1e-3 1/um", "# k = 3 kN/m")))
    assert any("machine stiffness over the normal stress" in p for p in problems)


def test_mu_from_shear_and_normal_stress(tmp_path):
    text = "Time (s)\tShr_stress (MPa)\tNor_stress (MPa)\tLP_Disp (mm)\n"
    text += "0\t15\t30\t0\n1\t16.5\t30\t0.001\n2\t18\t30\t0.002\n"
    d = load_file(write(tmp_path, text))
    np.testing.assert_allclose(d.mu, [0.5, 0.55, 0.6], rtol=1e-15)
    np.testing.assert_allclose(d.shear_stress, [1.5e7, 1.65e7, 1.8e7], rtol=1e-15)
    np.testing.assert_allclose(d.load_point_displacement, [0, 1e-6, 2e-6], rtol=1e-15)
    assert d.sources["mu"].how == "derived"


def test_shear_stress_with_a_header_normal_stress(tmp_path):
    text = "# normal_stress = 20 MPa\nt [s], tau [MPa], disp [um]\n0, 10, 0\n1, 12, 1\n2, 11, 2\n"
    d = load_file(write(tmp_path, text, "r.csv"))
    np.testing.assert_allclose(d.mu, [0.5, 0.6, 0.55], rtol=1e-15)


def test_a_velocity_column_is_integrated_to_a_displacement(tmp_path):
    # v = 1 um/s for 10 s, then 0 (a hold): the trapezoid integral is exact at the samples
    # away from the corner, and the corner sample gets half a step
    t = np.arange(21.0)
    v = np.where(t <= 10, 1.0, 0.0)
    rows = "".join(f"{a:g}, {b:g}, 0.6\n" for a, b in zip(t, v, strict=True))
    d = load_file(write(tmp_path, "t [s], Velocity [um/s], mu\n" + rows, "r.csv"))
    expected = np.where(t <= 10, t, 10.5) * 1e-6
    np.testing.assert_allclose(d.load_point_displacement, expected, rtol=1e-15, atol=1e-21)
    np.testing.assert_allclose(d.load_point_velocity, v * 1e-6, rtol=1e-15)
    assert d.sources["load_point_displacement"].how == "derived"


@pytest.mark.parametrize(
    "text",
    [
        "Time(s)  Displ(microns)  Friction  Normal_stress(MPa)\n0 1 0.5 30\n1 2 0.6 30\n",
        "Time (s);Displ (microns);Friction;Normal_stress (MPa)\n0;1;0.5;30\n1;2;0.6;30\n",
        '"Time (s)","Displ (microns)","Friction","Normal_stress (MPa)"\n0,1,0.5,30\n1,2,0.6,30\n',
        # free text before the column line, and a line of units after it
        "Experiment p5000\nrun 3, 2024\nTime\tDispl\tFriction\tNormal_stress\n"
        "s\tmicrons\t-\tMPa\n0\t1\t0.5\t30\n1\t2\t0.6\t30\n",
        "TIME [sec]   LP_DISP [um]   MU   SIGMA_N [MPa]\n  0   1   0.5   30\n  1   2   0.6   30\n",
    ],
    ids=["spaces", "semicolons", "quoted", "preamble-and-units-line", "brackets-upper"],
)
def test_lab_text_layouts(tmp_path, text):
    d = load_file(write(tmp_path, text))
    np.testing.assert_allclose(d.t, [0.0, 1.0])
    np.testing.assert_allclose(d.load_point_displacement, [1e-6, 2e-6], rtol=1e-15)
    np.testing.assert_allclose(d.mu, [0.5, 0.6])
    np.testing.assert_allclose(d.normal_stress, [3e7, 3e7], rtol=1e-15)


def test_lab_text_preamble_is_kept_as_comments(tmp_path):
    text = "Experiment p5000\nTime\tDispl\tFriction\ns\tum\t-\n0\t1\t0.5\n1\t2\t0.6\n"
    d = load_file(write(tmp_path, text))
    assert d.info.comments == ("Experiment p5000",)
    assert d.sources["load_point_displacement"].unit == "um"


def test_a_record_without_units_assumes_si_and_says_so(tmp_path):
    d = load_file(write(tmp_path, "Time\tDispl\tFriction\n0\t0.001\t0.5\n1\t0.002\t0.6\n"))
    assert d.sources["t"].unit_assumed and d.sources["t"].unit == "s"
    assert d.sources["load_point_displacement"].unit_assumed
    assert any("column 2 'Displ' has no unit; taken as SI (m)" in w for w in d.warnings)
    assert not d.sources["mu"].unit_assumed or d.sources["mu"].unit == ""


# -- the column mapping -------------------------------------------------------------------


def test_column_mapping_by_name_position_unit_and_scale(tmp_path):
    text = "Zeit\tch2\tReibung\n0\t100\t0.5\n1\t200\t0.6\n2\t300\t0.7\n"
    path = write(tmp_path, text)
    d = load_file(path, columns="t=Zeit[s],disp=#2[0.01 um],mu=Reibung")
    np.testing.assert_allclose(d.load_point_displacement, [1e-6, 2e-6, 3e-6], rtol=1e-15)
    assert d.sources["load_point_displacement"].how == "mapped"
    assert d.sources["load_point_displacement"].position == 2
    same = load_file(path, columns={"t": "Zeit[s]", "disp": "ch2[0.01 um]", "mu": "Reibung"})
    np.testing.assert_array_equal(same.load_point_displacement, d.load_point_displacement)


def test_mapping_overrides_a_recognised_column(tmp_path):
    text = "Time (s)\tDispl (um)\tLVDT (mm)\tFriction\n0\t5\t0\t0.5\n1\t6\t0.001\t0.6\n"
    d = load_file(write(tmp_path, text), columns="disp=LVDT")
    np.testing.assert_allclose(d.load_point_displacement, [0, 1e-6], rtol=1e-15, atol=0)
    assert any("would be 'load_point_displacement'" in w for w in d.warnings)


def test_mapping_renames_a_table_column(tmp_path):
    text = "k [N/m], Vc [um/s], dVc [nm/s]\n700, 0.4, 20\n"
    d = load_file(write(tmp_path, text, "v.csv"), columns="Vc_err=dVc")
    assert d.Vc_err.tolist() == pytest.approx([2e-8])


def test_mapping_errors(tmp_path):
    with pytest.raises(InputError, match=r"unknown field 'dsip' \(did you mean disp\?\)"):
        parse_column_mapping("t=Time,dsip=LVDT")
    with pytest.raises(InputError, match="no column given"):
        parse_column_mapping("t=")
    with pytest.raises(InputError, match="mapped twice"):
        parse_column_mapping("t=a,time=b")
    path = write(tmp_path, "Time (s)\tDispl (um)\tFriction\n0\t1\t0.5\n1\t2\t0.6\n")
    problems = problems_of(path, columns="disp=LVTD[um]")
    assert any("'disp=LVTD[um]' names no column" in p for p in problems)


# -- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("Time (s)\tFriction\n0\t0.5\n1\t0.6\n", "missing a load-point displacement or velocity"),
        ("Time (s)\tDispl (um)\n0\t0\n1\t1\n", "missing the friction coefficient"),
        (
            "Time (s)\tDispl (um)\tShr_stress (MPa)\n0\t0\t1\n1\t1\t1\n",
            "the friction coefficient needs the normal stress",
        ),
        ("Displ (um)\tFriction\n0\t0.5\n1\t0.6\n", "missing required column 't'"),
        (
            "Time (s)\tDispl (um)\tFriction\n0\t0\t0.5\n0\t1\t0.6\n",
            r"column 1 'Time \(s\)' is constant \(0 s on all 2 rows\); time must increase "
            r"\(first at line 3: 0 s after 0 s\).*--reduce.*--columns.*--rows",
        ),
        ("Time (s)\tDispl (um)\tFriction\n0\t0\t0.5\n1\tx\t0.6\n", r"line 3, column 2.*'x'"),
        (
            "Time (s)\tDispl (um)\tFriction\tNormal_stress (MPa)\n0\t0\t0.5\t-1\n1\t1\t0.6\t30\n",
            r"only 1 usable row\(s\) left \(column 4 'Normal_stress \(MPa\)': 1 row\(s\) left "
            r"out, normal stress <= 0 .*: row\(s\) 1 \(line\(s\) 2\)\); a friction record needs",
        ),
        ("Time (s)\tDispl (furlong/s)\tFriction\n0\t0\t0.5\n", "not a unit of length"),
    ],
)
def test_record_errors_name_the_fault(tmp_path, text, match):
    problems = problems_of(write(tmp_path, text))
    assert any(__import__("re").search(match, p) for p in problems), problems


def test_spreadsheet_quirks_trailing_delimiters_and_matlab_percent(tmp_path):
    text = "% Time (s)\tDispl (um)\tFriction\t\n0\t0\t0.5\t\n1\t1\t0.6\t\n2\t2\t0.6\t\n"
    d = load_file(write(tmp_path, text))
    np.testing.assert_allclose(d.load_point_displacement, [0, 1e-6, 2e-6], rtol=1e-15)
    d = load_file(write(tmp_path, "k [N/m],Vc [m/s],\n1,2,\n3,4,\n", "v.csv"))
    assert d.k.tolist() == [1.0, 3.0]
    problems = problems_of(write(tmp_path, "k [N/m],Vc [m/s]\n1,2,\n3,4,5\n", "w.csv"))
    assert problems == [
        "line 3: 3 cells, expected 2 (k [N/m],Vc [m/s]); a decimal comma? the decimal mark "
        "must be '.'"
    ]


def test_a_file_without_column_line_is_read_by_position(tmp_path):
    path = write(tmp_path, "0\t0\t0.5\n1\t1\t0.6\n2\t2\t0.6\n3\t3\t0.6\n")
    (problem,) = problems_of(path)
    assert "no column line: this line holds numbers" in problem
    assert "t=#1[s],disp=#2[um],mu=#3" in problem
    d = load_file(path, columns="t=#1[s],disp=#2[um],mu=#3")
    assert d.n_rows == 4
    np.testing.assert_allclose(d.load_point_displacement, [0, 1e-6, 2e-6, 3e-6], rtol=1e-15)
