"""Bayes factors and the Kass & Raftery wording."""

from __future__ import annotations

import math

import pytest

from calib.bayes.compare import bayes_factor, kass_raftery
from calib.bayes.evidence import bic_evidence


@pytest.mark.parametrize(
    ("ln_b", "grade", "favoured"),
    [
        (0.5, "not worth more than a bare mention", "A"),
        (-1.5, "positive", "B"),
        (1.0, "positive", "A"),
        (4.0, "strong", "A"),
        (-4.99, "strong", "B"),
        (6.0, "very strong", "A"),
    ],
)
def test_kass_raftery_grades(ln_b, grade, favoured):
    text = kass_raftery(ln_b, name_a="A", name_b="B")
    assert text.endswith(f": {grade} (Kass & Raftery 1995)")
    assert f"in favour of model {favoured} " in text


def test_bayes_factor_adds_errors_in_quadrature():
    result = bayes_factor((3.0, 0.3), (1.0, 0.4), name_a="I", name_b="II")
    assert result.log_bayes_factor == pytest.approx(2.0)
    assert result.error == pytest.approx(0.5)
    assert result.favoured == "I"
    assert result.significance == pytest.approx(4.0)
    assert ": positive" in result.wording


def test_bic():
    assert bic_evidence(-10.0, 3, 12) == pytest.approx(-10.0 - 1.5 * math.log(12))
