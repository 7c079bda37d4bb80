"""Number formatting (calib.presentation), parameter display, evidence checks and
Markdown escaping, against hand-written answers."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import pytest

from calib.laws import get_law
from calib.presentation import (
    ParameterView,
    convergence_problems,
    evidence_disagreements,
    format_at,
    format_interval,
    format_measurement,
    format_number,
    format_percent,
    format_range,
    pretty_unit,
    view_of,
)
from calib.reporting.content import format_value_error
from calib.reporting.markdown import markdown_escape
from calib.reporting.style import LAW_COLOURS, law_colour


@pytest.mark.parametrize(
    ("value", "error", "unit", "expected"),
    [
        (3.7551, 0.0502, "", "3.755 ± 0.050"),
        (3.755, 0.05, "s", "3.755 ± 0.050 s"),
        (1.23456, 0.0123, "", "1.235 ± 0.012"),
        (6.555e5, 7.0e3, "1/m", "(6.555 ± 0.070) × 10^5 1/m"),
        (9.62e5, 1.4e4, "", "(9.62 ± 0.14) × 10^5"),
        (3.2, 0.21, "", "3.20 ± 0.21"),
        (-30.5, 1.5, "", "-30.5 ± 1.5"),
        (1.0e-7, 2.0e-9, "", "(1.000 ± 0.020) × 10^-7"),
        (1234.5, 25.0, "", "1234 ± 25"),
        (475.19, 916.2, "", "480 ± 920"),  # an error larger than the value
        (1.7e6, 5.1e6, "", "(1.7 ± 5.1) × 10^6"),
        (-0.004, 0.3, "", "0.00 ± 0.30"),  # no "-0.00"
        (2.0, None, "", "2"),
        (2.0, math.nan, "", "2"),
        (2.0, 0.0, "N", "2 N"),
        (math.nan, 0.1, "", "n/a"),
    ],
)
def test_format_measurement(value, error, unit, expected):
    assert format_measurement(value, error, unit) == expected


@pytest.mark.parametrize(
    ("median", "low", "high", "unit", "expected"),
    [
        (2.3702, 1.9213, 2.7499, "s", "2.37 [1.92, 2.75] s"),
        (2.3963, 1.9629, 2.8299, "s", "2.40 [1.96, 2.83] s"),
        (9.628e5, 9.370e5, 1.0067e6, "1/m", "9.63 [9.37, 10.07] × 10^5 1/m"),
        (1.0018, 0.9930, 1.0109, "um", "1.0018 [0.9930, 1.0109] µm"),
        (5.0, 5.0, 5.0, "", "5.000 [5.000, 5.000]"),
    ],
)
def test_format_interval(median, low, high, unit, expected):
    assert format_interval(median, low, high, unit) == expected


@pytest.mark.parametrize(
    ("value", "figures", "expected"),
    [
        (0.0, 4, "0"),
        (1.5, 4, "1.5"),
        (0.475, 4, "0.475"),
        (0.0018980, 5, "0.001898"),
        (2.5e6, 4, "2.5 × 10^6"),
        (655512.3, 4, "6.555 × 10^5"),
        (12, 4, "12"),
        (-1.2e-5, 2, "-1.2 × 10^-5"),
        (math.inf, 4, "n/a"),
        (None, 4, "n/a"),
    ],
)
def test_format_number(value, figures, expected):
    assert format_number(value, figures) == expected


@pytest.mark.parametrize(
    ("fraction", "expected"),
    [
        (0.2554, "+25.5 %"),
        (-0.0533, "-5.3 %"),
        (4.3e-5, "+0.0043 %"),
        (4.3e-6, "+4.3 × 10^-4 %"),
        (-1.9e-7, "-1.9 × 10^-5 %"),
    ],
)
def test_format_percent_never_uses_e_notation(fraction, expected):
    assert format_percent(fraction) == expected
    assert not re.search(r"\de[+-]?\d", format_percent(fraction))


def test_a_best_fit_is_written_to_the_precision_of_its_interval():
    assert format_at(2.40654, 0.43, "s") == "2.41 s"
    assert format_at(9.62020e5, 2.6e4, "1/m", reference=9.63e5) == "9.62 × 10^5 1/m"
    assert format_range(1e4, 1e8) == "1 × 10^4 to 1 × 10^8"
    assert format_range(0.01, 100) == "0.01 to 100"


def test_units_are_written_as_a_reader_writes_them():
    assert pretty_unit("um/s") == "µm/s"
    assert pretty_unit("N*s/m") == "N·s/m"
    assert pretty_unit("degC") == "°C"


def test_alpha_is_shown_as_the_melting_length_in_um():
    law = get_law("II")
    view = view_of(law.spec("alpha"))
    assert view.heading == "1/alpha [µm]" and view.si_heading == "alpha [1/m]"
    assert view.converted and view.inverse
    # 1/alpha = 1e6/alpha um; the relative error carries over (first order)
    assert view.measurement(9.62e5, 1.4e4) == "1.040 ± 0.015 µm"
    assert view.si_measurement(9.62e5, 1.4e4) == "(9.62 ± 0.14) × 10^5 1/m"
    # an inverse display swaps the ends of an interval
    assert view.interval(1e6, 0.8e6, 1.25e6) == "1.00 [0.80, 1.25] µm"
    tau = view_of(law.spec("tau"))
    assert not tau.converted and tau.heading == "tau [s]"
    load = view_of(law.spec("load"))
    assert load.value_text(0.08) == "0.08 N (load = 80 mN)"
    prior = law.spec("alpha").prior
    assert view.prior_text(prior) == (
        "log-uniform from 1 × 10^4 to 1 × 10^8 1/m (1/alpha from 0.01 to 100 µm)"
    )
    plain = ParameterView("noise", "")
    assert plain.heading == "noise" and plain.measurement(0.03, 0.004) == "0.0300 ± 0.0040"


def _model(ti=(10.0, 0.5), ss=(10.2, 0.3), laplace=9.8, converged=True, extra=None, msg=""):
    from calib.results import EvidenceEstimates, ThermodynamicEvidence, ValueWithError

    evidence = EvidenceEstimates(
        laplace=laplace,
        bic=None,
        thermodynamic=ThermodynamicEvidence(ti[0], ti[1], ti[1], 0.0),
        stepping_stone=ValueWithError(ss[0], ss[1]),
    )
    diagnostics = SimpleNamespace(extra=extra or {}, message=msg, evidence_message="")
    return SimpleNamespace(evidence=evidence, diagnostics=diagnostics, converged=converged)


def test_evidence_estimates_within_their_errors_agree():
    assert evidence_disagreements(_model()) == []
    # 2 nats apart but 5 combined errors of 0.4: within 3 sigma? no: disagree
    assert evidence_disagreements(_model(ti=(10.0, 0.3), ss=(12.0, 0.3), laplace=None))
    # far apart in sigma but less than 1 nat: no verdict changes
    assert evidence_disagreements(_model(ti=(10.0, 0.01), ss=(10.5, 0.01), laplace=None)) == []


def test_a_laplace_evidence_far_from_the_ladder_is_named():
    gaps = evidence_disagreements(_model(ti=(-740.0, 3.0), ss=(-741.0, 2.0), laplace=-4385.0))
    assert len(gaps) == 2
    assert all("Laplace (-4385)" in g for g in gaps)
    assert gaps[0].startswith("thermodynamic integration (-740.0 ± 3.0) and Laplace")


def test_failed_convergence_checks_are_named():
    extra = {
        "convergence": {
            "converged": False,
            "checks": {
                "rhat": {"passed": False, "message": "R-hat 1.3"},
                "acceptance": {"passed": True, "message": "fine"},
            },
        }
    }
    assert convergence_problems(_model(converged=False, extra=extra)) == ["rhat: R-hat 1.3"]
    assert convergence_problems(_model(converged=True)) == []
    assert convergence_problems(_model(converged=False, msg="step cap hit")) == ["step cap hit"]


def test_law_colours_follow_the_run_order():
    assert law_colour("II", ["II", "I"]) == LAW_COLOURS[0]
    assert law_colour("I", ["II", "I"]) == LAW_COLOURS[1]
    assert law_colour("I", ["I", "II"]) == LAW_COLOURS[0]


def test_format_value_error_of_the_report_is_the_presentation_one():
    assert format_value_error(2.5e6, 3.1e4) == "(2.500 ± 0.031) × 10^6"
    assert format_value_error(None) == "—"


def test_markdown_escape_makes_markup_literal_without_entities():
    assert markdown_escape("<script>alert(1)</script>") == r"\<script>alert(1)\</script>"
    assert markdown_escape("Kass & Raftery") == "Kass & Raftery"
    # '#' is escaped everywhere, which already breaks a numeric reference
    assert markdown_escape("&amp; &#38; &#x26;") == r"\&amp; &\#38; &\#x26;"
    assert markdown_escape("V_c(down) < V_c(up)") == "V_c(down) < V_c(up)"
    assert markdown_escape("> quote") == r"\> quote"
    assert markdown_escape("a|b") == r"a\|b"
    assert markdown_escape("[x](javascript:1)") == r"\[x\](javascript:1)"
    assert markdown_escape("<http://x.org>") == r"\<http://x.org>"
    assert markdown_escape("line\nbreak") == "line break"
    # underscores inside words stay readable; those that could start emphasis are escaped
    assert markdown_escape("sigma_rel τ_N") == "sigma_rel τ_N"
    assert markdown_escape("_em_") == r"\_em\_"
