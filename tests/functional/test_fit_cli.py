"""calib fit end to end: summary.json keys, report, error paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from calib.cli import main
from calib.results import FitResult

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "hexadecane.csv"


def test_fit_estimators_only(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["fit", str(DATA), "--out", str(out), "--no-posterior", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "law II" in text and "simulation" in text
    summary = json.loads((out / "summary.json").read_text())
    # the layout issue 12 names: estimates.<law>.simulation.<param> = {value, stderr, ci95}
    est = summary["estimates"]
    for law in ("I", "II"):
        for stage in ("analytic", "simulation"):
            for name in ("tau", "alpha"):
                node = est[law][stage][name]
                assert node["value"] > 0 and node["stderr"] > 0 and len(node["ci95"]) == 2
            assert est[law][stage]["n_points"] == 12
            assert est[law][stage]["chi2"] > 0
    result = FitResult.read(out / "summary.json")
    assert result.power_law.gamma.value > 0
    assert (out / "report.html").exists()
    # the shipped data are model II with tau = 2 s: the refined fit is consistent with it
    tau = result.estimates["II"]["simulation"]["tau"]
    assert abs(tau.value - 2.0) < 3 * tau.stderr


def test_fit_with_posterior_writes_models_and_bayes_factor(tmp_path):
    out = tmp_path / "out"
    code = main(
        [
            "fit",
            str(DATA),
            "--out",
            str(out),
            "--quiet",
            "--walkers",
            "16",
            "--max-steps",
            "1500",
            "--temperatures",
            "10",
            "--seed",
            "3",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for law in ("I", "II"):
        m = summary["models"][law]
        for name, unit in (("tau", "s"), ("alpha", "1/m")):
            p = m["parameters"][name]
            assert p["unit"] == unit
            assert p["q025"] <= p["median"] <= p["q975"]
        for key in ("log_evidence", "log_evidence_err", "chi2", "n_data", "converged"):
            assert key in m
        assert isinstance(m["converged"], bool)
    for key in (
        "log_bayes_factor_II_vs_I",
        "log_bayes_factor_err",
        "preferred_model",
        "seed",
        "calib_version",
        "files",
    ):
        assert key in summary
    assert (out / "chains_I.h5").exists() and (out / "chains_II.h5").exists()
    assert (out / "samples_II.csv").exists()
    assert summary["log_bayes_factor_II_vs_I"] == pytest.approx(
        summary["models"]["II"]["log_evidence"] - summary["models"]["I"]["log_evidence"]
    )
    # every pair, keyed A_vs_B, with its wording (issue: typed results keyed by law)
    pair = summary["bayes_factors"]["II_vs_I"]
    assert pair["log"] == summary["log_bayes_factor_II_vs_I"] and "Kass" in pair["wording"]
    assert FitResult.read(out / "summary.json").preferred() == summary["preferred_model"]


def test_fit_is_deterministic_for_a_seed(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        main(["fit", str(DATA), "--out", str(out), "--no-posterior", "--quiet", "--seed", "5"])
    sa = json.loads((a / "summary.json").read_text())["estimates"]
    sb = json.loads((b / "summary.json").read_text())["estimates"]
    assert sa == sb


def test_fit_user_errors(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "one.csv"
    bad.write_text("k [N/m],Vc [um/s]\n3500,0.4\n")
    assert main(["fit", str(bad), "--out", str(tmp_path / "o"), "--no-posterior", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "at least 2 stiffnesses" in err
    assert "Traceback" not in err
