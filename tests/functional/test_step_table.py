"""``calib fit RUN --steps all`` writes steps.csv: a row per fitted step and law with the
columns of xlook's data_table, the numbers of summary.json (both written by the fit),
and the step numbers and fit-window rows of ``calib extract --json``; the report plots
a - b against normal stress.

The record is made by an independent simulator (scipy Radau, tests/functional/
aging_radau.py): three velocity steps at a normal stress of 10 MPa, written as lab text
with a normal-stress column and no k in it (k is given with --fix)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from aging_radau import TRUTH, K, aging_record

from calib.cli import main
from calib.results import STEP_COLUMNS, FitResult

DRIVE = [(1e-6, 40.0), (3e-6, 50.0), (1e-6, 60.0), (3e-6, 50.0)]
SIGMA_N = 10e6


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    t, lp, mu = aging_record(DRIVE, 0.1)
    rng = np.random.default_rng(3)
    mu = mu + rng.normal(0, 2e-4, t.size)
    sn = SIGMA_N / 1e6 + rng.normal(0, 0.01, t.size)
    path = tmp_path_factory.mktemp("steps") / "run.txt"
    np.savetxt(
        path,
        np.column_stack([t, lp * 1e6, mu, sn]),
        fmt="%.10g",
        delimiter="\t",
        header="Time (s)\tDispl (um)\tFriction\tNormal_stress (MPa)",
        comments="",
    )
    return path


def _num(text: str) -> float:
    return float(text)  # 'nan' reads as NaN


@pytest.mark.timeout(900)
def test_steps_csv_matches_summary_and_extract(record, tmp_path, capsys):
    assert main(["extract", str(record), "--json"]) == 0
    extracted = {s["number"]: s for s in json.loads(capsys.readouterr().out)["steps"]}
    assert sorted(extracted) == [1, 2, 3] and all(s["fittable"] for s in extracted.values())
    out = tmp_path / "out"
    argv = ["fit", str(record), "--model", "aging", "--steps", "all", "--fix", "k=0.02/um",
            "--no-posterior", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    with open(out / "steps.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == STEP_COLUMNS
        rows = list(reader)
    summary = json.loads((out / "summary.json").read_text())
    assert [int(r["step"]) for r in rows] == [1, 2, 3]
    assert len(summary["steps"]) == 3
    for row, step in zip(rows, summary["steps"], strict=True):
        n = int(row["step"])
        # the step's number and fit window are those calib extract gives
        assert [int(row["first_row"]), int(row["end_row"])] == extracted[n]["window_rows"]
        assert _num(row["t"]) == pytest.approx(extracted[n]["t"])
        assert _num(row["sigma_n"]) == pytest.approx(extracted[n]["sigma_n"])
        assert _num(row["sigma_n"]) == pytest.approx(SIGMA_N, rel=1e-3)
        assert _num(row["v_before"]) == pytest.approx(extracted[n]["v_before"])
        assert _num(row["v_after"]) == pytest.approx(extracted[n]["v_after"])
        # the numbers are summary.json's, exactly (both written from the same fit)
        assert step["number"] == n and row["law"] == "aging"
        assert [step["first_row"], step["end_row"]] == extracted[n]["window_rows"]
        fit = summary["estimates"]["aging"][step["stage"]]
        for name in ("mu0", "a", "b", "Dc"):
            assert _num(row[name]) == fit[name]["value"]
            assert _num(row[f"sigma_{name}"]) == fit[name]["stderr"]
        dep = step["a_minus_b"]["aging"]
        assert (_num(row["a_minus_b"]), _num(row["sigma_a_minus_b"])) == (dep["value"], dep["err"])
        assert _num(row["chi2"]) == fit["chi2"] and int(row["n"]) == fit["n_points"]
        assert int(row["n"]) == extracted[n]["window"]["rows"]
        # k was given, not fitted; no trend was asked for
        assert _num(row["k"]) == pytest.approx(K) and row["k_fitted"] == "given"
        assert math.isnan(_num(row["sigma_k"])) and math.isnan(_num(row["trend"]))
        # and the step's own fit finds the truth
        assert abs(dep["value"] - (TRUTH["a"] - TRUTH["b"])) < 4 * dep["err"]
    # the report draws a - b against normal stress beside a - b against velocity
    assert (out / "figures" / "normal_stress_dependence.png").is_file()
    assert (out / "figures" / "velocity_dependence.png").is_file()
    # the result read back gives the same table
    table = FitResult.read(out).step_table()
    assert [str(r["step"]) for r in table] == [r["step"] for r in rows]


def test_a_summary_written_before_the_step_columns_still_reads(tmp_path):
    """summary.json files from before steps had numbers, rows, sigma_n and k read, with
    those unknown (0, -1, NaN, none) and their fits found by the step's window."""
    from calib.results import LawEstimates, StageFit, StepRecord, ValueWithError

    fit = StageFit("step 1 (1 -> 3 um/s)", {}, None, 10.0, 12, 0.0, 0.0)
    step = StepRecord(
        "r.csv", "step 1 (1 -> 3 um/s)", "step_up", 1e-6, 3e-6, 40.0, 50.0,
        {"aging": ValueWithError(-0.003, 1e-5)},
    )  # fmt: skip
    res = FitResult(
        "0", "", 1, "", settings={"models": ["aging"]},
        estimates={"aging": LawEstimates({"step 1 (1 -> 3 um/s)": fit})}, steps=[step],
    )  # fmt: skip
    data = res.to_dict()
    for key in ("stage", "number", "first_row", "end_row", "sigma_n", "k", "k_fitted"):
        del data["steps"][0][key]
    back = FitResult.from_dict(data)
    (old,) = back.steps
    assert (old.number, old.first_row, old.end_row) == (0, -1, -1) and math.isnan(old.sigma_n)
    (row,) = back.step_table()
    assert row["chi2"] == 10.0 and row["n"] == 12 and row["a_minus_b"] == -0.003
    assert row["k_fitted"] == "" and math.isnan(row["k"])


