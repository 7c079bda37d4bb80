"""Adding a law is one module: a third law of the healing-melting family, defined here alone
(melting exponent p = 1/2), simulates, fits and reports through the CLI and a pipeline.

Nothing in calib/ knows this law: everything it needs (options, priors, header keys,
closed forms, summary keys, report labels) is derived from its declaration.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from calib.cli import main
from calib.laws import HealingMeltingLaw, get_law
from calib.laws.healing_melting import trace_zero
from calib.laws.registry import unregister
from calib.results import FitResult


class HalfMelting(HealingMeltingLaw):
    """theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha (theta - theta_m)^(1/2) U']."""

    name = "p-half"
    title = "healing-melting law with melting exponent 1/2 (a test plugin)"
    equation = "theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha (theta - theta_m)^0.5 U']"
    exponent = 0.5
    fit_by_default = False


@pytest.fixture(scope="module", autouse=True)
def _forget_the_plugin_afterwards():
    yield
    unregister("p-half")


def test_its_closed_forms_are_the_family_numerics():
    law = get_law("p-half")
    tau, alpha = 0.3, 12.0
    vh = law.hopf_velocity(tau, alpha)
    assert vh == pytest.approx(trace_zero(law, tau, alpha), rel=1e-9)  # independent scan in V
    th = law.steady_state(tau, alpha, vh)
    assert 1 - th == pytest.approx(alpha * tau * vh * th**0.5, rel=1e-12)  # 1 - th = c th^p
    (a, _), (_, d) = law.jacobian(tau, alpha, vh)
    assert a + d == pytest.approx(0.0, abs=1e-9)


def test_simulate_synth_fit_report_through_the_cli(tmp_path, capsys):
    trace = tmp_path / "trace.csv"
    assert (
        main(
            [
                "simulate",
                "--model",
                "p-half",
                "--k",
                "3.5 kN/m",
                "--drive",
                "0.3 um/s:120 s",
                "--tau",
                "2 s",
                "--dt",
                "0.5 s",
                "--out",
                str(trace),
            ]
        )
        == 0
    )
    assert "p-half" in trace.read_text()
    table = tmp_path / "vc.csv"
    assert (
        main(
            [
                "synth",
                "vc_table",
                "--model",
                "p-half",
                "--k-range",
                "300 N/m",
                "30 kN/m",
                "8",
                "--direction",
                "down",
                "--noise",
                "3%",
                "--seed",
                "4",
                "--out",
                str(table),
            ]
        )
        == 0
    )
    out = tmp_path / "fit"
    code = main(
        [
            "fit",
            str(table),
            "--model",
            "p-half",
            "--out",
            str(out),
            "--walkers",
            "8",
            "--max-steps",
            "600",
            "--temperatures",
            "4",
            "--quiet",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "law p-half" in text
    result = FitResult.read(out / "summary.json")
    assert result.laws == ["p-half"]
    posterior = result.models["p-half"].parameters
    assert set(posterior) >= {"tau", "alpha"}
    # the synthetic data were made with the defaults (tau = 2 s, 1/alpha = 1 um): the fit
    # must bracket them at this noise with a wide margin
    assert posterior["tau"].q025 < 2.0 * 1.5 and posterior["tau"].q975 > 2.0 / 1.5
    est = json.loads((out / "summary.json").read_text())["estimates"]["p-half"]
    assert math.isfinite(est["simulation"]["tau"]["value"])
    assert (out / "report.html").exists() and "p-half" in (out / "report.html").read_text()


def test_a_pipeline_runs_it(tmp_path):
    table = tmp_path / "vc.csv"
    assert (
        main(
            [
                "synth",
                "vc_table",
                "--model",
                "p-half",
                "--k-range",
                "300 N/m",
                "30 kN/m",
                "8",
                "--direction",
                "down",
                "--noise",
                "3%",
                "--seed",
                "5",
                "--out",
                str(table),
            ]
        )
        == 0
    )
    pipeline = tmp_path / "p.toml"
    pipeline.write_text(
        'kind = "fit"\nposterior = false\n[data]\nfiles = ["vc.csv"]\n'
        '[models]\nfit = ["p-half"]\n[priors.tau]\ndist = "log-uniform"\n'
        'low = "0.1 s"\nhigh = "30 s"\n[output]\ndir = "out"\n',
        encoding="utf-8",
    )
    assert main(["run", str(pipeline), "--quiet"]) == 0
    result = FitResult.read(tmp_path / "out" / "summary.json")
    fit = result.estimates["p-half"]["simulation"]
    assert np.isfinite(fit.chi2) and 0.1 <= fit["tau"].value <= 1e3