@pytest.mark.timeout(900)
def test_steps_csv_of_a_whole_run_at_two_normal_stresses(tmp_path, capsys):
    """A whole lab run (tests/functional/whole_run.py: loading, resets, sampling changes,
    holds, steps at 75 then 100 MPa): steps.csv has a row for each step calib extract
    marks fittable, with its number, window rows and normal stress."""
    from whole_run import whole_run, write_run

    short = whole_run(seed=5, slow_rows=3000)
    keep = short.sigma_n > 0
    first, last = int(np.argmax(keep)), short.t.size - int(np.argmax(keep[::-1]))
    path = tmp_path / "run.txt"
    write_run(path, short, slice(first, last))
    assert main(["extract", str(path), "--json", "--window", "20um,40um"]) == 0
    extracted = {s["number"]: s for s in json.loads(capsys.readouterr().out)["steps"]
                 if s["number"] is not None}  # fmt: skip
    out = tmp_path / "out"
    argv = ["fit", str(path), "--model", "slip", "--steps", "all", "--fix", "k=0.004/um",
            "--window", "20um,40um", "--no-posterior", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    with open(out / "steps.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    fittable = [n for n, s in extracted.items() if s["fittable"]]
    assert [int(r["step"]) for r in rows] == fittable and len(fittable) >= 6
    for r in rows:
        s = extracted[int(r["step"])]
        assert [int(r["first_row"]), int(r["end_row"])] == s["window_rows"]
        assert _num(r["sigma_n"]) == pytest.approx(s["sigma_n"])
    stresses = sorted({round(_num(r["sigma_n"]) / 1e6) for r in rows})
    assert stresses == [75, 100]
    assert (out / "figures" / "normal_stress_dependence.png").is_file()
